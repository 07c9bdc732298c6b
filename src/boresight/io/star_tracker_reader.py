"""Validating reader of ``star_trackers.csv``: stage 1 of calibrate, "load and account".

:func:`read_star_trackers` reads the file that :mod:`boresight.io.telemetry` writes (format:
``docs/formats.md``) and refuses anything else with one :class:`~boresight.errors.ParseError` naming
file, line, field and text (docs/reliability.md §1-3, 8, 23-24; text rules in :mod:`boresight._lexing`,
rules shared with the telescope reader in :mod:`boresight.io._telemetry_common`). What it accepts
is accounted per head: ``n_in = n_used + Σ rejected[reason]``
(:class:`~boresight.io._telemetry_common.StreamAccounting`), and repairs that keep a record
(renormalised quaternions, undone sign flips, reordered records) are counted beside.

Star trackers (per head, in canonical order: increasing ``t_s``)
---------------------------------------------------------------
* Header: ``format``, ``format_version`` (1), ``time_scale`` (UTC, TAI, TT, TDB), ``epoch``, ``frames``,
  ``quaternion`` and ``flags`` must be exactly the declarations of the format (the convention is
  declared, never guessed: a scalar-last or active file is refused), ``records`` must equal the
  number of records (a truncated file), ``trackers`` (optional) declares the head indices.
* Record-level defects (docs/reliability.md §26), each an error naming the line and time tag when
  ``strict`` (the default), else the record is rejected with the reason in brackets and the others
  are read as if it were absent: ``|t_s| > 1e11`` (``bad_time``); a NaN/Inf component or a zero norm
  (``bad_quaternion``); ``|‖q‖ − 1| > 1e-3`` (``bad_norm``); ``valid`` not 0/1 or not 1 exactly when
  ``flags == 0``, flag bits other than 1 sun, 2 earth, 4 moon, 8 dropout (``bad_flags``); a head
  index that the instrument (or the ``trackers`` header line) does not declare (``unknown_head``,
  counted for the stream only). ``1e-6 < |‖q‖ − 1| ≤ 1e-3`` is renormalised and counted
  (``renormalized``).
* Flagged records are kept (``use`` false) and rejected by their first bit in the order dropout,
  sun, earth, moon.
* Time tags strictly increase per head. An earlier tag or a repeated one is an error naming both
  lines, unless asked: ``sort=True`` puts records in canonical order and counts the descents of
  each head's file order as ``out_of_order``; ``dedupe=True`` drops a repeated record identical to
  the first (up to the quaternion's sign) as ``duplicate`` and all copies of a repeat with other
  values as ``duplicate_conflict`` (no guess which one is right). With ``sort=True`` the output does
  not depend on the order of the file's lines, bit for bit (only ``line`` does). The stream also
  counts ``file_order_breaks``: descents of the ``(t_s, tracker)`` order that ``docs/formats.md``
  promises (e.g. two heads' records swapped), harmless per head and never an error.
* Signs (docs/reliability.md §4): heads write each sample with ``q0 ≥ 0``, so a series is not continuous.
  The reader makes each head's series sign-continuous over its valid records (the first valid
  record canonical; an invalid record takes the sign nearest to the previous valid one) and counts
  the records it negated (``sign_flip``). Negation is exact, so negating any subset of the input
  quaternions gives bit-identical arrays; ``negated`` says which were turned.
* Outliers (docs/reliability.md §13): with the heads' noise known (``instrument``), each valid record is
  predicted from its two nearest valid neighbours by geodesic interpolation (extrapolation at a
  segment's end); a constant rate cancels exactly, so a jump that no smooth rate explains shows as a
  residual ``e`` (T axes) with ``χ² = Σ e_k² / (σ_k² (1 + (1 − f)² + f²))``, σ = (roll, cross,
  cross). Records above ``outlier_sigma²`` that are local maxima are flagged ``outlier_rate`` and the
  test repeats without them (a spike's neighbours are not blamed).
* Excluded intervals (docs/reliability.md §12): per head, the runs of records of each flag bit, of outliers,
  and the gaps (``Δt > max_gap_s``) as ``gap`` intervals with no records.

Other layouts (docs/flight-data.md)
-----------------------------------
:func:`read_star_trackers_mapped` reads the files a telemetry mapping names (one CSV of all heads,
one CSV or one CCSDS AEM per head; :mod:`boresight.io.mapped_csv`, :mod:`boresight.io.aem_reader`),
converts them to scalar-first q_TI and seconds after the run epoch, and applies every rule above to
the converted records; each conversion is counted in ``repaired``. Without ``valid`` and ``flags``
every record is valid; with ``valid`` alone an invalid record is rejected as ``invalid``.
"""

