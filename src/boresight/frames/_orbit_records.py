"""Record-level checks of tabulated orbits, shared by the orbit CSV, OEM and SP3 readers.

docs/reliability.md §26: a defect of one state vector (a non-finite value, a time tag out of range,
a position or velocity no Earth orbit has, a repeated or out-of-order time tag) is a record defect.
A ``strict`` reader raises one :class:`~boresight.errors.ParseError` naming file, line and field;
otherwise the record is rejected, counted by reason, and the table is built from the other records
exactly as if the rejected lines were absent from the file. Defects of the file itself (header,
grammar of a record, encoding, truncation) are the readers' own and always fatal.

Bounds (chosen to refuse only what cannot be a state vector of an Earth-orbiting telescope):

* :data:`MIN_RADIUS_M` — the Earth's polar radius, 6 356 km: a position inside the Earth;
* :data:`MAX_RADIUS_M` — 100 000 km, 2.4 geostationary radii: far above any orbit the package
  models (the trackers' Earth exclusion and the orbital aberration assume a geocentric orbit);
* :data:`MAX_SPEED_M_S` — 20 km/s, well above the escape speed at the Earth's surface (11.2 km/s),
  the largest speed of any orbit bound to the Earth;
* ``|t_s| ≤ 1e11 s`` (:data:`boresight._lexing.MAX_T_S`) for a time tag written in seconds.

Time order: the records kept are the longest strictly increasing run of time tags (the earlier of
equal tags kept), so one corrupted tag rejects that one record, whether it jumps forward or back; a
rejected record whose tag equals a kept one is ``duplicate_time``, any other ``time_out_of_order``.
When that would reject more than half of the records the file is not in time order at all: a
file-level ParseError naming the first pair out of order, strict or not.
"""

import bisect
import re

import numpy as np

from .._lexing import MAX_T_S, NUM, check_increasing
from ..errors import ParseError

__all__ = [
    "MAX_RADIUS_M",
    "MAX_SPEED_M_S",
    "MIN_RADIUS_M",
    "ORBIT_REJECTION_REASONS",
    "count_into",
    "parse_value",
    "screen_state_vectors",
]

MIN_RADIUS_M = 6_356_000.0
"""Smallest geocentric radius of a state vector [m]: the Earth's polar radius (6 356.75 km), rounded down."""
MAX_RADIUS_M = 1.0e8
"""Largest geocentric radius of a state vector [m] (100 000 km)."""
MAX_SPEED_M_S = 2.0e4
"""Largest speed of a state vector [m/s] (above the escape speed at the Earth's surface, 11.2 km/s)."""
ORBIT_REJECTION_REASONS = (
    "non_finite",
    "bad_time",
    "implausible_radius",
    "implausible_speed",
    "duplicate_time",
    "time_out_of_order",
)
"""Why the orbit CSV and OEM readers with ``strict=False`` reject a record, in their order of checks."""

