"""``boresight catalog``: cut a run's ``catalog.csv`` from the bundled Gaia, Hipparcos or a Gaia export.

:func:`cut_catalog_to_file` loads the source catalog, selects a region and writes it in the
``catalog.csv`` format (``docs/formats.md``) with a JSON report beside it:

* **source**: ``"gaia"`` — the bundled Gaia DR3 (J2016.0) repaired by
  :func:`boresight.sky.gaia_repair.repair_gaia` (stale and first-order Hipparcos-derived rows replaced
  by their rigorous J2016.0 positions; Hipparcos 2 proper motions and parallaxes attached to the rows
  matched to a Hipparcos star, the others left unknown); ``"hipparcos"`` — Hipparcos 2 at J1991.25,
  every proper motion known; ``"gaia-export"`` — a user's Gaia archive CSV
  (:func:`boresight.sky.gaia_export.load_gaia_export`, its proper motions where the export has them).
* **region**: a cone (``cone=(ra_deg, dec_deg, radius_deg)``), or the strip the telescope's field
  sweeps, from a scan plan (``scenario``: a scenario TOML or a built-in name; the programmed scan of
  ``[scan]`` over ``[0, duration_s]`` without the residual motion, with ``q_SB`` nominal, the
  identity) or from a run directory (``run_dir``: the valid records of every head of
  ``star_trackers.csv`` turned into ``q_SI = q_SB_nominal ∘ conj(q_TB_nominal) ∘ q_TI`` with the
  nominal mounts of ``instrument.toml``, by default only while the commanded cover is open). The
  field is the rectangle of half-widths ``line_width / (2 f)`` across the scan (along s2) and
  ``field_along_deg / 2`` along it (s3).
  Pointing samples are taken every ``step_s`` and the history is split where samples are more than
  ``max_gap_s`` apart (cover closed, heads invalid, the gap before a polygon pass), so that no strip
  bridges a gap.
* **defaults** of a scenario strip: its ``[catalog] mag_limit`` and ``strip_margin_deg`` (the
  simulator's own strip, so the same stars as the simulated ``catalog.csv``, bar the edge); of a run
  strip: ``[telescope] magnitude_limit + 0.5`` and a 0.5° margin, which covers the nominal-mount and
  nominal-alignment errors (arcminutes at most) and the later aberration and proper-motion
  corrections (``boresight.sky.catalog_cut``).

No printing and no argument parsing (the command is :mod:`boresight.cli.catalog`); the result is a
frozen :class:`CatalogJobResult`.
"""

import itertools
import json
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from .._atomic import atomic_output
from ..constants import DEG
from ..errors import InputError
from ..sky.catalog import unit_from_radec
from ..sky.catalog_cut import cut_cone, write_catalog_cut

__all__ = [
    "CATALOG_REPORT_FORMAT",
    "CATALOG_SOURCES",
    "CatalogJobResult",
    "cut_catalog",
    "cut_catalog_to_file",
    "run_pointing",
    "scan_plan_pointing",
]

CATALOG_SOURCES = ("gaia", "hipparcos", "gaia-export")
"""The sources :func:`cut_catalog` reads."""
CATALOG_REPORT_FORMAT = "boresight-catalog-report"
_RUN_MAG_MARGIN = 0.5
_DEFAULT_MARGIN_DEG = 0.5
_DEFAULT_FIELD_ALONG_DEG = 1.3