import pathlib
import re
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._lexing import FileLines, check_columns, stream_table
from ..attitude import compose, conj, quat_from_rotvec, rotvec_from_quat
from ..constants import ARCSEC
from ..errors import InputError, ParseError
from ..frames.time import Epoch
from ._telemetry_common import (
    MAX_T_S,
    RecordDefects,
    StreamAccounting,
    check_records,
    common_header,
    first_index,
    frozen_array,
    order_and_dupes,
)
from .aem_message import seconds_between
from .aem_reader import read_aem_with_lines
from .mapped_csv import TimeReference, check_mapped_records, mapped_time, read_mapped_table
from .telemetry import (
    QUATERNION_CONVENTION,
    STAR_TRACKER_COLUMNS,
    STAR_TRACKER_FLAGS,
    STAR_TRACKER_FORMAT,
)

__all__ = [
    "FLAG_ORDER",
    "HEAD_REASONS",
    "HEAD_REPAIRS",
    "RECORD_REASONS",
    "ST_FRAMES",
    "ExcludedInterval",
    "HeadData",
    "StarTrackerData",
    "head_from_records",
    "read_star_trackers",
    "read_star_trackers_mapped",
]

ST_FRAMES = "T = star-tracker head frame (boresight = first axis), I = GCRS axes"
FLAG_ORDER = ((8, "dropout"), (1, "sun"), (2, "earth"), (4, "moon"))
"""Flag bits in the order that picks a flagged record's rejection reason."""
RECORD_REASONS = ("bad_time", "bad_quaternion", "bad_norm", "bad_flags", "unknown_head")
"""Record-level defects of a star-tracker record, in the order of the checks (``strict=False``)."""
HEAD_REASONS = (
    *RECORD_REASONS[:-1],
    "duplicate",
    "duplicate_conflict",
    "dropout",
    "sun",
    "earth",
    "moon",
    "outlier_rate",
)
"""Rejection reasons of a star-tracker record of a head (``unknown_head`` is counted for the stream)."""
HEAD_REPAIRS = ("renormalized", "sign_flip", "out_of_order")
"""Counted repairs of kept star-tracker records."""
_ALL_BITS = sum(STAR_TRACKER_FLAGS)
_INVALID_BIT = 16
"""Internal flag of a mapped file's invalid record without flags (``valid`` column only): ``invalid``."""
_FLAGS_DECL = "bitmask " + " ".join(f"{k}={v}" for k, v in STAR_TRACKER_FLAGS.items()) + "; 0 = valid"
_ST_KEYS = (
    "format",
    "format_version",
    "time_scale",
    "epoch",
    "frames",
    "quaternion",
    "trackers",
    "flags",
    "records",
)
_ST_REQUIRED = ("format", "format_version", "time_scale", "epoch", "frames", "quaternion", "flags", "records")


@dataclass(frozen=True)
class ExcludedInterval:
    """A run of one head's records excluded for ``reason`` (a flag bit name, ``outlier_rate``) or a
    ``gap`` without records: first and last time tag [s] (for a gap: the records around it)."""

    reason: str
    start_s: float
    stop_s: float
    n_records: int


@dataclass(frozen=True)
class HeadData:
    """One head's records in canonical order (increasing ``t_s``), duplicates removed.

    Attributes
    ----------
    index : int
        Head index (as in ``instrument.toml``).
    name : str or None
        Its name from the file header or the instrument.
    t_s : ndarray, shape (n,)
        Reported time tags [s after the epoch], strictly increasing.
    q_TI : ndarray, shape (n, 4)
        Reported q_TI (scalar first, passive), unit within 1e-6, sign-continuous.
    valid : ndarray of bool, shape (n,)
    flags : ndarray of int64, shape (n,)
    outlier : ndarray of bool, shape (n,)
        Flagged by the rate test (docs/reliability.md §13).
    use : ndarray of bool, shape (n,)
        ``valid & ~outlier``: the records the pipeline may use.
    negated : ndarray of bool, shape (n,)
        ``q_TI`` is minus the file's quaternion (made continuous).
    renormalized : ndarray of bool, shape (n,)
    line : ndarray of int64, shape (n,)
        File line of each record (the only field that depends on the file's line order).
    excluded : tuple of ExcludedInterval
    accounting : StreamAccounting
    """

    index: int
    name: str | None
    t_s: np.ndarray
    q_TI: np.ndarray
    valid: np.ndarray
    flags: np.ndarray
    outlier: np.ndarray
    use: np.ndarray
    negated: np.ndarray
    renormalized: np.ndarray
    line: np.ndarray
    excluded: tuple
    accounting: StreamAccounting


