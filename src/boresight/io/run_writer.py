"""Writing a simulated run directory (formats in ``docs/formats.md``).

:func:`write_run` writes the files of a :class:`~boresight.simulation.run.SimulationResult`, every
one atomically (:func:`boresight.jobs.simulate.simulate_to_dir` simulates and writes); ``truth.json``
is written apart from the telemetry: nothing in the calibration reads it. A run with a polygon pass
(``scenario.polygon``) also gets ``ground_points.csv`` and ``ground_transits.csv``
(:mod:`boresight.io.ground_files`), its orbit tables run on to the end of the pass's tracker data,
and ``truth.json`` gets a ``polygon`` key.
"""

import json
import math
import pathlib

import numpy as np

from .._atomic import write_text_atomic
from .._toml import toml_value
from ..attitude import compose, conj, rotvec_from_quat
from ..constants import ARCSEC
from ..frames.ephemeris_table import tabulate
from ..frames.oem import write_oem
from ..frames.orbit_csv import write_orbit_csv
from ..sky import write_csv
from .telemetry import write_star_trackers_csv, write_telescope_stars_csv

__all__ = [
    "POLYGON_FILES",
    "RUN_FILES",
    "RUN_MARKER",
    "check_run_dir",
    "instrument_toml",
    "truth_document",
    "write_run",
]

RUN_FILES = (
    "instrument.toml",
    "orbit.csv",
    "star_trackers.csv",
    "telescope_stars.csv",
    "catalog.csv",
    "scenario.toml",
    "seed",
    "truth.json",
)
"""Files of a run directory (``orbit.oem`` too when ``[orbit] write_oem``)."""
POLYGON_FILES = ("ground_points.csv", "ground_transits.csv")
"""Further files of a run with a polygon pass."""
POLYGON_TRUTH_RATE_HZ = 10.0
"""Sampling of the pass's true attitude in truth.json ``polygon.attitude``."""


def _toml_table(name, items, array=False):
    out = [f"[[{name}]]" if array else f"[{name}]"]
    out += [f"{k} = {toml_value(v)}" for k, v in items]
    return out


def _residual_spec(residual):
    """The attitude-control spec of the residual motion, as a spec sheet states it: the coloured
    noise's band rms (the largest axis) and PSD shape. The world's deterministic oscillations are not
    declared (the estimator meets them as they are)."""
    sigma = max(residual.noise_sigma_arcsec)
    if sigma == 0.0:
        return []
    return [
        ("residual_sigma_arcsec", float(sigma)),
        ("residual_corner_hz", residual.noise_corner_hz),
        ("residual_exponent", residual.noise_exponent),
        ("residual_f_min_hz", residual.noise_f_min_hz),
        ("residual_f_max_hz", residual.noise_f_max_hz),
    ]


