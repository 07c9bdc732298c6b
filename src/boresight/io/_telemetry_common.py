"""What the two telemetry readers share (:mod:`boresight.io.star_tracker_reader`,
:mod:`boresight.io.telescope_reader`): the header declarations common to both formats, the record
count, errors located at a record, record-level defects (:class:`RecordDefects`), time order and
repeats, and the stream accounting.

File-level and record-level defects (docs/reliability.md §26)
------------------------------------------------------------
A defect of the file as a whole (bytes, encoding, header, column line, a record that does not
have the record grammar, the record count, a last line without its line end) is always one
:class:`~boresight.errors.ParseError`. A defect of one record's *values* (a time tag out of range,
a non-finite or non-unit quaternion, inconsistent flags, an unknown head, a chip index, column,
drift or magnitude out of range) is a ParseError naming that record when the reader is ``strict``
(the default of the readers), and otherwise rejects that record, counted by reason in the
stream's accounting; the other records are read as if it were absent (time order and repeats are
checked on the records kept).

Text-level rules (bytes, ``#`` header block, columns, record grammar) are in
:mod:`boresight.io._lexing`; this module works on the parsed header and the record arrays.
"""

import re
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._lexing import quiet
from ..errors import InputError, ParseError
from ..frames.time import Epoch
from .telemetry import TELEMETRY_VERSION

__all__ = [
    "MAX_T_S",
    "TIME_SCALES",
    "RecordDefects",
    "StreamAccounting",
    "check_records",
    "check_time_range",
    "common_header",
    "first_index",
    "frozen_array",
    "order_and_dupes",
    "record_error",
]

TIME_SCALES = ("UTC", "TAI", "TT", "TDB")
MAX_T_S = 1e11


def frozen_array(a):
    """A read-only contiguous copy (or view) of ``a``, for the frozen result dataclasses."""
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class StreamAccounting:
    """Where every record of a stream went: ``n_in = n_used + Σ rejected`` (checked on creation).

    Attributes
    ----------
    stream : str
        Stream name (``star_trackers``, ``star_trackers[2]``, ``telescope_stars``, ``orbit``, ``catalog``).
    n_in, n_used : int
        Records read and records the pipeline may use.
    rejected : Mapping[str, int]
        Records not used, by reason (every reason of the stream listed, zeros included).
    repaired : Mapping[str, int]
        Records kept after a counted repair (renormalised, sign flip undone, reordered).
    """

    stream: str
    n_in: int
    n_used: int
    rejected: MappingProxyType
    repaired: MappingProxyType

    def __post_init__(self):
        object.__setattr__(
            self, "rejected", MappingProxyType({k: int(v) for k, v in dict(self.rejected).items()})
        )
        object.__setattr__(
            self, "repaired", MappingProxyType({k: int(v) for k, v in dict(self.repaired).items()})
        )
        if self.n_in != self.n_used + sum(self.rejected.values()):
            raise InputError(
                f"accounting of {self.stream}: {self.n_in} in != {self.n_used} used + "
                f"{sum(self.rejected.values())} rejected {dict(self.rejected)}"
            )

    @classmethod
    def total(cls, stream, parts):
        """The sum of several accountings (e.g. all heads) under the name ``stream``."""
        rej, rep = {}, {}
        for p in parts:
            for k, v in p.rejected.items():
                rej[k] = rej.get(k, 0) + v
            for k, v in p.repaired.items():
                rep[k] = rep.get(k, 0) + v
        return cls(stream, sum(p.n_in for p in parts), sum(p.n_used for p in parts), rej, rep)

    def as_dict(self):
        """JSON-ready dict."""
        return {
            "stream": self.stream,
            "n_in": self.n_in,
            "n_used": self.n_used,
            "rejected": dict(self.rejected),
            "repaired": dict(self.repaired),
        }


def common_header(header, fmt, frames):
    """Check ``format``, ``format_version``, ``time_scale``, ``frames`` of ``header``; return its epoch."""
    header.require("format", (fmt,))
    header.require("format_version", (TELEMETRY_VERSION,))
    scale = header.require("time_scale", TIME_SCALES)
    try:
        epoch, problems = quiet(Epoch.from_iso, header.values["epoch"], scale)
    except (InputError, ValueError) as exc:
        problems = [str(exc)]
    if problems:
        raise header.error("epoch", f"invalid epoch in time scale {scale}: {problems[0]}")
    header.require("frames", (frames,))
    return epoch


def check_records(header, n):
    """The header's ``records`` must be a count equal to ``n``, the number of records read."""
    decl = header.values["records"]
    if not re.fullmatch(r"\d{1,12}", decl):
        raise header.error("records", f"expected the number of records, got {decl!r}")
    if int(decl) != n:
        raise ParseError(
            f"the header declares {int(decl)} records, the file has {n} (truncated or edited file?)",
            path=header.path,
            line=header.lines["records"],
            field="records",
            text=decl,
        )


def record_error(path, line_no, t, i, field, problem, lines):
    """The ParseError of record ``i`` (its line and text; its time tag when ``t`` is given)."""
    return ParseError(
        f"{problem} (record with t_s = {float(t[i])!r})" if t is not None else problem,
        path=path,
        line=int(line_no[i]),
        field=field,
        text=lines[int(line_no[i]) - 1],
    )