@dataclass(frozen=True)
class StarTrackerData:
    """A validated ``star_trackers.csv``: header (values and their lines), epoch, one :class:`HeadData`
    per head (by index; every head of the instrument, or of the header and the data)."""

    path: str
    epoch: Epoch
    header: MappingProxyType
    header_lines: MappingProxyType
    heads: tuple
    accounting: StreamAccounting

    def head(self, index):
        """The :class:`HeadData` of head ``index``."""
        for h in self.heads:
            if h.index == index:
                return h
        raise InputError(f"no head {index} in {self.path}; heads: {[h.index for h in self.heads]}")


def _trackers_decl(header):
    """``{index: name}`` from ``# trackers: 0=ST1 1=ST2``, or None when absent / 'see instrument.toml'."""
    decl = header.values.get("trackers")
    if decl is None or decl == "see instrument.toml":
        return None
    out = {}
    for tok in decl.split():
        m = re.fullmatch(r"(\d{1,6})=(\S+)", tok)
        if m is None:
            raise header.error("trackers", f"expected 'INDEX=NAME' items separated by spaces, got {tok!r}")
        k = int(m[1])
        if k in out:
            raise header.error("trackers", f"head index {k} declared twice")
        out[k] = m[2]
    if not out:
        raise header.error("trackers", "no heads declared")
    return out