def instrument_toml(result):
    """Text of ``instrument.toml``: what the ground knows (nominal geometry, noise specs), no truth."""
    w = result.world
    sc, geo = w.scenario, w.geometry.nominal()
    from ..instruments.telescope import Q_VS0

    out = [
        "# boresight instrument description: what the ground knows (nominal design, noise specifications).",
        "# The true misalignments are NOT here (truth.json holds them, apart). Formats: docs/formats.md.",
        'format = "boresight-instrument"',
        'format_version = "1"',
        f"epoch = {toml_value(w.epoch.iso(9))}",
        'time_scale = "UTC"',
        f"quaternion_convention = {toml_value('scalar-first, passive, q_XY: v_X = C(q) v_Y')}",
        "",
    ]
    out += _toml_table(
        "scan",
        [("axis", sc.scan.axis), ("rate_deg_s", sc.scan.rate_deg_s), ("duration_s", sc.scan.duration_s),
         *_residual_spec(sc.scan.residual)],
    )  # fmt: skip
    out += ["", "[cover]", f"open_s = {toml_value([list(x) for x in sc.cover.open_s])}", ""]
    out += _toml_table(
        "telescope",
        [
            ("focal_length_m", geo.focal_length_m),
            ("pixel_pitch_m", geo.pixel_pitch_m),
            ("chip_columns", list(geo.chip_columns)),
            ("chip_gap_m", geo.chip_gap_m),
            ("tdi_stages", geo.tdi_stages),
            ("line_period_s", geo.line_period_s),
            ("readout_line_m", geo.readout_line_m),
            ("magnitude_limit", geo.magnitude_limit),
            ("distortion_k1", geo.distortion_k1),
            ("q_SB_nominal", [1.0, 0.0, 0.0, 0.0]),
            ("q_VS_nominal", Q_VS0.tolist()),
        ],
    )
    n = geo.noise
    out += [
        "",
        *_toml_table(
            "telescope.noise",
            [
                ("centroid_sigma_arcsec", n.sigma_ref_arcsec),
                ("centroid_ref_mag", n.ref_magnitude),
                ("centroid_floor_arcsec", n.sigma_floor_arcsec),
                ("drift_sigma_px", n.drift_sigma_ref_px),
                ("magnitude_sigma_mag", n.magnitude_sigma_mag),
            ],
        ),
    ]
    st = sc.star_trackers
    common = (
        [("time_tag_common_sigma_ms", st.time_tag_common_sigma_ms)] if st.time_tag_common_sigma_ms else []
    )
    out += [
        "",
        *_toml_table(
            "cluster",
            [
                ("n_heads", st.n_heads),
                ("cone_half_angle_deg", st.cone_half_angle_deg),
                ("cone_axis", st.cone_axis),
                ("first_azimuth_deg", st.first_azimuth_deg),
                ("frame_A", "chordal mean of the body frames seen through each head's nominal mount"),
                *common,
            ],
        ),
    ]
    for h in w.cluster.heads:
        out += [
            "",
            *_toml_table(
                "star_trackers",
                [
                    ("index", h.index),
                    ("name", h.name),
                    ("q_TB_nominal", list(h.q_TB_nominal)),
                    ("rate_hz", h.rate_hz),
                    ("sigma_cross_arcsec", h.sigma_cross_arcsec),
                    ("sigma_roll_arcsec", h.sigma_roll_arcsec),
                    ("fov_half_angle_deg", h.fov_half_angle_deg),
                    ("sun_exclusion_deg", h.sun_exclusion_deg),
                    ("earth_exclusion_deg", h.earth_exclusion_deg),
                    ("earth_margin_height_m", h.earth_margin_height_m),
                    ("moon_exclusion_deg", h.moon_exclusion_deg),
                    *_head_specs(sc, h),
                ],
                array=True,
            ),
        ]
    return "\n".join(out) + "\n"


def _head_specs(sc, head):
    """The spec-sheet bounds of a head, written only where non-zero (absent = 0, docs/formats.md)."""
    from ..simulation.tracker_realism import declared_slow_error_parts, declared_tracker_specs

    slow, tt = declared_tracker_specs(sc.noise, sc.star_trackers, head.slow_error)
    parts = declared_slow_error_parts(head.slow_error)
    return [(k, v) for k, v in (("slow_error_sigma_arcsec", slow), *parts, ("time_tag_sigma_ms", tt)) if v]


def _q(q):
    return [float(x) for x in np.asarray(q, dtype=np.float64).tolist()]


