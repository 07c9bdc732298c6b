"""Realistic star-tracker systematics of a scenario: slow errors per head and time-tag offsets.

The scenario keys (``docs/formats.md``, section scenario.toml) add to each head, on top of the
white noise and of the optional ``[noise] tracker_slow_error`` term:

* an **orbit-periodic thermal term** (``[noise] tracker_thermal_amplitude_arcsec``, period
  ``tracker_thermal_period_s``, default the orbit's period): a
  :class:`~boresight.instruments.slow_errors.PeriodicError` with that amplitude on each T axis and
  phases drawn uniformly per head and axis — the heads sit at different places of the bench and do
  not breathe in phase;
* a **field-of-view-dependent term** (``tracker_fov_error_arcsec``, correlation length
  ``tracker_fov_correlation_deg``): a :class:`~boresight.instruments.fov_error.FieldOfViewError`
  drawn per head;
* **time-tag offsets** (``[star_trackers] time_tag_sigma_ms`` per head, independent, and
  ``time_tag_common_sigma_ms`` shared by all heads, e.g. the time stamping of a common electronics
  unit), added to the explicit ``[faults] time_tag_offset_ms``.

Draws: the slow errors from the ``slow_errors`` role, per head in index order: the three thermal
phases (``uniform``, when the thermal term is on), then the field (when the FOV term is on); the
time tags from the ``time_tags`` role: one common standard normal, then one per head. Both roles are
appended at the end of :data:`boresight.simulation.world._ROLES`, so that a scenario without these
keys gives the files it always gave. :func:`declared_tracker_specs` is what a spec sheet states
(written to ``instrument.toml``); :func:`slow_error_truth` the realised errors (``truth.json``).
"""

import math

import numpy as np

from ..instruments.fov_error import FieldOfViewError, SlowErrorSum, slow_error_sigma_arcsec
from ..instruments.slow_errors import PeriodicError

__all__ = [
    "declared_tracker_specs",
    "head_slow_errors",
    "realism_enabled",
    "slow_error_truth",
    "time_tag_offsets_s",
]


def realism_enabled(noise, star_trackers):
    """True when any of the keys of this module is non-zero."""
    return bool(
        noise.tracker_thermal_amplitude_arcsec
        or noise.tracker_fov_error_arcsec
        or star_trackers.time_tag_sigma_ms
        or star_trackers.time_tag_common_sigma_ms
    )


def head_slow_errors(
    base, n_heads, rng, *, thermal_amplitude_arcsec, thermal_period_s, fov_sigma_arcsec, fov_correlation_deg
):
    """The slow error of each head: ``base`` alone when no new term is on, else a list of N sums.

    Parameters
    ----------
    base : GaussMarkovError or PeriodicError or None
        The ``[noise] tracker_slow_error`` term, common to all heads (kept first in each sum).
    n_heads : int
    rng : numpy.random.Generator
        The ``slow_errors`` role's Generator (draw order: module docstring).
    thermal_amplitude_arcsec, thermal_period_s : float
        Thermal term amplitude per axis ["] (0: off) and period [s].
    fov_sigma_arcsec, fov_correlation_deg : float
        Field-of-view term RMS per axis ["] (0: off) and correlation length [deg].

    Returns
    -------
    object or list
        ``base`` unchanged (the exact object of before) or one :class:`SlowErrorSum` per head.
    """
    if not thermal_amplitude_arcsec and not fov_sigma_arcsec:
        return base
    out = []
    for _ in range(int(n_heads)):
        terms = [] if base is None else [base]
        if thermal_amplitude_arcsec:
            phase = rng.uniform(0.0, 360.0, size=3)
            terms.append(
                PeriodicError(float(thermal_amplitude_arcsec), float(thermal_period_s), tuple(phase.tolist()))
            )
        if fov_sigma_arcsec:
            terms.append(FieldOfViewError.draw(rng, float(fov_sigma_arcsec), float(fov_correlation_deg)))
        out.append(SlowErrorSum(tuple(terms)))
    return out


def time_tag_offsets_s(explicit_ms, n_heads, rng, *, sigma_ms, common_sigma_ms):
    """Time-tag offset of each head [s] (``t_reported − t_true``), or ``None`` when none is drawn.

    ``explicit_ms`` are the ``[faults] time_tag_offset_ms`` (empty: 0 for every head); the drawn
    common and per-head offsets are added to them. Returns a list of N floats, or None when both σ
    are 0 (the caller then keeps its former value, bit for bit).
    """
    if not sigma_ms and not common_sigma_ms:
        return None
    n = int(n_heads)
    common = rng.standard_normal() * float(common_sigma_ms)
    own = rng.standard_normal(n) * float(sigma_ms)
    base = list(explicit_ms) if explicit_ms else [0.0] * n
    return [(b + common + o) * 1e-3 for b, o in zip(base, own.tolist(), strict=True)]


