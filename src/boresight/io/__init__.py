"""Readers and writers (telemetry CSV, TOML, CCSDS, reports). So far: atomic file output."""

from .atomic import write_text_atomic

__all__ = ["write_text_atomic"]