def truth_document(result):
    """The ``truth.json`` document (a dict; schema in ``docs/formats.md``)."""
    from ..instruments.telescope import Q_VS0

    w = result.world
    sc, geo, motion, cluster = w.scenario, w.geometry, w.motion, w.cluster
    n = max(1, round(sc.scan.duration_s * sc.truth.attitude_rate_hz))
    t = np.arange(n + 1, dtype=np.float64) / sc.truth.attitude_rate_hz
    t = t[t <= sc.scan.duration_s + 1e-9]
    q_AB = cluster.true_q_AB()
    q_TA = cluster.true_q_TA()
    q_VS = geo.q_VS
    q_VA = compose(q_VS, compose(w.q_SB, conj(q_AB)))
    err_VA = rotvec_from_quat(compose(q_VA, conj(Q_VS0)))
    heads = []
    for p, h in enumerate(cluster.heads):
        heads.append(
            {
                "index": h.index,
                "name": h.name,
                "q_TB_nominal": _q(h.q_TB_nominal),
                "q_TB_true": _q(h.q_TB_true),
                "mount_error_T_arcsec": (w.mount_errors_T[p] / ARCSEC).tolist(),
                "q_TA": _q(q_TA[p]),
                "time_tag_offset_s": h.time_tag_offset_s,
            }
        )
    reg = result.registrations
    keep = result.telescope_keep
    tr = reg.truth
    res = motion.residual
    return {
        "format": "boresight-truth",
        "format_version": "1",
        "scenario": sc.scenario.name,
        "seed": w.seed,
        "time_scale": "UTC",
        "epoch": w.epoch.iso(9),
        "quaternion_convention": "scalar-first, passive, q_XY: v_X = C(q) v_Y",
        "attitude": {
            "rate_hz": sc.truth.attitude_rate_hz,
            "t_s": t.tolist(),
            "q_BI": motion.q_BI(t).tolist(),
            "omega_BI_B_rad_s": motion.omega_BI_B(t).tolist(),
        },
        "motion": {
            "q_BI0": _q(motion.q_BI0),
            "rate_rad_s": motion.rate,
            "axis": sc.scan.axis,
            "residual": {
                "amplitude_rad": res.amplitude.tolist(),
                "freq_hz": res.freq_hz.tolist(),
                "phase_rad": res.phase.tolist(),
                "axis": res.axis.tolist(),
            },
            "residual_rms_arcsec": (motion.residual_rms() / ARCSEC).tolist(),
        },
        "telescope": {
            "q_SB": _q(w.q_SB),
            "misalignment_S_arcsec": list(sc.truth.telescope_misalignment_arcsec),
            "q_VS": _q(q_VS),
            "ccd_roll_arcsec": sc.truth.ccd_roll_arcsec,
            "ccd_tilt_arcsec": list(sc.truth.ccd_tilt_arcsec),
            "ccd_offset_um": list(sc.truth.ccd_offset_um),
            "line_period_s": geo.line_period_s,
        },
        "star_trackers": {"q_AB": _q(q_AB), "heads": heads, **_tracker_realism_truth(result)},
        "alignment": {
            "q_VA": _q(q_VA),
            "q_VA_nominal": _q(Q_VS0),
            "error_V_arcsec": (err_VA / ARCSEC).tolist(),
            "error_angle_arcsec": float(np.linalg.norm(err_VA) / ARCSEC),
        },
        "telescope_registrations": {
            "written": keep.tolist(),
            "catalog_id": [int(x) for x in result.sky.ids[reg.star_index]],
            "t_s": tr.t_s.tolist(),
            "t_enter_s": tr.t_enter_s.tolist(),
            "column_px": tr.column_px.tolist(),
            "drift_px": tr.drift_px.tolist(),
            "mag": tr.magnitude.tolist(),
        },
        "faults": result.faults,
        "statistics": result.info,
    } | _truth_tail(result)


def _truth_tail(result):
    """The optional last keys of truth.json: ``true_motion`` then ``polygon``, where the run has them."""
    out = _true_motion_truth(result)
    if result.polygon is not None:
        out["polygon"] = _polygon_truth(result)
    return out


def _tracker_realism_truth(result):
    """``time_tag_model`` and ``slow_errors`` of truth.json ``star_trackers``, where the run has them."""
    from ..simulation.tracker_realism import slow_error_truth

    st = result.world.scenario.star_trackers
    out = {}
    if st.time_tag_sigma_ms or st.time_tag_common_sigma_ms:
        out["time_tag_model"] = {
            "sigma_ms": st.time_tag_sigma_ms,
            "common_sigma_ms": st.time_tag_common_sigma_ms,
            "explicit_offset_ms": list(result.world.scenario.faults.time_tag_offset_ms),
        }
    if any(h.slow_error is not None for h in result.world.cluster.heads):
        out["slow_errors"] = slow_error_truth(result.tracker_samples)
    return out


