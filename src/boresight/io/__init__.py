"""Readers and writers of run directories: telemetry CSV, instrument TOML, the simulated run (``run_writer``).

Atomic output (RELIABILITY 25) lives in the bottom layer (``boresight._atomic``) because every
layer that writes files uses it; it is re-exported here.
"""

from .._atomic import atomic_output, write_text_atomic

__all__ = ["atomic_output", "write_text_atomic"]