_VALUE = re.compile(rf"{NUM}|[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def parse_value(tok, *, path, line, field, text):
    """``float(tok)`` for a decimal literal or a ``nan``/``inf`` literal (a record defect, found by
    :func:`screen_state_vectors`: an overflowing literal such as ``1e999`` gives inf too); any other
    text is not a number and a file-level ParseError."""
    tok = tok.strip()
    if not _VALUE.fullmatch(tok):
        raise ParseError(
            f"expected a decimal number, got {tok!r}", path=path, line=line, field=field, text=text
        )
    return float(tok)


def count_into(rejected, counts):
    """Add ``counts`` (reason → n) to the caller's ``rejected`` dict, when one was given."""
    if rejected is not None:
        for reason, n in counts.items():
            rejected[reason] = rejected.get(reason, 0) + int(n)


class _Marks:
    """The reason code of each record (0: kept); ``strict`` raises at the first defect instead."""

    def __init__(self, path, line_no, texts, reasons, strict):
        self.path, self.line_no, self.texts = path, np.asarray(line_no), texts
        self.reasons, self.strict = tuple(reasons), bool(strict)
        self.code = np.zeros(self.line_no.size, np.int16)

    def mark(self, mask, reason, field_of, problem_of):
        mask = np.asarray(mask, bool) & (self.code == 0)
        if not np.any(mask):
            return
        if self.strict:
            i = int(np.flatnonzero(mask)[0])
            text = None if self.texts is None else self.texts[i]
            raise ParseError(
                problem_of(i), path=self.path, line=int(self.line_no[i]), field=field_of(i), text=text
            )
        self.code[mask] = self.reasons.index(reason) + 1

    def counts(self):
        hist = np.bincount(self.code, minlength=len(self.reasons) + 1)
        return {r: int(hist[k + 1]) for k, r in enumerate(self.reasons)}


def screen_state_vectors(
    path, t, r, v, line_no, *, strict, fields, texts=None, check_time=True, time_order=True
):
    """The records of a tabulated orbit to keep, and the rejected ones counted by reason.

    Parameters
    ----------
    path : path-like
        The file, for messages.
    t : ndarray, shape (N,)
        Time tags [s] on one axis (any origin).
    r, v : ndarray, shape (N, 3)
        Positions [m] and velocities [m/s]; ``v`` None when the file has none (no speed check).
    line_no : array_like of int, shape (N,)
        The line of each record.
    strict : bool
        Raise the ParseError of the first defect instead of rejecting.
    fields : tuple of str
        The file's names of the time, the three position and the three velocity fields, for messages.
    texts : sequence of str, optional
        The text of each record's line, for messages.
    check_time : bool
        Check ``|t| ≤ MAX_T_S`` (a time tag written as a number; epochs are checked by their parser).
    time_order : bool
        Check the time order here (an SP3 file's epoch lines are checked by its reader).

    Returns
    -------
    keep : ndarray of bool, shape (N,)
    counts : dict
        Rejected records by reason, every reason of :data:`ORBIT_REJECTION_REASONS` listed.

    Raises
    ------
    ParseError
        ``strict`` and a record defect (naming file, line and field), or a file not in time order.
    """
    t = np.asarray(t, np.float64)
    r = np.asarray(r, np.float64).reshape(-1, 3)
    marks = _Marks(path, line_no, texts, ORBIT_REJECTION_REASONS, strict)
    cols = [t[:, None], r] + ([] if v is None else [np.asarray(v, np.float64).reshape(-1, 3)])
    bad = ~np.isfinite(np.hstack(cols))
    marks.mark(
        bad.any(axis=1),
        "non_finite",
        lambda i: fields[int(np.argmax(bad[i]))],
        lambda i: "expected a finite decimal number (nan, inf, or out of range of a double)",
    )
    if check_time:
        marks.mark(
            np.abs(t) > MAX_T_S,
            "bad_time",
            lambda i: fields[0],
            lambda i: f"time tag {t[i]!r} out of range (|t| <= {MAX_T_S:g} s)",
        )
    with np.errstate(invalid="ignore", over="ignore"):
        rn = np.linalg.norm(r, axis=1)
        marks.mark(
            ~((rn >= MIN_RADIUS_M) & (rn <= MAX_RADIUS_M)),
            "implausible_radius",
            lambda i: ", ".join(fields[1:4]),
            lambda i: (
                f"position out of range: |r| = {rn[i]:.6g} m, expected {MIN_RADIUS_M:g} .. "
                f"{MAX_RADIUS_M:g} m (the Earth's polar radius .. 100 000 km)"
            ),
        )
        if v is not None:
            vn = np.linalg.norm(cols[2], axis=1)
            marks.mark(
                ~(vn <= MAX_SPEED_M_S),
                "implausible_speed",
                lambda i: ", ".join(fields[4:7]),
                lambda i: f"velocity out of range: |v| = {vn[i]:.6g} m/s, expected <= {MAX_SPEED_M_S:g} m/s",
            )
    if time_order:
        _time_order(marks, t, fields[0])
    return marks.code == 0, marks.counts()


def _time_order(marks, t, field):
    """Mark the records outside the longest increasing run of time tags (module docstring)."""
    idx = np.flatnonzero(marks.code == 0)
    ts = t[idx]
    if idx.size < 2 or np.all(np.diff(ts) > 0):
        return
    lines = marks.line_no[idx]
    if marks.strict:
        check_increasing(ts, lines, marks.path, what=field)
    keep = _longest_increasing(ts)
    if 2 * int(np.count_nonzero(~keep)) > idx.size:
        k = int(np.flatnonzero(~(np.diff(ts) > 0))[0])
        raise ParseError(
            f"the time tags are not in order: {int(np.count_nonzero(~keep))} of {idx.size} records are "
            f"out of order or repeated (first after line {int(lines[k])}); sort the file",
            path=marks.path,
            line=int(lines[k + 1]),
            field=field,
        )
    drop = idx[~keep]
    dup = np.isin(t[drop], ts[keep])
    marks.mark(np.isin(np.arange(t.size), drop[dup]), "duplicate_time", None, None)
    marks.mark(np.isin(np.arange(t.size), drop[~dup]), "time_out_of_order", None, None)


def _longest_increasing(ts):
    """Mask of a longest strictly increasing subsequence of ``ts``, the earlier of equal values kept.

    Patience sorting on the reversed, negated sequence (a longest decreasing run read backwards):
    replacing a pile's top by the later-processed element prefers the earlier record of the file.
    """
    s = -ts[::-1]
    tops, top_idx = [], []
    prev = np.full(s.size, -1, np.int64)
    for j, x in enumerate(s):
        p = bisect.bisect_left(tops, x)
        if p:
            prev[j] = top_idx[p - 1]
        if p == len(tops):
            tops.append(x)
            top_idx.append(j)
        else:
            tops[p], top_idx[p] = x, j
    keep = np.zeros(s.size, bool)
    j = top_idx[-1]
    while j >= 0:
        keep[j] = True
        j = prev[j]
    return keep[::-1]
