"""The ``[polygon]`` scenario section: an Earth-observation pass over a reference polygon ([SB] Sec. 7).

The scenario schema of :mod:`boresight.simulation.scenario` has no Earth-observation section yet; this
module parses one next to it, with the same rules (unit-suffixed keys, unknown keys refused with a
suggestion, ranges checked; errors are :class:`~boresight.errors.ParseError` naming file, line and key):
:func:`load_earth_scenario` splits ``[polygon]`` off the TOML, validates the rest as an ordinary
:class:`~boresight.simulation.scenario.Scenario` (the ACAC calibration that precedes the pass) and
returns both. Built-in: ``paper-earth-polygon``.

Wiring (for the scenario module's owner): add ``polygon: PolygonSpec = _table(PolygonSpec)`` to
``Scenario``, ``"paper-earth-polygon"`` to ``BUILTIN_SCENARIOS``, and drop this module's splitting.
"""

import dataclasses
import pathlib
import tomllib
from dataclasses import dataclass
from importlib import resources

from ..errors import ParseError
from .scenario import Scenario, _build, _cross_checks, _Ctx, _f

__all__ = ["EARTH_SCENARIOS", "PolygonSpec", "load_earth_scenario", "parse_earth_scenario"]

EARTH_SCENARIOS = ("paper-earth-polygon",)


@dataclass(frozen=True)
class PolygonSpec:
    """``[polygon]``: the programmed pass, its reference points and the warm-vs-cold truth.

    The strip is centred on the ground track at ``t_mid_s`` (:func:`~.programmed_motion.pass_under_track`),
    offset ``cross_track_m``, unless ``start_lat_deg``/``start_lon_deg``/``azimuth_deg`` give it
    explicitly (then ``t_mid_s − duration_s/2`` is the start time). Reference points come from
    ``points_csv`` (relative to the scenario file) or are drawn from the seed (``n_points`` over
    ±``half_width_m``). ``warm_shift_arcsec`` is the true warm-minus-cold rotation of q_VA (V axes).
    """

    t_mid_s: float = _f(3800.0, lo=-1e7, hi=1e7)
    duration_s: float = _f(20.0, lo=0.0, lo_open=True, hi=600.0)
    line_period_ms: float = _f(0.25, lo=0.0, lo_open=True, hi=100.0)
    cross_track_m: float = _f(2000.0, lo=-1e6, hi=1e6)
    start_lat_deg: float | None = _f(None, lo=-90.0, hi=90.0)
    start_lon_deg: float | None = _f(None, lo=-360.0, hi=360.0)
    azimuth_deg: float | None = _f(None, lo=-360.0, hi=360.0)
    height_m: float = _f(0.0, lo=-1e4, hi=1e5)
    knot_step_s: float = _f(0.5, lo=0.0, lo_open=True, hi=10.0)
    points_csv: str = _f("", kind="str")
    n_points: int = _f(60, kind="int", lo=0, hi=100000)
    half_width_m: float = _f(5000.0, lo=0.0, hi=1e5)
    height_sigma_m: float = _f(30.0, lo=0.0, hi=1e4)
    cloud_fraction: float = _f(0.2, lo=0.0, hi=1.0)
    centroid_sigma_arcsec: float = _f(0.3, lo=0.0, hi=3600.0)
    position_sigma_m: float = _f(0.3, lo=0.0, hi=1e4)
    warm_shift_arcsec: tuple = _f([3.0, -3.5, 2.0], kind="floats", n=3, lo=-3600.0, hi=3600.0)


def parse_earth_scenario(text, *, source="<string>"):
    """Parse scenario TOML with a ``[polygon]`` section: returns ``(Scenario, PolygonSpec)``."""
    ctx = _Ctx(source, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(f"not valid TOML: {exc}", path=source) from None
    poly = data.pop("polygon", {})
    spec = _build(ctx, PolygonSpec, poly, "polygon")
    explicit = [spec.start_lat_deg, spec.start_lon_deg, spec.azimuth_deg]
    if any(v is not None for v in explicit) and not all(v is not None for v in explicit):
        raise ctx.error("polygon.start_lat_deg", "give start_lat_deg, start_lon_deg and azimuth_deg together")
    if not spec.points_csv and spec.n_points < 3:
        raise ctx.error("polygon.n_points", "the backward intersection needs ≥ 3 reference points")
    sc = _build(ctx, Scenario, data, "")
    _cross_checks(ctx, sc)
    return dataclasses.replace(sc, text=text, source=str(source)), spec


def load_earth_scenario(path_or_name):
    """Load an Earth-observation scenario from a file or by name (:data:`EARTH_SCENARIOS`)."""
    name = str(path_or_name)
    if name in EARTH_SCENARIOS:
        text = resources.files("boresight.simulation").joinpath("data", f"{name}.toml").read_text("utf-8")
        return parse_earth_scenario(text, source=f"builtin:{name}")
    path = pathlib.Path(name)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParseError(f"cannot read scenario: {exc}", path=path) from None
    return parse_earth_scenario(text, source=str(path))