def _true_motion_truth(result):
    """truth.json ``true_motion`` (the per-star true motion) when the run's sky moves."""
    if result.true_motion is None:
        return {}
    from ..simulation.true_sky import true_motion_truth

    w = result.world
    reg, keep = result.registrations, result.telescope_keep
    return {
        "true_motion": true_motion_truth(
            result.sky,
            result.true_motion,
            w.epoch,
            0.5 * w.scenario.scan.duration_s,
            observed=reg.star_index[keep],
        )
    }


def _polygon_truth(result):
    from ..constants import DEG

    poly = result.polygon
    scan, reg = poly.scan, poly.registrations
    t0, t1 = poly.t_trackers_s
    k = np.arange(math.floor((t1 - t0) * POLYGON_TRUTH_RATE_HZ + 1e-9) + 1)
    t = t0 + k / POLYGON_TRUTH_RATE_HZ
    tr = reg.truth
    d = rotvec_from_quat(compose(poly.q_VA_warm, conj(poly.q_VA_cold)))
    return {
        "scan": {
            "lat_deg": scan.lat / DEG,
            "lon_deg": scan.lon / DEG,
            "height_m": scan.height,
            "azimuth_deg": scan.azimuth / DEG,
            "t_start_s": scan.t_start_s,
            "duration_s": scan.duration_s,
            "line_period_s": scan.line_period_s,
        },
        "t_trackers_s": list(poly.t_trackers_s),
        "warm_shift_arcsec": list(result.world.scenario.polygon.warm_shift_arcsec),
        "q_VB_cold": _q(poly.q_VB_cold),
        "q_VB_warm": _q(poly.q_VB_warm),
        "q_VA_cold": _q(poly.q_VA_cold),
        "q_VA_warm": _q(poly.q_VA_warm),
        "warm_minus_cold_V_arcsec": (d / ARCSEC).tolist(),
        "attitude": {
            "rate_hz": POLYGON_TRUTH_RATE_HZ,
            "t_s": t.tolist(),
            "q_BI": poly.q_BI(t).tolist(),
            "q_VI": poly.q_VI(t).tolist(),
            "omega_VI_V_rad_s": poly.omega_VI_V(t).tolist(),
        },
        "registrations": {
            "point_id": [int(x) for x in reg.point_id],
            "t_s": tr.t_s.tolist(),
            "t_enter_s": tr.t_enter_s.tolist(),
            "column_px": tr.column_px.tolist(),
            "drift_px": tr.drift_px.tolist(),
            "range_m": tr.range_m.tolist(),
            "X_E_m": tr.X_E.tolist(),
        },
        "lost": dict(reg.lost),
        "n_candidates": int(reg.n_candidates),
        "image_motion": dict(poly.image_motion),
    }


def _orbit_times(sc, result):
    step = sc.orbit.sample_step_s
    T = sc.scan.duration_s
    if result.polygon is not None:
        T = max(T, result.polygon.t_trackers_s[1])
    k = np.arange(math.floor(T / step + 1e-9) + 1)
    t_orb = k * step
    if t_orb[-1] < T:
        t_orb = np.append(t_orb, T)
    return t_orb


def _write_polygon(result, run):
    from .ground_files import write_ground_points_csv, write_ground_transits_csv

    w, poly = result.world, result.polygon
    p = w.scenario.polygon
    return [
        write_ground_points_csv(run / "ground_points.csv", poly.points, position_sigma_m=p.position_sigma_m),
        write_ground_transits_csv(
            run / "ground_transits.csv",
            w.epoch,
            poly.registrations,
            centroid_sigma_arcsec=p.centroid_sigma_arcsec,
            drift_sigma_px=w.scenario.noise.drift_sigma_px,
            line_period_s=poly.scan.line_period_s,
            pass_start_s=poly.scan.t_start_s,
            pass_duration_s=poly.scan.duration_s,
            chip_columns=w.geometry.chip_columns,
            tdi_stages=w.geometry.tdi_stages,
        ),
    ]


