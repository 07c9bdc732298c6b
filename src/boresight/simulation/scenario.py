"""Scenario files: TOML with unit-suffixed keys, validated into frozen dataclasses.

A scenario says everything the simulator needs: epoch and seed, orbit, the ACAC scan program and its
residual motion, the cover schedule, the telescope, the star trackers, the true misalignments, the
noise, the catalog and optional faults. :func:`load_scenario` takes a path or the name of a built-in
scenario (``paper-acac``: the reference scenario, a package resource whose comments explain
the geometry; ``paper-earth-polygon``: the same calibration followed by an Earth-observation pass,
[SB] Sec. 7); :func:`parse_scenario` takes the text. The optional ``[polygon]`` section
(:class:`PolygonSpec`) adds a programmed polygon pass after the ACAC scan; without it
``Scenario.polygon`` is None. The section dataclasses and their field metadata are
:mod:`~boresight.simulation.scenario_schema`; the validation is
:mod:`~boresight.simulation.scenario_checks`.

Rules
--------------------
* Every key with a physical dimension carries its unit: ``duration_s``, ``rate_deg_s``,
  ``focal_length_m``, ``sigma_cross_arcsec``. A key written without its unit (``duration = 1000``)
  is refused with "did you mean duration_s?".
* Unknown keys are refused, naming the closest known key, and so is a known key that the simulator
  would not use with the other keys as written (``tracker_slow_tau_s`` without a Gauss-Markov slow
  error, pointing keys beside ``q_BI0``: :data:`~.scenario_checks.CONDITIONAL_KEYS`), naming the
  closest key that is used; wrong types, wrong lengths and
  out-of-range values are refused with the allowed range. Every error is a
  :class:`~boresight.errors.ParseError` naming the file, the line where it can be found, the key path
  (``scan.duration_s``) and the fix.
* A key left out takes the default of its dataclass field; the defaults are the reference scenario.
"""

import dataclasses
import pathlib
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources

from ..errors import ParseError
from .scenario_checks import CheckContext, build_table, cross_checks, unused_key_checks
from .scenario_schema import (
    CatalogSpec,
    CoverSpec,
    FaultSpec,
    NoiseSpec,
    OrbitSpec,
    PolygonSpec,
    ScanSpec,
    ScenarioInfo,
    StarTrackerSpec,
    TelescopeSpec,
    TruthSpec,
    table_fields,
)

__all__ = ["BUILTIN_SCENARIOS", "Scenario", "load_scenario", "parse_scenario"]

BUILTIN_SCENARIOS = ("paper-acac", "paper-earth-polygon")
"""Names accepted by :func:`load_scenario` instead of a path (files in ``boresight/simulation/data``)."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: one frozen dataclass per TOML section, plus where it came from.

    ``polygon`` is None unless the file has a ``[polygon]`` section (an Earth-observation pass).
    ``text`` is the TOML text as read (copied into the run directory) and ``source`` the file
    path or ``builtin:NAME``.
    """

    scenario: ScenarioInfo = table_fields(ScenarioInfo)  # noqa: RUF009 (a dataclasses.field)
    orbit: OrbitSpec = table_fields(OrbitSpec)  # noqa: RUF009 (a dataclasses.field)
    scan: ScanSpec = table_fields(ScanSpec)  # noqa: RUF009 (a dataclasses.field)
    cover: CoverSpec = table_fields(CoverSpec)  # noqa: RUF009 (a dataclasses.field)
    telescope: TelescopeSpec = table_fields(TelescopeSpec)  # noqa: RUF009 (a dataclasses.field)
    star_trackers: StarTrackerSpec = table_fields(StarTrackerSpec)  # noqa: RUF009 (a dataclasses.field)
    noise: NoiseSpec = table_fields(NoiseSpec)  # noqa: RUF009 (a dataclasses.field)
    truth: TruthSpec = table_fields(TruthSpec)  # noqa: RUF009 (a dataclasses.field)
    catalog: CatalogSpec = table_fields(CatalogSpec)  # noqa: RUF009 (a dataclasses.field)
    faults: FaultSpec = table_fields(FaultSpec)  # noqa: RUF009 (a dataclasses.field)
    polygon: PolygonSpec | None = field(default=None, metadata={"kind": "table", "cls": PolygonSpec})
    text: str = field(default="", metadata={"kind": "internal"})
    source: str = field(default="", metadata={"kind": "internal"})

    @property
    def seed(self):
        """The scenario's default seed (``[scenario] seed``)."""
        return self.scenario.seed

    @property
    def reference_time_s(self):
        """Time [s] at which the programmed pointing is specified (default: mid-scan)."""
        t = self.scan.reference_time_s
        return 0.5 * self.scan.duration_s if t is None else t


def parse_scenario(text, *, source="<string>", unused_ok=()):
    """Parse and validate scenario TOML ``text`` (rules: module docstring).

    Parameters
    ----------
    text : str
        The TOML text.
    source : str
        Name used in error messages (a path, or ``builtin:NAME``).
    unused_ok : collection of str
        Dotted keys (``noise.tracker_fov_correlation_deg``) that may be written and yet unused: a
        study's base scenario keeps a key whose term a study parameter switches off.

    Returns
    -------
    Scenario
    """
    ctx = CheckContext(source, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        line = int(m.group(1)) if m else None
        shown = ctx.lines[line - 1] if line and line <= len(ctx.lines) else None
        raise ParseError(f"not valid TOML: {exc}", path=source, line=line, text=shown) from None
    sc = build_table(ctx, Scenario, data, "")
    cross_checks(ctx, sc)
    unused_key_checks(ctx, sc, data, unused_ok)
    return dataclasses.replace(sc, text=text, source=str(source))


def load_scenario(path_or_name):
    """Load a scenario from a TOML file, or a built-in one by name (:data:`BUILTIN_SCENARIOS`).

    Parameters
    ----------
    path_or_name : str or path-like
        ``"paper-acac"`` or the path of a ``.toml`` file.

    Returns
    -------
    Scenario
    """
    name = str(path_or_name)
    if name in BUILTIN_SCENARIOS:
        text = resources.files("boresight.simulation").joinpath("data", f"{name}.toml").read_text("utf-8")
        return parse_scenario(text, source=f"builtin:{name}")
    path = pathlib.Path(name)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        hint = f" (built-in scenarios: {', '.join(BUILTIN_SCENARIOS)})" if not path.suffix else ""
        raise ParseError(f"cannot read scenario: {exc.strerror}{hint}", path=path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    return parse_scenario(text, source=str(path))