def declared_tracker_specs(noise, star_trackers, slow_error):
    """What the spec sheet of a head declares: ``(slow_error_sigma_arcsec, time_tag_sigma_ms)``.

    ``slow_error`` is one head's slow-error object (None: 0). The time-tag prior is the total 1σ of
    one head's offset, ``sqrt(time_tag_sigma_ms² + time_tag_common_sigma_ms²)``; the common part
    is declared apart (``[cluster] time_tag_common_sigma_ms`` of instrument.toml).
    """
    s = slow_error_sigma_arcsec(slow_error)
    tt = math.hypot(star_trackers.time_tag_sigma_ms, star_trackers.time_tag_common_sigma_ms)
    return s, tt


def declared_slow_error_parts(slow_error):
    """The spectral parts of a head's slow-error bound that its spec sheet states (instrument.toml).

    Returns ``[(key, value), ...]``: ``slow_error_periodic_sigma_arcsec`` (amplitude / √2 of the
    largest axis) with ``slow_error_period_s`` for a single orbit-periodic (thermal) term, and
    ``slow_error_fov_sigma_arcsec`` with ``slow_error_fov_correlation_deg`` for a single
    field-of-view term. A spec sheet gives these apart (a thermal term at the orbit period, a
    low-spatial-frequency error over the field); the estimator then propagates each with its own
    spectrum instead of spreading the whole bound as one exponential process, which under-states a
    head's mount error where the parts stay nearly constant over the scan (docs/accuracy.md). A
    Gauss-Markov term, or several terms of one kind, stay in the rest of the bound; ``None`` has no
    parts.
    """
    terms = slow_error.terms if isinstance(slow_error, SlowErrorSum) else (slow_error,)
    periodic = [x for x in terms if isinstance(x, PeriodicError)]
    fov = [x for x in terms if isinstance(x, FieldOfViewError)]
    out = []
    if len(periodic) == 1:
        out += [("slow_error_periodic_sigma_arcsec", slow_error_sigma_arcsec(periodic[0])),
                ("slow_error_period_s", float(periodic[0].period_s))]  # fmt: skip
    if len(fov) == 1:
        out += [("slow_error_fov_sigma_arcsec", slow_error_sigma_arcsec(fov[0])),
                ("slow_error_fov_correlation_deg", float(fov[0].correlation_deg))]  # fmt: skip
    return out


def slow_error_truth(samples):
    """Per head: the realised slow error over the simulated samples (truth.json ``slow_error``).

    Returns a list of dicts ``{index, name, model, declared_sigma_arcsec, rms_T_arcsec (a_p, b_p,
    c_p), std_T_arcsec (about the mean over the samples: what a constant mount cannot absorb),
    rms_arcsec (all axes), min_T_arcsec, max_T_arcsec}`` plus the ``thermal`` and ``fov`` parameters,
    for the samples given (one :class:`~boresight.instruments.star_tracker.StarTrackerSamples` per
    head, valid or not).
    """
    from ..constants import ARCSEC

    out = []
    for s in samples:
        e = np.asarray(s.slow_error_T) / ARCSEC
        se = s.head.slow_error
        terms = se.terms if isinstance(se, SlowErrorSum) else (() if se is None else (se,))
        entry = {
            "index": s.head.index,
            "name": s.head.name,
            "model": [type(x).__name__ for x in terms],
            "declared_sigma_arcsec": slow_error_sigma_arcsec(se),
        }
        if e.size:
            entry |= {
                "rms_T_arcsec": np.sqrt(np.mean(e**2, axis=0)).tolist(),
                "std_T_arcsec": np.std(e, axis=0).tolist(),
                "rms_arcsec": float(np.sqrt(np.mean(e**2))),
                "min_T_arcsec": e.min(axis=0).tolist(),
                "max_T_arcsec": e.max(axis=0).tolist(),
            }
        for x in terms:
            if isinstance(x, PeriodicError):
                entry["thermal"] = {
                    "amplitude_arcsec": list(x.amplitude_arcsec),
                    "period_s": x.period_s,
                    "phase_deg": list(x.phase_deg),
                }
            if isinstance(x, FieldOfViewError):
                entry["fov"] = {"sigma_arcsec": list(x.sigma_arcsec), "correlation_deg": x.correlation_deg}
        out.append(entry)
    return out