def _runs(mask):
    """(start, stop) index pairs (inclusive) of the runs of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]]).astype(np.int8)
    d = np.diff(m)
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1


def _sign_continuous(q, valid):
    """Signs s (±1, shape (n,)) making ``s q`` continuous over the valid records."""
    n = q.shape[0]
    s = np.ones(n)
    if n == 0:
        return s
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        idx = np.arange(n)
    qv = q[idx]
    step = np.where(np.einsum("ij,ij->i", qv[1:], qv[:-1]) < 0.0, -1.0, 1.0)
    first = qv[0]
    nz = first[np.flatnonzero(first)[0]] if np.any(first) else 1.0
    s0 = 1.0 if (first[0] > 0 or (first[0] == 0 and nz > 0)) else -1.0
    s_chain = s0 * np.concatenate([[1.0], np.cumprod(step)])
    s[idx] = s_chain
    rest = np.setdiff1d(np.arange(n), idx)
    if rest.size:
        # reference: the last chain record before, else the first one after
        pos = np.searchsorted(idx, rest) - 1
        pos[pos < 0] = 0
        ref = idx[pos]
        d_raw = np.einsum("ij,ij->i", q[rest], q[ref])
        s[rest] = np.where(d_raw * s[ref] < 0.0, -1.0, 1.0)
    return s


def _spike_outliers(t, q, sigma, threshold, max_gap_s, max_rounds=50):
    """Mask of records (all valid, sign-continuous, t increasing) whose jump no smooth rate explains."""
    n = t.size
    out = np.zeros(n, bool)
    keep = np.arange(n)
    var0 = np.asarray(sigma, dtype=np.float64) ** 2
    for _ in range(max_rounds):
        m = keep.size
        if m < 3:
            break
        tt, qq = t[keep], q[keep]
        near = np.diff(tt) <= max_gap_s  # link i -> i+1
        i = np.arange(m)
        link_l = np.concatenate([[False], near])  # i-1 -> i
        link_r = np.concatenate([near, [False]])  # i -> i+1
        link_rr = np.concatenate([link_r[1:], [False]])  # i+1 -> i+2
        link_ll = np.concatenate([[False], link_l[:-1]])  # i-2 -> i-1
        a = np.full(m, -1)
        b = np.full(m, -1)
        both = link_l & link_r
        a[both], b[both] = i[both] - 1, i[both] + 1
        right = ~both & link_r & link_rr
        a[right], b[right] = i[right] + 1, i[right] + 2
        left = ~both & ~right & link_l & link_ll
        a[left], b[left] = i[left] - 1, i[left] - 2
        tested = a >= 0
        chi2 = np.zeros(m)
        if np.any(tested):
            it, ia, ib = i[tested], a[tested], b[tested]
            f = (tt[it] - tt[ia]) / (tt[ib] - tt[ia])
            r_ab = rotvec_from_quat(compose(qq[ib], conj(qq[ia])))
            q_pred = compose(quat_from_rotvec(f[:, None] * r_ab), qq[ia])
            e = rotvec_from_quat(compose(qq[it], conj(q_pred)))
            var = var0 * (1.0 + (1.0 - f) ** 2 + f**2)[:, None]
            chi2[tested] = np.sum(e**2 / var, axis=1)
        left_chi = np.concatenate([[0.0], chi2[:-1]])
        right_chi = np.concatenate([chi2[1:], [0.0]])
        bad = (chi2 > threshold**2) & (chi2 >= left_chi) & (chi2 >= right_chi)
        if not np.any(bad):
            break
        out[keep[bad]] = True
        keep = keep[~bad]
    return out


def _excluded(t, flags, outlier, max_gap_s, flag_order=FLAG_ORDER):
    out = []
    for bit, reason in flag_order:
        for a, b in zip(*_runs(flags & bit != 0), strict=True):
            out.append(ExcludedInterval(reason, float(t[a]), float(t[b]), int(b - a + 1)))
    for a, b in zip(*_runs(outlier), strict=True):
        out.append(ExcludedInterval("outlier_rate", float(t[a]), float(t[b]), int(b - a + 1)))
    if max_gap_s is not None and t.size > 1:
        for k in np.flatnonzero(np.diff(t) > max_gap_s):
            out.append(ExcludedInterval("gap", float(t[k]), float(t[k + 1]), 0))
    out.sort(key=lambda e: (e.start_s, e.reason))
    return tuple(out)


def _head_data(
    path, lines, index, name, rows, t, q_raw, q, valid, flags, renorm, line_no, opts, noise, defects
):
    sort, dedupe, outlier_sigma, max_gap_s, flag_order, conversions = opts
    tr, qr = t[rows], q_raw[rows]

    def same(i, j):
        return np.all(qr[i] == qr[j], axis=1) | np.all(qr[i] == -qr[j], axis=1)

    order, keep, n_reord, n_dup, n_conf = order_and_dupes(
        path,
        lines,
        tr,
        line_no[rows],
        same,
        sort=sort,
        dedupe=dedupe,
        what=f" (tracker {index})",
        strict=True,
    )
    sel = rows[order[keep]]
    n_in = int(rows.size) + sum(defects.values())
    return head_from_records(
        index, name, t[sel], q[sel], valid[sel], flags[sel], renorm[sel], line_no[sel],
        noise=noise, outlier_sigma=outlier_sigma, max_gap_s=max_gap_s, flag_order=flag_order,
        rejected={**defects, "duplicate": n_dup, "duplicate_conflict": n_conf},
        repaired={"out_of_order": n_reord, **dict.fromkeys(conversions, n_in)},  # every record converted
        n_in=n_in,
    )  # fmt: skip


def head_from_records(
    index, name, t, q, valid, flags, renormalized, line, *, noise, outlier_sigma=8.0, max_gap_s=None,
    flag_order=FLAG_ORDER, rejected=None, repaired=None, n_in=None,
):  # fmt: skip
    """One head's :class:`HeadData` from its ordered, unique records: the per-head rules of every
    tracker input (the CSV readers and the in-memory inputs of :mod:`boresight.jobs.inputs`).

    The quaternions (unit norm, ``renormalized`` marking the records that were renormalised) are made
    sign-continuous, the valid records tested for rate spikes (``outlier_sigma`` with the head's
    ``noise = (σ_cross ["], σ_roll ["], rate [Hz])``; no test when None), and every record counted:
    not used by its first flag reason, as an outlier, or used. ``rejected`` and ``repaired`` add the
    caller's counts (defects, duplicates; reordering, conversions), ``n_in`` the records given (default
    the records here).
    """
    s = _sign_continuous(q, valid)
    q = q * s[:, None]
    gap = max_gap_s
    if gap is None:
        if noise is not None:
            gap = 3.5 / noise[2]
        elif t.size > 1:
            gap = 3.5 * float(np.median(np.diff(t)))
    outlier = np.zeros(t.size, bool)
    if noise is not None:
        iv = np.flatnonzero(valid)
        sigma = np.array([noise[1], noise[0], noise[0]]) * ARCSEC
        outlier[iv] = _spike_outliers(t[iv], q[iv], sigma, outlier_sigma, gap)
    counts = dict.fromkeys(HEAD_REASONS, 0)
    counts.update(rejected or {})
    left = np.ones(t.size, bool)
    for bit, reason in flag_order:
        m = left & (flags & bit != 0)
        counts[reason] = int(m.sum())
        left &= ~m
    counts["outlier_rate"] = int(outlier.sum())
    use = valid & ~outlier
    fixes = {"renormalized": int(np.sum(renormalized)), "sign_flip": int(np.sum(s < 0)), "out_of_order": 0}
    fixes.update(repaired or {})
    n = int(t.size) if n_in is None else int(n_in)
    acc = StreamAccounting(f"star_trackers[{index}]", n, int(use.sum()), counts, fixes)
    return HeadData(
        index=index,
        name=name,
        t_s=frozen_array(t),
        q_TI=frozen_array(q),
        valid=frozen_array(valid),
        flags=frozen_array(flags),
        outlier=frozen_array(outlier),
        use=frozen_array(use),
        negated=frozen_array(s < 0),
        renormalized=frozen_array(renormalized),
        line=frozen_array(line),
        excluded=_excluded(t, flags, outlier, gap, flag_order),
        accounting=acc,
    )


@dataclass
class _Records:
    """One file's records before the record-level checks (what a loader gives :func:`_validate`)."""

    path: pathlib.Path
    lines: object
    header: object
    declared: dict | None
    t: np.ndarray
    q_raw: np.ndarray
    trk: np.ndarray
    valid_i: np.ndarray
    flags: np.ndarray
    line_no: np.ndarray
    bad_time: np.ndarray | None = None
    invalid_bit: bool = False
    conversions: tuple = ()
    only_head: int | None = None
    fields: dict | None = None