def check_time_range(path, line_no, t, lines):
    """Time tags ``t`` [s] must be finite, ``|t_s| <= MAX_T_S``; else the ParseError of the first record."""
    bad = ~(np.abs(t) <= MAX_T_S)
    if np.any(bad):
        problem = f"time tag out of range (|t_s| <= {MAX_T_S:g})"
        raise record_error(path, line_no, None, first_index(bad), "t_s", problem, lines)


class RecordDefects:
    """The record-level defects of one file's ``n`` records (module docstring).

    Each :meth:`check` marks the records of ``mask`` not yet marked with its ``reason`` (a record
    has the reason of its first failed check); with ``strict`` the first one raises instead.

    Parameters
    ----------
    path, lines, line_no, t
        The file, its text lines, each record's line and time tag (for the messages).
    reasons : sequence of str
        Every reason the reader may use, in its order of checks (all listed in the counts).
    strict : bool
    fields : Mapping[str, str], optional
        The file's name of a canonical column (a mapped file, ``docs/flight-data.md``), for messages.
    """

    def __init__(self, path, lines, line_no, t, reasons, *, strict, fields=None):
        self.path, self.lines, self.line_no, self.t = path, lines, line_no, t
        self.reasons = tuple(reasons)
        self.strict = bool(strict)
        self.fields = dict(fields or {})
        self.code = np.zeros(line_no.size, np.int16)

    def check(self, mask, reason, field, problem, *, with_time=True):
        """Mark the records of ``mask`` as defective for ``reason`` (strict: raise the ParseError
        of the first, naming ``field`` and ``problem``)."""
        mask = np.asarray(mask, bool) & (self.code == 0)
        if not np.any(mask):
            return
        if self.strict:
            t = self.t if with_time else None
            field = self.fields.get(field, field)
            raise record_error(self.path, self.line_no, t, first_index(mask), field, problem, self.lines)
        self.code[mask] = self.reasons.index(reason) + 1

    @property
    def ok(self):
        """Mask of the records without a defect."""
        return self.code == 0

    def counts(self, rows=None):
        """Rejected records by reason (every reason listed), over ``rows`` (indices) or all."""
        code = self.code if rows is None else self.code[rows]
        hist = np.bincount(code, minlength=len(self.reasons) + 1)
        return {r: int(hist[k + 1]) for k, r in enumerate(self.reasons)}


def first_index(mask):
    """Index of the first True of ``mask``."""
    return int(np.flatnonzero(mask)[0])


def order_and_dupes(path, lines, t, line_no, same, *, sort, dedupe, what, strict):
    """Order one sequence (records of a head, or all telescope records) and find its repeats.

    ``same(i, j)`` (arrays) tells whether records i and j carry identical values. ``strict``: equal
    time tags are repeats (trackers); otherwise only identical records at equal tags are.

    Returns ``(order, keep, n_reordered, n_dup, n_conflict)``: ``order`` indexes the input in output
    order, ``keep`` masks ``order``.
    """
    n = t.size
    descents = int(np.count_nonzero(np.diff(t) < 0))
    if sort:
        order = np.lexsort((np.arange(n), t)) if strict else np.arange(n)
    else:
        order = np.arange(n)
        dt = np.diff(t)
        if np.any(dt < 0):
            k = first_index(dt < 0)
            raise ParseError(
                f"time tag t_s = {float(t[k + 1])!r} is earlier than t_s = {float(t[k])!r} at line "
                f"{line_no[k]}{what}; time tags must increase: fix the file or read with sort=True "
                "(reorderings are counted)",
                path=path,
                line=int(line_no[k + 1]),
                field="t_s",
                text=lines[int(line_no[k + 1]) - 1],
            )
    ts = t[order]
    eq = ts[1:] == ts[:-1]
    del ts
    if not strict:  # compare the values only at equal tags (bounded memory: few such pairs)
        k = np.flatnonzero(eq)
        eq[k] = same(order[1:][k], order[:-1][k])
    keep = np.ones(n, bool)
    n_dup = n_conflict = 0
    if np.any(eq):
        if not dedupe:
            k = first_index(eq)
            a, b = order[k], order[k + 1]
            kind = (
                "an identical record"
                if same(np.array([a]), np.array([b]))[0]
                else "a record with other values"
            )
            raise ParseError(
                f"time tag t_s = {float(t[b])!r} repeats line {line_no[a]}{what} ({kind}); "
                "read with dedupe=True to drop identical repeats (counted)",
                path=path,
                line=int(line_no[b]),
                field="t_s",
                text=lines[int(line_no[b]) - 1],
            )
        run_id = np.concatenate([[0], np.cumsum(~eq)])
        differs = np.zeros(run_id[-1] + 1, bool)
        k = np.flatnonzero(eq)
        diff_pair = np.zeros(eq.size, bool)
        diff_pair[k] = ~same(order[1:][k], order[:-1][k])
        np.logical_or.at(differs, run_id[1:], diff_pair)
        conflict = differs[run_id]
        first_of_run = np.concatenate([[True], ~eq])
        keep = first_of_run & ~conflict
        n_conflict = int(conflict.sum())
        n_dup = int(n - keep.sum() - n_conflict)
    return order, keep, descents, n_dup, n_conflict