@dataclass(frozen=True)
class CatalogJobResult:
    """What ``boresight catalog`` did.

    Attributes
    ----------
    cut : boresight.sky.catalog_cut.CatalogCut
        The stars selected and the region asked.
    source : str
        One of :data:`CATALOG_SOURCES`.
    source_path : str or None
        The Gaia export read (``gaia-export`` only).
    pointing : dict or None
        For a strip: where the pointing came from (``scenario`` or ``run_dir``), the samples, the
        segments ``[t_start_s, t_end_s]`` and the field half-widths [deg].
    repair : dict or None
        :meth:`boresight.sky.gaia_repair.GaiaRepairResult.as_dict` of the bundled Gaia (``gaia`` only).
    catalog_path, report_path : str or None
        The files written (None before writing).
    """

    cut: object
    source: str
    source_path: str | None
    pointing: dict | None
    repair: dict | None
    catalog_path: str | None = None
    report_path: str | None = None

    @property
    def n_pm_known(self):
        """Stars of the cut with a proper motion."""
        return self.cut.n_selected - self.cut.catalog.n_pm_unknown

    def repaired_in_cut(self):
        """Ids of the repaired Gaia rows that fall in the cut (empty for other sources)."""
        if not self.repair:
            return []
        ids = {int(x) for x in np.asarray(self.cut.catalog.ids).tolist()}
        return [i for i in self.repair["repaired_ids"] if i in ids]

    def as_dict(self):
        """JSON-ready report (``catalog_report.json``)."""
        return {
            "format": CATALOG_REPORT_FORMAT,
            "format_version": 1,
            "source": self.source,
            "source_path": self.source_path,
            "catalog": self.cut.as_dict(),
            "n_pm_known": self.n_pm_known,
            "pm_reason": self.cut.catalog.pm_reason,
            "pointing": self.pointing,
            "gaia_repair": self.repair,
            "repaired_ids_in_cut": self.repaired_in_cut(),
            "catalog_path": self.catalog_path,
        }


def _source_catalog(source, export):
    from ..sky.gaia_export import load_gaia_export
    from ..sky.gaia_repair import repair_gaia
    from ..sky.loaders import load_hipparcos

    if source not in CATALOG_SOURCES:
        raise InputError(f"catalog source must be one of {', '.join(CATALOG_SOURCES)}, got {source!r}")
    if (source == "gaia-export") != (export is not None):
        raise InputError("a Gaia archive export file is given with source 'gaia-export', and only then")
    if source == "gaia":
        rep = repair_gaia()
        return rep.catalog, rep.as_dict()
    if source == "hipparcos":
        return load_hipparcos(), None
    return load_gaia_export(export), None


def _segments(t_s, max_gap_s):
    """Index ranges of ``t_s`` (sorted) split where consecutive samples are more than max_gap_s apart."""
    cut = np.flatnonzero(np.diff(t_s) > max_gap_s) + 1
    edges = np.concatenate([[0], cut, [t_s.size]])
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges) if b > a]


def _decimate(t_s, step_s):
    """Indices of the first sample of each ``step_s`` bin (t_s sorted)."""
    k = np.floor((t_s - t_s[0]) / step_s).astype(np.int64)
    return np.flatnonzero(np.concatenate([[True], np.diff(k) > 0]))


def scan_plan_pointing(scenario, *, step_s=1.0):
    """``q_SI`` of the programmed scan of a scenario (no residual motion, ``q_SB`` nominal).

    Parameters
    ----------
    scenario : Scenario, path-like or str
        A parsed scenario, a scenario TOML or a built-in name.
    step_s : float
        Sampling step [s]; samples ``k · step_s`` from 0 to ``[scan] duration_s`` (the end included).

    Returns
    -------
    t_s : ndarray, shape (K,)
    q_SI : ndarray, shape (K, 4)
    scenario : Scenario
    """
    from ..simulation.scenario import Scenario, load_scenario
    from ..simulation.world import build_world

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    world = build_world(sc)
    duration = float(sc.scan.duration_s)
    n = math.floor(duration / step_s + 1e-9)
    t = np.arange(n + 1, dtype=np.float64) * step_s
    if t[-1] < duration:
        t = np.append(t, duration)
    return t, world.motion.q_RI(t), sc