def _validate(rec, instrument, opts, strict):
    """The record-level checks, the heads and their accounting of one file (module docstring).

    Returns ``(heads, n_unknown, n_file_order_breaks)``.
    """
    path, lines, line_no, t, q_raw = rec.path, rec.lines, rec.line_no, rec.t, rec.q_raw
    trk, valid_i, flags, declared = rec.trk, rec.valid_i, rec.flags, rec.declared
    bad = RecordDefects(path, lines, line_no, t, RECORD_REASONS, strict=strict, fields=rec.fields)
    if rec.bad_time is not None:
        bad.check(
            rec.bad_time, "bad_time", "t_s", "invalid date-time (a field out of range)", with_time=False
        )
    bad.check(
        ~(np.abs(t) <= MAX_T_S),
        "bad_time",
        "t_s",
        f"time tag out of range (|t_s| <= {MAX_T_S:g})",
        with_time=False,
    )
    bad_q = ~np.isfinite(q_raw)
    if np.any(bad_q & bad.ok[:, None]):
        j = int(np.argwhere(bad_q & bad.ok[:, None])[0, 1])
        bad.check(np.any(bad_q, axis=1), "bad_quaternion", f"q{j}", "non-finite quaternion component")
    with np.errstate(over="ignore", invalid="ignore"):
        norm = np.sqrt(np.einsum("ij,ij->i", q_raw, q_raw))
    bad.check(norm == 0.0, "bad_quaternion", "q0", "zero-norm quaternion")
    off = np.abs(norm - 1.0)
    far = ~(off <= 1e-3) & bad.ok
    if np.any(far):
        i = first_index(far)
        bad.check(
            far,
            "bad_norm",
            "q0",
            f"quaternion norm {float(norm[i])!r} differs from 1 by more than 1e-3 "
            "(a units or format bug: expected unit q_TI, scalar first)",
        )
    renorm = off > 1e-6
    del off
    q = q_raw
    if np.any(renorm):  # a copy only when some record is repaired (bounded memory)
        q = q_raw.copy()
        with np.errstate(invalid="ignore", divide="ignore"):
            q[renorm] /= norm[renorm, None]
    bad.check(valid_i > 1, "bad_flags", "valid", "expected valid = 0 or 1")
    allowed_bits = _ALL_BITS | (_INVALID_BIT if rec.invalid_bit else 0)
    bad.check(
        flags & ~allowed_bits != 0, "bad_flags", "flags", f"unknown flag bits (declared: {_FLAGS_DECL})"
    )
    valid = valid_i == 1
    bad.check(valid != (flags == 0), "bad_flags", "valid", "valid must be 1 exactly when flags = 0")
    names = dict(declared or {})
    heads_known = None
    if instrument is not None:
        heads_known = {h.index: h for h in instrument.star_trackers}
        for idx, nm in names.items():
            if idx not in heads_known or heads_known[idx].name != nm:
                want = heads_known[idx].name if idx in heads_known else "no such head"
                raise rec.header.error("trackers", f"head {idx}={nm} does not match the instrument ({want})")
        names = {i: h.name for i, h in heads_known.items()}
    allowed = heads_known if heads_known is not None else declared
    if allowed is not None and rec.only_head is None:
        src = "the instrument" if heads_known is not None else "the header line '# trackers'"
        bad.check(
            ~np.isin(trk, list(allowed)),
            "unknown_head",
            "tracker",
            f"head index not declared in {src}: {sorted(allowed)}",
        )
    unknown = bad.code == RECORD_REASONS.index("unknown_head") + 1
    if rec.only_head is None:
        indices = sorted(set(names) | set(np.unique(trk[~unknown]).tolist()))
    else:
        indices = [rec.only_head]
    flag_order = FLAG_ORDER + (((_INVALID_BIT, "invalid"),) if rec.invalid_bit else ())
    heads = []
    for idx in indices:
        rows = np.flatnonzero((trk == idx) & bad.ok)
        defects = bad.counts(np.flatnonzero((trk == idx) & ~bad.ok & ~unknown))
        del defects["unknown_head"]
        noise = None
        if heads_known is not None:
            h = heads_known[idx]
            noise = (h.sigma_cross_arcsec, h.sigma_roll_arcsec, h.rate_hz)
        heads.append(
            _head_data(
                path,
                lines,
                idx,
                names.get(idx),
                rows,
                t,
                q_raw,
                q,
                valid,
                flags,
                renorm,
                line_no,
                (*opts, flag_order, rec.conversions),
                noise,
                defects,
            )
        )
    # the file is written sorted by (t_s, tracker): its descents (e.g. swapped records of two heads,
    # harmless per head) are counted for the stream
    key_desc = (np.diff(t) < 0) | ((np.diff(t) == 0) & (np.diff(trk) < 0))
    return heads, int(np.count_nonzero(unknown)), int(np.count_nonzero(key_desc))