RUN_MARKER = "truth.json"
"""The file that marks a directory as a simulated run: only such a directory is ever replaced."""


def check_run_dir(run_dir):
    """A DirectoryWriteError now, before any work, when :func:`write_run` would refuse ``run_dir``
    (a path that is not a directory, or a non-empty directory that is not a simulated run)."""
    from .._atomic import DirectoryWriteError

    d = pathlib.Path(run_dir)
    if d.is_symlink() or (d.exists() and not d.is_dir()):
        raise DirectoryWriteError(f"{d}: exists and is not a directory; cannot write the simulated run there")
    if d.is_dir() and any(d.iterdir()) and not (d / RUN_MARKER).exists():
        raise DirectoryWriteError(
            f"{d}: an existing directory that is not a boresight simulated run (no {RUN_MARKER});"
            " refusing to replace it: give a new or empty directory"
        )


def write_run(result, run_dir):
    """Write the run directory of ``result`` as a whole; returns the paths written (in ``run_dir``).

    The files are written into a sibling temporary directory that then replaces ``run_dir``
    (:func:`boresight._atomic.atomic_directory`, docs/reliability.md §25): ``run_dir`` is the complete
    old run or the complete new one, never a mixture, and a failure midway leaves the old one (or
    nothing) and names the file that failed. An existing non-empty ``run_dir`` is replaced only if it
    is a simulated run (it holds :data:`RUN_MARKER`); files a user put in it are carried over.
    """
    from .._atomic import atomic_directory

    final = pathlib.Path(run_dir)
    with atomic_directory(final, marker=RUN_MARKER, kind="simulated run") as build:
        paths = _write_run_files(result, build.path)
    return [final / pathlib.Path(q).relative_to(build.path) for q in paths]


def _write_run_files(result, run):
    """The files of the run directory, written into ``run`` (the directory being built)."""
    w = result.world
    sc = w.scenario
    run = pathlib.Path(run)
    paths = [run / "instrument.toml"]
    write_text_atomic(paths[-1], instrument_toml(result))
    table = tabulate(w.orbit, _orbit_times(sc, result))
    paths.append(write_orbit_csv(run / "orbit.csv", table, object_name=sc.scenario.name))
    if sc.orbit.write_oem:
        paths.append(
            write_oem(run / "orbit.oem", table, creation_date=w.epoch.iso(3), object_name=sc.scenario.name)
        )
    rec = result.tracker_records
    paths.append(
        write_star_trackers_csv(
            run / "star_trackers.csv",
            w.epoch,
            rec.t_s,
            rec.tracker,
            rec.q_TI,
            rec.valid,
            rec.flags,
            head_names=[h.name for h in w.cluster.heads],
        )
    )
    reg, keep = result.registrations, result.telescope_keep
    chips = ",".join(str(c) for c in w.geometry.chip_columns)
    paths.append(
        write_telescope_stars_csv(
            run / "telescope_stars.csv",
            w.epoch,
            reg.t_s[keep],
            reg.chip[keep],
            reg.column_px[keep],
            reg.drift_px[keep],
            reg.magnitude[keep],
            mag_band=result.sky.mag_band or "G",
            extra=[("chip_columns", chips), ("tdi_stages", str(w.geometry.tdi_stages))],
        )
    )
    paths.append(write_csv(run / "catalog.csv", result.catalog, name=result.catalog.name))
    if result.polygon is not None:
        paths += _write_polygon(result, run)
    paths.append(write_text_atomic(run / "scenario.toml", sc.text))
    paths.append(write_text_atomic(run / "seed", f"{w.seed}\n"))
    doc = truth_document(result)
    paths.append(write_text_atomic(run / "truth.json", json.dumps(doc, indent=1, allow_nan=False) + "\n"))
    return paths