def run_pointing(run_dir, *, step_s=1.0, open_cover_only=True):
    """``q_SI`` from a run directory's tracker records and the nominal alignment of ``instrument.toml``.

    Every valid record of every head gives ``q_SI = q_SB_nominal ∘ conj(q_TB_nominal) ∘ q_TI``; the
    samples of all heads are merged in time order and decimated to one per ``step_s``. With
    ``open_cover_only`` only the records inside the commanded cover-open intervals of
    ``instrument.toml`` ``[cover]`` are used (the telescope sees no star otherwise; a polygon pass's
    Earth-pointing span is left out too).

    Returns
    -------
    t_s : ndarray, shape (K,)
    q_SI : ndarray, shape (K, 4)
    instrument : boresight.io.instrument_reader.InstrumentDescription
    """
    from ..attitude import compose, conj
    from ..io.instrument_reader import read_instrument
    from ..io.run_reader import read_run_star_trackers, run_telemetry_map

    run = pathlib.Path(run_dir)
    if not run.is_dir():
        raise InputError(f"not a run directory: {run}")
    inst = read_instrument(run / "instrument.toml")
    st = read_run_star_trackers(run, inst, run_telemetry_map(run), sort=True, dedupe=True)
    q_SB = np.asarray(inst.telescope.q_SB_nominal, dtype=np.float64)
    mounts = {h.index: np.asarray(h.q_TB_nominal, dtype=np.float64) for h in inst.star_trackers}
    ts, qs = [], []
    for h in st.heads:
        use = np.asarray(h.use, dtype=bool)
        if not np.any(use):
            continue
        q_BI = compose(conj(mounts[h.index]), h.q_TI[use])
        ts.append(np.asarray(h.t_s)[use])
        qs.append(compose(q_SB, q_BI))
    if not ts:
        raise InputError(f"{run / 'star_trackers.csv'}: no valid tracker record to point a strip with")
    t = np.concatenate(ts)
    q = np.concatenate(qs)
    if open_cover_only:
        inside = np.zeros(t.size, dtype=bool)
        for a, b in inst.cover.open_s:
            inside |= (t >= a) & (t <= b)
        if not np.any(inside):
            raise InputError(f"{run / 'star_trackers.csv'}: no valid tracker record while the cover is open")
        t, q = t[inside], q[inside]
    order = np.argsort(t, kind="stable")
    t, q = t[order], q[order]
    keep = _decimate(t, step_s)
    return t[keep], q[keep], inst


def _line_half_width(chip_columns, pixel_pitch_m, chip_gap_m, focal_length_m):
    width = sum(chip_columns) * pixel_pitch_m + (len(chip_columns) - 1) * chip_gap_m
    return 0.5 * width / focal_length_m


def _strip_cut(catalog, t, q_SI, half, *, mag_limit, margin, max_gap_s):
    """Union of the strips of the gap-free segments of the pointing history, and their spans [s]."""
    from ..sky.catalog_cut import CatalogCut
    from ..sky.query import strip

    segs = _segments(t, max_gap_s)
    hw = (half[0] + margin, half[1] + margin)
    idx = np.unique(np.concatenate([strip(catalog, q_SI[a:b], hw, mag_limit) for a, b in segs]))
    region = {
        "kind": "strip",
        "samples": int(t.size),
        "segments": len(segs),
        "field": "rectangular",
        "half_width_deg": [half[0] / DEG, half[1] / DEG],
    }
    cut = CatalogCut(catalog.select(idx), catalog.name, len(catalog), region, mag_limit, margin / DEG)
    return cut, [[float(t[a]), float(t[b - 1])] for a, b in segs]