def _assemble(path, epoch, header, header_lines, heads, n_unknown, n_breaks):
    total = StreamAccounting.total("star_trackers", [h.accounting for h in heads])
    if n_unknown:  # records of no head (an unknown index) are in the stream's total only
        total = StreamAccounting(
            total.stream,
            total.n_in + n_unknown,
            total.n_used,
            {**total.rejected, "unknown_head": total.rejected.get("unknown_head", 0) + n_unknown},
            total.repaired,
        )
    total = StreamAccounting(
        total.stream,
        total.n_in,
        total.n_used,
        total.rejected,
        {**total.repaired, "file_order_breaks": n_breaks},
    )
    return StarTrackerData(
        str(path),
        epoch,
        MappingProxyType(dict(header)),
        MappingProxyType(dict(header_lines)),
        tuple(heads),
        total,
    )


def read_star_trackers(
    path, *, sort=False, dedupe=False, instrument=None, outlier_sigma=8.0, max_gap_s=None, strict=True
):
    """Read and validate ``star_trackers.csv`` (rules: module docstring).

    Parameters
    ----------
    path : path-like
    sort : bool
        Put records in canonical order instead of refusing time tags that decrease (counted).
    dedupe : bool
        Drop repeated records instead of refusing them (counted).
    instrument : boresight.io.instrument_reader.InstrumentDescription, optional
        The heads it declares (indices, names: checked against the file) and their noise
        (``sigma_cross_arcsec``, ``sigma_roll_arcsec``, ``rate_hz``) for the outlier test; without it
        no outlier test is made.
    outlier_sigma : float
        Threshold of the rate test in σ (``χ² > outlier_sigma²``, 3 degrees of freedom).
    max_gap_s : float, optional
        Records further apart are not used to predict each other and are reported as a ``gap``;
        default 3.5 sample periods (``1 / rate_hz``, else the median spacing).
    strict : bool
        A record-level defect (module docstring) is a ParseError (default); with False the record
        is rejected and counted by reason (:data:`RECORD_REASONS`) and the others are read.

    Returns
    -------
    StarTrackerData

    Raises
    ------
    ParseError
        Any malformed or inconsistent input, naming file, line, field and text.
    """
    path = pathlib.Path(path)

    def header_checks(header, k, lines):  # before any record is read
        epoch = common_header(header, STAR_TRACKER_FORMAT, ST_FRAMES)
        if header.values["quaternion"] != QUATERNION_CONVENTION:
            raise header.error(
                "quaternion",
                f"this reader takes only {QUATERNION_CONVENTION!r}; convert the file (the convention is "
                "declared, never guessed), or declare the file's convention in a telemetry mapping "
                "(docs/flight-data.md)",
            )
        header.require("flags", (_FLAGS_DECL,))
        declared = _trackers_decl(header)
        check_columns(path, k + 1, lines[k], STAR_TRACKER_COLUMNS)
        return epoch, declared

    (epoch, declared), header, lines, floats, ints, line_no = stream_table(
        path,
        _ST_KEYS,
        _ST_REQUIRED,
        STAR_TRACKER_COLUMNS,
        "fiffffii",
        header_checks,
        nonfinite=not strict,
    )
    check_records(header, line_no.size)
    rec = _Records(
        path,
        lines,
        header,
        declared,
        floats[:, 0],
        floats[:, 1:5],
        ints[:, 0],
        ints[:, 1],
        ints[:, 2],
        line_no,
    )
    heads, n_unknown, n_breaks = _validate(rec, instrument, (sort, dedupe, outlier_sigma, max_gap_s), strict)
    return _assemble(path, epoch, header.values, header.lines, heads, n_unknown, n_breaks)


