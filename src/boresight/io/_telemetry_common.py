"""What the two telemetry readers share (:mod:`boresight.io.star_tracker_reader`,
:mod:`boresight.io.telescope_reader`): the header declarations common to both formats, the record
count, errors located at a record, time order and repeats, and the stream accounting.

Text-level rules (bytes, ``#`` header block, columns, record grammar) are in
:mod:`boresight.io._lexing`; this module works on the parsed header and the record arrays.
"""

import re
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..errors import InputError, ParseError
from ..frames._parsing import quiet
from ..frames.time import Epoch
from .telemetry import TELEMETRY_VERSION

__all__ = [
    "MAX_T_S",
    "TIME_SCALES",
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
    if not strict:
        eq &= same(order[1:], order[:-1])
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
        np.logical_or.at(differs, run_id[1:], eq & ~same(order[1:], order[:-1]))
        conflict = differs[run_id]
        first_of_run = np.concatenate([[True], ~eq])
        keep = first_of_run & ~conflict
        n_conflict = int(conflict.sum())
        n_dup = int(n - keep.sum() - n_conflict)
    return order, keep, descents, n_dup, n_conflict