def cut_catalog(
    *,
    source="gaia",
    export=None,
    cone=None,
    scenario=None,
    run_dir=None,
    mag_limit=None,
    margin_deg=None,
    field_along_deg=None,
    step_s=1.0,
    max_gap_s=5.0,
    open_cover_only=True,
):
    """Cut a catalog to a cone or a strip (module docstring); nothing is written.

    Parameters
    ----------
    source : str
        ``"gaia"`` (bundled, repaired), ``"hipparcos"`` or ``"gaia-export"`` (with ``export``).
    export : path-like, optional
        The Gaia archive CSV of ``source="gaia-export"``.
    cone : (float, float, float), optional
        ``(ra_deg, dec_deg, radius_deg)`` of a cone (ICRS).
    scenario : Scenario, path-like or str, optional
        A scan plan: the strip of its programmed scan.
    run_dir : path-like, optional
        A run directory: the strip its tracker data point at with the nominal alignment.
    mag_limit : float, optional
        Faintest magnitude kept (defaults in the module docstring; no limit for a cone).
    margin_deg : float, optional
        Added to the field half-widths or the cone radius [deg] (defaults in the module docstring;
        0 for a cone).
    field_along_deg : float, optional
        Along-scan extent of the field [deg] (a scenario's ``[telescope] field_along_deg``, else 1.3).
    step_s, max_gap_s : float
        Pointing sampling step and the largest step within one segment [s].
    open_cover_only : bool
        Run strip: only while the commanded cover is open (:func:`run_pointing`).

    Returns
    -------
    CatalogJobResult
    """
    _check_request(cone, scenario, run_dir, step_s, max_gap_s)
    catalog, repair = _source_catalog(source, export)
    src_path = None if export is None else str(export)
    if cone is not None:
        cut = _cone_cut(catalog, cone, mag_limit, margin_deg)
        return CatalogJobResult(cut, source, src_path, None, repair)
    if scenario is not None:
        plan = _scenario_strip(scenario, step_s, mag_limit, margin_deg, field_along_deg)
    else:
        plan = _run_strip(run_dir, step_s, open_cover_only, mag_limit, margin_deg, field_along_deg)
    cut, pointing = _cut_plan(catalog, plan, step_s=step_s, max_gap_s=max_gap_s)
    return CatalogJobResult(cut, source, src_path, pointing, repair)


def _check_request(cone, scenario, run_dir, step_s, max_gap_s):
    """Nothing; raises InputError unless exactly one region is given and the pointing steps are sound."""
    given = [x is not None for x in (cone, scenario, run_dir)]
    if sum(given) != 1:
        raise InputError("give exactly one region: a cone (RA, Dec, radius), a scenario or a run directory")
    for name, v in (("step_s", step_s), ("max_gap_s", max_gap_s)):
        if not (np.isfinite(v) and v > 0.0):
            raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
    if max_gap_s < step_s:
        raise InputError(f"max_gap_s ({max_gap_s}) must be at least step_s ({step_s})")


def _cone_cut(catalog, cone, mag_limit, margin_deg):
    """The cut (:class:`~boresight.sky.catalog_cut.CatalogCut`) of the cone ``(ra, dec, radius)`` [deg]."""
    ra, dec, radius = (float(x) for x in cone)
    if not (0.0 < radius <= 180.0):
        raise InputError(f"cone radius must be in (0, 180] deg, got {radius!r}")
    if not (-90.0 <= dec <= 90.0):
        raise InputError(f"cone Dec must be in [-90, 90] deg, got {dec!r}")
    c = unit_from_radec(ra * DEG, dec * DEG)
    m = 0.0 if margin_deg is None else float(margin_deg)
    return cut_cone(catalog, c, radius * DEG, mag_limit=mag_limit, margin=m * DEG)


@dataclass(frozen=True)
class _StripPlan:
    """A strip request resolved to its pointing samples, its field and the limits of its cut."""

    t: np.ndarray
    q_SI: np.ndarray
    cross: float
    """Half-width of the field across the scan [rad]."""
    along_deg: float
    mag_limit: float | None
    margin_deg: float
    origin: dict
    """Where the pointing came from (the head of the report's ``pointing``)."""