def _head_of(smap, key, instrument):
    for h in instrument.star_trackers:
        if h.name == key:
            return h.index
    for h in instrument.star_trackers:
        if key.isdigit() and int(key) == h.index:
            return h.index
    known = ", ".join(f"{h.index}={h.name}" for h in instrument.star_trackers)
    raise ParseError(
        f"head {key!r} of the per-head files is not a head of the instrument ({known})",
        path=smap.source,
        field=f"star_trackers.files.{key}",
    )


def _load_mapped(smap, path, head, run_epoch, strict):
    """One mapped tracker file as :class:`_Records`, converted to the run-directory conventions."""
    iso = smap.time == "iso"
    cols = smap.columns
    wanted = [("t_s", cols["t_s"], "t" if iso else "f", True)]
    if head is None:
        wanted.append(("tracker", cols["tracker"], "i", True))
    wanted += [(f"q{k}", name, "f", True) for k, name in enumerate(cols["quaternion"])]
    wanted += [(c, cols[c], "i", c in smap.explicit) for c in ("valid", "flags")]
    ref = TimeReference(run_epoch, smap.time_scale) if iso else None
    tab = read_mapped_table(path, wanted, time_ref=ref, nonfinite=not strict)
    check_mapped_records(tab)
    n = tab.line_no.size
    t, conv = mapped_time(smap, tab, run_epoch)
    q = np.empty((n, 4))
    last = smap.quaternion_order == "scalar-last"
    fields = {c: cols[c] for c in ("t_s", "tracker", "valid", "flags")}
    for k, pos in enumerate((1, 2, 3, 0) if last else (0, 1, 2, 3)):  # each column freed once copied
        q[:, pos] = tab.columns.pop(f"q{k}")
        fields[f"q{pos}"] = cols["quaternion"][k]
    if last:
        conv.append("quaternion_scalar_last")
    if smap.quaternion_maps == "head-to-inertial":  # q_IT -> q_TI (exact: a sign change)
        np.negative(q[:, 1:], out=q[:, 1:])
        conv.append("quaternion_conjugated")
    valid, flags = tab.columns["valid"], tab.columns["flags"]
    invalid_bit = False
    if flags is None and valid is None:
        valid, flags = np.ones(n, np.int64), np.zeros(n, np.int64)
        conv.append("valid_assumed")
    elif valid is None:
        valid = (flags == 0).astype(np.int64)
        conv.append("valid_from_flags")
    elif flags is None:
        flags = np.where(valid == 1, 0, _INVALID_BIT).astype(np.int64)
        invalid_bit = True
        conv.append("flags_absent")
    trk = tab.columns["tracker"] if head is None else np.full(n, head, np.int64)
    return _Records(
        pathlib.Path(path),
        tab.lines,
        None,
        None,
        t,
        q,
        trk,
        valid,
        flags,
        tab.line_no,
        bad_time=tab.bad_time if iso else None,
        invalid_bit=invalid_bit,
        conversions=tuple(conv),
        only_head=head,
        fields=fields,
    )


_INERTIAL_FRAMES = ("GCRF", "ICRF")
"""AEM frame names read as I (GCRS axes, ICRS-aligned); EME2000 differs by the frame bias (23 mas)."""


