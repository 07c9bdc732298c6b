"""The cluster attitude from the heads: resample, fuse, keep the long runs, smooth.

One chain serves the calibration, ``boresight refine`` and the tracker-only reconstruction:

* :func:`fuse_calibrated_heads` puts the heads onto the union of their time tags
  (:func:`~.head_samples.resample_heads`), fuses them with known mounts q_TA and full 3x3 weights
  (:func:`~.cluster_attitude.fuse_heads`) and marks the fused samples that lie in stretches long
  enough for the smoother (:func:`long_runs`);
* :func:`cluster_attitude_model` smooths those samples into a
  :class:`~.attitude_errors.ClusterAttitudeModel` (the attitude and its linear error model);
* :func:`inconsistent_samples` is the one head-consistency test of every consumer of fused tracker
  data (docs/reliability.md §13): a fused sample whose heads disagree beyond χ²(3(n − 1)) at the
  false-alarm probability :data:`FUSION_FALSE_ALARM` is never used. The calibration leaves such
  samples out of its mount solve and fusion; :func:`fuse_calibrated_heads` leaves them out of the
  kept samples and reports them by interval and head (:func:`inconsistent_intervals`), so that a
  reconstruction never outputs a sample its heads disagree on;
* :func:`gap_intervals` and :func:`tracker_gaps` report where the data stop for longer than
  ``max_gap``: the same split as :func:`long_runs` and the smoother's segments, so that a gap the
  report lists is exactly a place the cluster attitude is not bridged (docs/reliability.md §9).

The calibration solves the mounts between resampling and fusing, so it calls
:func:`~.head_samples.resample_heads` itself and then :func:`long_runs` and
:func:`cluster_attitude_model` on its fusion.
"""

import itertools
from dataclasses import dataclass

import numpy as np

from .attitude_errors import ClusterAttitudeModel
from .cluster_attitude import ClusterAttitude, fuse_heads
from .head_samples import resample_heads

__all__ = [
    "FUSION_FALSE_ALARM",
    "FusedHeads",
    "cluster_attitude_model",
    "fuse_calibrated_heads",
    "gap_intervals",
    "inconsistent_intervals",
    "inconsistent_samples",
    "long_runs",
    "tracker_gaps",
]

FUSION_FALSE_ALARM = 1e-6
"""False-alarm probability of the per-sample head-consistency χ² test (docs/reliability.md §13)."""