def _scenario_strip(scenario, step_s, mag_limit, margin_deg, field_along_deg):
    """The :class:`_StripPlan` of a scan plan, its defaults the scenario's own."""
    from ..simulation.world import geometry_from_scenario

    t, q_SI, sc = scan_plan_pointing(scenario, step_s=step_s)
    g = geometry_from_scenario(sc)
    return _StripPlan(
        t=t,
        q_SI=q_SI,
        cross=0.5 * g.line_width_m / g.focal_length_m,
        along_deg=sc.telescope.field_along_deg if field_along_deg is None else float(field_along_deg),
        mag_limit=sc.catalog.mag_limit if mag_limit is None else mag_limit,
        margin_deg=sc.catalog.strip_margin_deg if margin_deg is None else float(margin_deg),
        origin={"from": "scenario", "scenario": sc.source},
    )


def _run_strip(run_dir, step_s, open_cover_only, mag_limit, margin_deg, field_along_deg):
    """The :class:`_StripPlan` of a run's tracker data, its defaults those of a run (module docstring)."""
    t, q_SI, inst = run_pointing(run_dir, step_s=step_s, open_cover_only=open_cover_only)
    tel = inst.telescope
    return _StripPlan(
        t=t,
        q_SI=q_SI,
        cross=_line_half_width(tel.chip_columns, tel.pixel_pitch_m, tel.chip_gap_m, tel.focal_length_m),
        along_deg=_DEFAULT_FIELD_ALONG_DEG if field_along_deg is None else float(field_along_deg),
        mag_limit=tel.magnitude_limit + _RUN_MAG_MARGIN if mag_limit is None else mag_limit,
        margin_deg=_DEFAULT_MARGIN_DEG if margin_deg is None else float(margin_deg),
        origin={
            "from": "run_dir",
            "run_dir": str(run_dir),
            "alignment": "nominal (instrument.toml)",
            "open_cover_only": bool(open_cover_only),
        },
    )


def _cut_plan(catalog, plan, *, step_s, max_gap_s):
    """The cut of ``catalog`` along the plan's strip and its :attr:`CatalogJobResult.pointing`."""
    m, along_deg = plan.margin_deg, plan.along_deg
    if not (np.isfinite(m) and 0.0 <= m < 45.0):
        raise InputError(f"margin_deg must be in [0, 45) deg, got {m!r}")
    if not (np.isfinite(along_deg) and 0.0 < along_deg < 90.0):
        raise InputError(f"field_along_deg must be in (0, 90) deg, got {along_deg!r}")
    half = (plan.cross, 0.5 * along_deg * DEG)
    cut, spans = _strip_cut(
        catalog, plan.t, plan.q_SI, half, mag_limit=plan.mag_limit, margin=m * DEG, max_gap_s=max_gap_s
    )
    pointing = {
        **plan.origin,
        "samples": int(plan.t.size),
        "step_s": float(step_s),
        "max_gap_s": float(max_gap_s),
        "segments_s": spans,
        "half_width_cross_deg": plan.cross / DEG,
        "half_width_along_deg": 0.5 * along_deg,
    }
    return cut, pointing


def cut_catalog_to_file(output, **kwargs):
    """:func:`cut_catalog`, then write ``catalog.csv`` and ``catalog_report.json``.

    Parameters
    ----------
    output : path-like
        A directory (``catalog.csv`` is written in it, e.g. a run directory) or a ``.csv`` file path;
        the report is written beside it as ``<stem>_report.json``.
    **kwargs
        Those of :func:`cut_catalog`.

    Returns
    -------
    CatalogJobResult
        With ``catalog_path`` and ``report_path`` set.
    """
    out = pathlib.Path(output)
    path = out if out.suffix.lower() == ".csv" else out / "catalog.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    res = cut_catalog(**kwargs)
    write_catalog_cut(path, res.cut)
    report = path.with_name(f"{path.stem}_report.json")
    res = CatalogJobResult(
        res.cut, res.source, res.source_path, res.pointing, res.repair, str(path), str(report)
    )
    with atomic_output(report, "w") as f:
        json.dump(res.as_dict(), f, indent=1)
        f.write("\n")
    return res