def _load_aem(smap, path, head, run_epoch):
    """One head's CCSDS AEM as :class:`_Records` (q_TI, seconds after the run epoch, all valid)."""
    msg, data_lines = read_aem_with_lines(path)
    t, q, line_no = [], [], []
    conv = {"from_aem", "valid_assumed"}
    for seg, ln in zip(msg.segments, data_lines, strict=True):
        if seg.ref_frame_a in _INERTIAL_FRAMES:
            qs = seg.q  # "from A to B" = q_BA: q_TI
        elif seg.ref_frame_b in _INERTIAL_FRAMES:
            qs = conj(seg.q)
            conv.add("quaternion_conjugated")
        else:
            raise ParseError(
                f"segment {seg.ref_frame_a} -> {seg.ref_frame_b}: one frame must be "
                f"{' or '.join(_INERTIAL_FRAMES)} (the tracker attitude relative to GCRS axes)",
                path=path,
                line=int(ln[0]) if ln.size else None,
                field="REF_FRAME_A",
            )
        scale = seg.time_system
        if scale not in ("UTC", "TAI", "TT"):
            raise ParseError(f"TIME_SYSTEM {scale}: expected UTC, TAI or TT", path=path, field="TIME_SYSTEM")
        ref = run_epoch.to(scale).iso(9).removesuffix("Z")
        shift = float(seconds_between(ref, seg.t_ref, scale))
        if shift != 0.0:
            conv.add("time_shifted")
        if scale != run_epoch.scale:
            conv.add(f"time_from_{scale.lower()}")
        t.append(seg.t_s + shift)
        q.append(qs)
        line_no.append(ln)
    t, q, line_no = np.concatenate(t), np.concatenate(q), np.concatenate(line_no)
    n = t.size
    zeros = np.zeros(n, np.int64)
    return _Records(
        pathlib.Path(path),
        FileLines(path, []),
        None,
        None,
        t,
        q,
        np.full(n, head, np.int64),
        np.ones(n, np.int64),
        zeros,
        line_no,
        conversions=tuple(sorted(conv)),
        only_head=head,
    )


def read_star_trackers_mapped(
    smap,
    instrument,
    *,
    sort=False,
    dedupe=False,
    outlier_sigma=8.0,
    max_gap_s=None,
    strict=True,
):
    """Read star-tracker telemetry in another layout, as a mapping file describes it.

    The file(s) are read by :func:`boresight.io.mapped_csv.read_mapped_table` (columns by name,
    optional ``valid``/``flags``/``# records:``), converted to scalar-first q_TI and seconds after the
    run epoch, then checked and accounted exactly as :func:`read_star_trackers` does. Each
    conversion is counted in every head's ``repaired`` (``docs/flight-data.md``).

    Parameters
    ----------
    smap : boresight.io.telemetry_map.StreamMap
        The ``[star_trackers]`` table of the mapping.
    instrument : boresight.io.instrument_reader.InstrumentDescription
        Heads, noise and the run epoch the times are put on.
    sort, dedupe, outlier_sigma, max_gap_s, strict
        As for :func:`read_star_trackers`.

    Returns
    -------
    StarTrackerData
        ``epoch`` is the instrument's; ``header`` holds the mapping and the conversions.
    """
    run_epoch = instrument.epoch
    opts = (sort, dedupe, outlier_sigma, max_gap_s)
    heads, n_unknown, n_breaks = [], 0, 0
    given = set()
    for key, path in smap.files:
        head = None if key is None else _head_of(smap, key, instrument)
        if head in given:
            raise ParseError(f"head {head} given twice", path=smap.source, field=f"star_trackers.files.{key}")
        given.add(head)
        if smap.aem:
            rec = _load_aem(smap, path, head, run_epoch)
        else:
            rec = _load_mapped(smap, path, head, run_epoch, strict)
        h, u, b = _validate(rec, instrument, opts, strict)
        heads += h
        n_unknown += u
        n_breaks += b
    if smap.per_head:  # a head without a file has no records (refused by read_run, naming it)
        for h in instrument.star_trackers:
            if h.index not in given:
                rec = _Records(
                    pathlib.Path(smap.source),
                    [],
                    None,
                    None,
                    np.zeros(0),
                    np.zeros((0, 4)),
                    np.zeros(0, np.int64),
                    np.zeros(0, np.int64),
                    np.zeros(0, np.int64),
                    np.zeros(0, np.int64),
                    only_head=h.index,
                )
                heads += _validate(rec, instrument, opts, strict)[0]
        heads.sort(key=lambda h: h.index)
    files = [str(p) for _, p in smap.files]
    header = {
        "mapping": smap.source,
        "files": ", ".join(files),
        "time_scale": run_epoch.scale,
        "epoch": run_epoch.iso(9),
        "converted": smap.describe(),
    }
    return _assemble(
        files[0] if len(files) == 1 else smap.source, run_epoch, header, {}, heads, n_unknown, n_breaks
    )