def inconsistent_samples(fused, false_alarm=FUSION_FALSE_ALARM):
    """Mask of the valid fused samples whose heads disagree: ``χ² > χ²_isf(false_alarm, dof)``.

    Parameters
    ----------
    fused : ClusterAttitude
        A fusion of :func:`~.cluster_attitude.fuse_heads` (``chi2``, ``dof`` = 3(n − 1), ``valid``).
    false_alarm : float
        Probability that a consistent sample fails the test.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    from scipy.special import chdtri  # χ² inverse survival, as scipy.stats.chi2.isf (seconds to import)

    with np.errstate(invalid="ignore"):
        limit = chdtri(np.maximum(fused.dof, 1), false_alarm)
        return fused.valid & (fused.dof > 0) & ~(fused.chi2 <= limit)


def inconsistent_intervals(t, bad, used, max_gap):
    """Runs of inconsistent samples: ``(t_first, t_last, n_samples, heads)`` per run.

    ``heads`` are the positions (into the fused heads) that contributed to any sample of the run.
    """
    out = []
    idx = np.flatnonzero(bad)
    if idx.size == 0:
        return ()
    for run in np.split(idx, np.flatnonzero(np.diff(t[idx]) > max_gap) + 1):
        heads = tuple(int(p) for p in np.flatnonzero(np.any(used[:, run], axis=1)))
        out.append((float(t[run[0]]), float(t[run[-1]]), int(run.size), heads))
    return tuple(out)


def _runs(t, ok, max_gap):
    """Index arrays of the runs of ``ok`` samples whose steps are all ≤ ``max_gap``."""
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    return np.split(idx, np.flatnonzero(np.diff(t[idx]) > max_gap) + 1)


def long_runs(t, ok, max_gap, window):
    """Mask of the ``ok`` samples in runs (steps ≤ max_gap) of at least ``window`` samples."""
    keep = np.zeros(t.size, dtype=bool)
    for seg in _runs(t, ok, max_gap):
        if seg.size >= window:
            keep[seg] = True
    return keep


def gap_intervals(t, ok, max_gap):
    """``(t_last_before, t_first_after)`` [s] of every step > ``max_gap`` between ``ok`` samples.

    The split of :func:`long_runs` (and of the smoother's segments): only gaps between samples,
    none before the first or after the last.
    """
    runs = _runs(np.asarray(t, dtype=np.float64), ok, max_gap)
    return tuple((float(t[a[-1]]), float(t[b[0]])) for a, b in itertools.pairwise(runs))


def tracker_gaps(segments, heads, max_gap):
    """Every gap of the tracker data, per head and for the fused cluster attitude (result.json ``gaps``).

    Parameters
    ----------
    segments : sequence of (int, int, float, float)
        The segments of the cluster attitude model (``SmootherAccounting.segments``: first and last
        sample index and time); the fused gaps are the intervals between them.
    heads : sequence of (int, str, ndarray, ndarray of bool)
        Per head: index, name, time tags [s] of all its records and their usable flags.
    max_gap : float
        The largest step [s] the cluster stage bridges (``[cluster] max_gap_s``): a step above it is a gap.

    Returns
    -------
    dict
        ``threshold_s``; ``cluster``: rows ``start_s``, ``end_s``, ``duration_s``, ``heads`` (the heads
        without a usable sample inside the gap) and ``heads_with_data`` (the others: too few together,
        or in a stretch too short for the smoother); ``heads``: per head ``head``, ``name``,
        ``first_s`` / ``last_s`` (its first and last usable sample, None when it has none),
        ``n_gaps``, ``total_s`` and ``gaps`` (rows ``start_s``, ``end_s``, ``duration_s``, ``heads`` =
        [that head], ``records_inside``: records inside the gap, all unusable — 0 for a telemetry
        gap, more for a stretch the head reported invalid or rejected). Rows in time order.
    """
    usable = []
    per_head = []
    for index, name, t, ok in heads:
        t, ok = np.asarray(t, dtype=np.float64), np.asarray(ok, dtype=bool)
        tu = t[ok]
        usable.append((int(index), tu))
        rows = []
        for a, b in gap_intervals(t, ok, max_gap):
            inside = int(np.count_nonzero((t > a) & (t < b)))
            rows.append({"start_s": a, "end_s": b, "duration_s": b - a, "heads": [int(index)],
                         "records_inside": inside})  # fmt: skip
        per_head.append(
            {
                "head": int(index),
                "name": name,
                "first_s": float(tu[0]) if tu.size else None,
                "last_s": float(tu[-1]) if tu.size else None,
                "n_gaps": len(rows),
                "total_s": float(sum(r["duration_s"] for r in rows)),
                "gaps": rows,
            }
        )
    cluster = []
    for (_, _, _, a), (_, _, b, _) in itertools.pairwise(segments):
        a, b = float(a), float(b)
        have = [p for p, tu in usable if np.any((tu > a) & (tu < b))]
        cluster.append(
            {
                "start_s": a,
                "end_s": b,
                "duration_s": b - a,
                "heads": [p for p, _ in usable if p not in have],
                "heads_with_data": have,
            }
        )
    return {"threshold_s": float(max_gap), "cluster": cluster, "heads": per_head}


@dataclass(frozen=True)
class FusedHeads:
    """The fused cluster attitude on the union of the heads' time tags (:func:`fuse_calibrated_heads`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        The grid [s]: the union of the time tags of the heads with a usable sample.
    fused : ClusterAttitude
        The fusion on that grid.
    keep : ndarray of bool, shape (N,)
        Valid fused samples whose heads agree (:func:`inconsistent_samples`), in stretches of at
        least ``window`` samples (:func:`long_runs`).
    inconsistent : ndarray of bool, shape (N,)
        Valid fused samples that fail the head-consistency test (never kept).
    inconsistent_runs : tuple of (float, float, int, tuple of int)
        Their runs (:func:`inconsistent_intervals`).
    """

    t: np.ndarray
    fused: ClusterAttitude
    keep: np.ndarray
    inconsistent: np.ndarray
    inconsistent_runs: tuple


def fuse_calibrated_heads(
    t_heads, q_TI_heads, valid_heads, q_TA, sigma_cross, sigma_roll, *, max_gap, max_rate, window
):
    """Resample the heads onto the union of their tags, fuse them with known mounts, mark long runs.

    Parameters
    ----------
    t_heads, q_TI_heads, valid_heads : sequences of length H
        Per head: time tags [s], reported q_{T_p I}, usable flags.
    q_TA : array_like, shape (H, 4)
        Mount of each head relative to the cluster frame A.
    sigma_cross, sigma_roll : float or array_like, shape (H,)
        Head noise 1σ [rad] across and about the boresight.
    max_gap, max_rate : float
        Largest tracker step [s] interpolated across; fastest plausible turn [rad/s].
    window : int
        Smoother window [samples]: the shortest stretch kept.

    Returns
    -------
    FusedHeads
    """
    have = [p for p in range(len(t_heads)) if np.any(np.asarray(valid_heads[p], dtype=bool))]
    t = np.unique(np.concatenate([np.asarray(t_heads[p], dtype=np.float64) for p in have]))
    q, v, _ = resample_heads(t_heads, q_TI_heads, valid_heads, t, max_gap=max_gap, max_rate=max_rate)
    fused = fuse_heads(q, v, q_TA, sigma_cross, sigma_roll)
    bad = inconsistent_samples(fused)
    return FusedHeads(
        t=t,
        fused=fused,
        keep=long_runs(t, fused.valid & ~bad, max_gap, window),
        inconsistent=bad,
        inconsistent_runs=inconsistent_intervals(t, bad, fused.used, max_gap),
    )


def cluster_attitude_model(t, q_AI, cov, keep, *, window, order, max_gap):
    """:class:`~.attitude_errors.ClusterAttitudeModel` of the samples ``keep`` of a fused attitude."""
    return ClusterAttitudeModel(t[keep], q_AI[keep], cov[keep], window=window, order=order, max_gap=max_gap)
