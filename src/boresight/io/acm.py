"""CCSDS Attitude Comprehensive Message (ACM), KVN, ADM version 2 (CCSDS 504.0-B-2 sec. 5, [CCSDS-ADM]).

:func:`write_acm` writes fixed rotations (:class:`~boresight.io.apm_message.ApmQuaternion`) with their
3x3 covariances *in the format*; :func:`read_acm` reads them back (and the attitude blocks of other
ACMs). Layout::

    CCSDS_ACM_VERS = 2.0
    COMMENT ...
    CREATION_DATE = 2026-03-20T00:00:00
    ORIGINATOR = boresight
    META_START
    OBJECT_NAME = UNKNOWN
    TIME_SYSTEM = UTC
    EPOCH_TZERO = 2026-03-20T00:00:00.000000000
    META_STOP
    ATT_START                         one block per rotation q_XY
    COMMENT ...
    ATT_ID = q_VA
    REF_FRAME_A = RFSC                Y
    REF_FRAME_B = INSTRUMENT_1        X
    NUMBER_STATES = 4
    ATT_TYPE = QUATERNION
    0.0 Q1 Q2 Q3 QC                   one state at EPOCH_TZERO + 0 s, scalar LAST (ACM order)
    ATT_STOP
    ATT_START                         the covariance's principal axes P relative to X
    ATT_ID = q_VA_COV_AXES
    REF_FRAME_A = INSTRUMENT_1
    REF_FRAME_B = INSTRUMENT_1_COV_VA
    ...
    ATT_STOP
    COV_START
    COV_BASIS = DETERMINED_GND
    COV_REF_FRAME = INSTRUMENT_1_COV_VA
    COV_TYPE = ANGLE
    0.0 L1 L2 L3                      variances [deg²] along the principal axes
    COV_STOP

Covariance. An ACM covariance line holds the *diagonal* of the covariance in ``COV_REF_FRAME`` axes
(504.0-B-2 annex B6; Orekit and ccsds-ndm-py model it so). The full 3x3 covariance ``P`` of
``δθ = rotvec(compose(q_true, conj(q_est)))`` (X axes) is carried exactly by writing it in its
principal axes: ``P = Rᵀ diag(λ) R`` with ``R = C_PX`` (rows the eigenvectors), an ATT block gives
``q_PX`` and the COV block the eigenvalues ``λ`` in deg² with ``COV_REF_FRAME = P``. The reader
rebuilds ``P`` (to rounding: ~1e-16 relative; a diagonal ``P`` has identity axes and is exact). The
covariance is tied to its rotation by the axes block's ``ATT_ID`` (``q_VA_COV_AXES`` for ``q_VA``) and
the unique frame name ``<X>_COV_<XY>``; ``COV_ID`` is not written (ccsds-ndm-py 0.0.9 refuses it).
Frame names: :class:`boresight.io._kvn.CcsdsFrameNames`.

Reader (:func:`read_acm`): header (``CCSDS_ACM_VERS = 2.0``, ``CREATION_DATE``, ``ORIGINATOR``,
optional ``MESSAGE_ID``, ``CLASSIFICATION``), the META block (``OBJECT_NAME``, ``TIME_SYSTEM``,
``EPOCH_TZERO`` mandatory; the other ACM metadata keywords read and kept as text), ATT blocks of
``ATT_TYPE = QUATERNION`` (scalar last, ``NUMBER_STATES = 4``, optional ``ATT_ID``, ``ATT_PREV_ID``,
``ATT_BASIS``, ``ATT_BASIS_ID``), COV blocks of ``COV_TYPE = ANGLE``; any other block (``PHYS``,
``AD``, ``MAN``, ``USER``) or attitude/covariance type is refused (it would be dropped). Times are
relative seconds (from ``EPOCH_TZERO``). Each defect is one :class:`~boresight.errors.ParseError`
naming file, line and keyword.
"""

import dataclasses
import re

import numpy as np

from .._atomic import write_text_atomic
from .._lexing import parse_number, read_lines
from ..attitude import dcm_from_quat, quat_from_dcm
from ..constants import DEG
from ..errors import InputError, ParseError
from ._kvn import DEFAULT_FRAME_NAMES, KVN_LINE, NORM_MAX, TEXT, epoch_problem, number_text
from .apm_message import TIME_SYSTEMS, ApmQuaternion

__all__ = ["ACM_VERSION", "AcmAttitude", "AttitudeComprehensiveMessage", "read_acm", "write_acm"]

ACM_VERSION = "2.0"
_HEADER_KEYS = ("CREATION_DATE", "ORIGINATOR", "MESSAGE_ID", "CLASSIFICATION")
_META_KEYS = (
    "OBJECT_NAME", "INTERNATIONAL_DESIGNATOR", "CATALOG_NAME", "OBJECT_DESIGNATOR", "ORIGINATOR_POC",
    "ORIGINATOR_POSITION", "ORIGINATOR_PHONE", "ORIGINATOR_EMAIL", "ORIGINATOR_ADDRESS", "ODM_MSG_LINK",
    "CENTER_NAME", "TIME_SYSTEM", "EPOCH_TZERO", "ACM_DATA_ELEMENTS", "START_TIME", "STOP_TIME",
    "TAIMUTC_AT_TZERO", "NEXT_LEAP_EPOCH", "NEXT_LEAP_TAIMUTC",
)  # fmt: skip
_ATT_KEYS = ("ATT_ID", "ATT_PREV_ID", "ATT_BASIS", "ATT_BASIS_ID", "REF_FRAME_A", "REF_FRAME_B",
             "NUMBER_STATES", "ATT_TYPE", "RATE_TYPE", "EULER_ROT_SEQ")  # fmt: skip
_COV_KEYS = ("COV_ID", "COV_PREV_ID", "COV_BASIS", "COV_BASIS_ID", "COV_REF_FRAME", "COV_TYPE",
             "COV_CONFIDENCE")  # fmt: skip
_OTHER = ("PHYS", "AD", "MAN", "USER")


@dataclasses.dataclass(frozen=True)
class AcmAttitude:
    """One ATT block: ``q`` of REF_FRAME_B (``frame``) relative to REF_FRAME_A at ``t_s``.

    ``q`` is scalar first (converted from the ACM's scalar-last order), shape (n, 4); ``t_s`` are
    seconds from ``EPOCH_TZERO``.
    """

    att_id: str | None
    frame: str
    relative_to: str
    t_s: np.ndarray
    q: np.ndarray
    comments: tuple = ()


@dataclasses.dataclass(frozen=True)
class AttitudeComprehensiveMessage:
    """An ACM read by :func:`read_acm`: header, metadata, attitude blocks, covariance blocks.

    ``covariances`` maps a ``COV_REF_FRAME`` (its code, or its name when not one of ours) to
    ``(t_s, variances_rad2 (n, 3))``; :meth:`rotations` gives the single-state attitude blocks as
    ApmQuaternion with their covariance.
    """

    path: str
    header: dict
    metadata: dict
    attitudes: tuple
    covariances: dict
    comments: tuple = ()

    @property
    def epoch(self):
        """``EPOCH_TZERO`` text."""
        return self.metadata["EPOCH_TZERO"]

    @property
    def time_system(self):
        return self.metadata["TIME_SYSTEM"]

    def rotations(self):
        """Fixed rotations: each one-state ATT block at t = 0 with an ``ATT_ID``, covariance attached.

        The covariance of ``q_XY`` (ATT_ID ``q_XY``) is the COV block in the principal axes P given by
        the ATT block ``q_XY_COV_AXES`` (P relative to X), rotated back to X axes.
        """
        axes = {
            a.att_id[: -len("_COV_AXES")]: a for a in self.attitudes if (a.att_id or "").endswith("_COV_AXES")
        }
        out = []
        for a in self.attitudes:
            if a.t_s.size != 1 or a.att_id is None or a.att_id.endswith("_COV_AXES"):
                continue
            cov = None
            ax = axes.get(a.att_id)
            if ax is not None:
                if ax.relative_to != a.frame or ax.frame not in self.covariances:
                    raise ParseError(
                        f"{ax.att_id}: expected the axes of a covariance block relative to the frame of "
                        f"{a.att_id}, and a COV block with COV_REF_FRAME = those axes",
                        path=self.path,
                        field="COV_REF_FRAME",
                    )
                _, var = self.covariances[ax.frame]
                R = dcm_from_quat(ax.q[0])  # C_PX
                cov = R.T @ np.diag(var[0]) @ R
                cov = 0.5 * (cov + cov.T)
            try:
                out.append(ApmQuaternion(a.frame, a.relative_to, tuple(a.q[0]), cov, a.comments))
            except InputError as exc:
                raise ParseError(f"ATT block {a.att_id}: {exc}", path=self.path, field="ATT_ID") from None
        return tuple(out)


# ------------------------------------------------------------------------------------------ writer
def _principal(P):
    """(R = C_PX with det +1, eigenvalues) of a symmetric PSD 3x3 (the identity for a diagonal P)."""
    if np.all(np.diag(np.diag(P)) == P):
        return np.eye(3), np.clip(np.diag(P), 0.0, None)
    lam, vec = np.linalg.eigh(0.5 * (P + P.T))
    if np.linalg.det(vec) < 0.0:
        vec[:, 2] = -vec[:, 2]
    return vec.T, np.clip(lam, 0.0, None)


def write_acm(
    path,
    rotations,
    *,
    epoch,
    time_system,
    creation_date,
    originator="boresight",
    object_name="UNKNOWN",
    comments=(),
    cov_basis="DETERMINED_GND",
    frame_names=DEFAULT_FRAME_NAMES,
):
    """Write fixed rotations with their covariances as an ACM 2.0 (KVN), atomically (module docstring).

    Parameters
    ----------
    path : path-like
    rotations : sequence of ApmQuaternion
        Each ``q_XY`` (scalar first; written scalar last) with its covariance [rad², X axes] or None.
    epoch, time_system, creation_date : str
        ``EPOCH_TZERO`` (the rotations' epoch), one of UTC, TAI, TT, TDB, UT1, and ``CREATION_DATE``
        (no wall-clock read).
    originator, object_name : str
    comments : sequence of str
        Header comments.
    cov_basis : str
        ``COV_BASIS`` (``DETERMINED_GND``: estimated on the ground).
    frame_names : CcsdsFrameNames

    Returns
    -------
    pathlib.Path
    """
    rots = tuple(rotations)
    if not rots or not all(isinstance(r, ApmQuaternion) for r in rots):
        raise InputError("write_acm: expected one or more ApmQuaternion")
    for key, v in (("epoch", epoch), ("creation_date", creation_date)):
        if not isinstance(v, str) or epoch_problem(v):
            raise InputError(f"write_acm: {key} must be 'YYYY-MM-DDThh:mm:ss[.f]', got {v!r}")
    if time_system not in TIME_SYSTEMS:
        raise InputError(f"write_acm: time_system must be one of {TIME_SYSTEMS}, got {time_system!r}")
    for c in comments:
        if not TEXT.match(c) or c != c.strip():
            raise InputError(f"write_acm: comment {c!r} must be printable ASCII without outer blanks")
    out = [f"CCSDS_ACM_VERS = {ACM_VERSION}"]
    out += [f"COMMENT {c}" for c in comments]
    out += [f"CREATION_DATE = {creation_date}", f"ORIGINATOR = {originator}", ""]
    out += ["META_START", f"OBJECT_NAME = {object_name}", f"TIME_SYSTEM = {time_system}"]
    out += [f"EPOCH_TZERO = {epoch}", "META_STOP"]
    covs = []
    for r in rots:
        a_name, b_name = frame_names.name(r.relative_to), frame_names.name(r.frame)
        q0, q1, q2, q3 = r.q
        att_id = f"q_{r.name}"
        out += ["", "ATT_START", *(f"COMMENT {c}" for c in r.comments), f"ATT_ID = {att_id}"]
        out += [f"REF_FRAME_A = {a_name}", f"REF_FRAME_B = {b_name}", "NUMBER_STATES = 4"]
        out += ["ATT_TYPE = QUATERNION", " ".join(number_text(x) for x in (0.0, q1, q2, q3, q0)), "ATT_STOP"]
        if r.cov_rad2 is None:
            continue
        R, lam = _principal(np.asarray(r.cov_rad2, dtype=np.float64))
        p_name = f"{b_name}_COV_{r.name}"
        qp = quat_from_dcm(R)
        qp = qp if qp[0] >= 0 else -qp
        out += ["", "ATT_START", f"COMMENT principal axes of the covariance of {att_id}"]
        out += [f"ATT_ID = {att_id}_COV_AXES", f"REF_FRAME_A = {b_name}", f"REF_FRAME_B = {p_name}"]
        out += ["NUMBER_STATES = 4", "ATT_TYPE = QUATERNION"]
        out += [" ".join(number_text(x) for x in (0.0, qp[1], qp[2], qp[3], qp[0])), "ATT_STOP"]
        covs.append((att_id, p_name, lam))
    for att_id, ref, var in covs:
        out += [
            "",
            "COV_START",
            f"COMMENT covariance of {att_id}: rotation-vector error, variances in deg**2",
        ]
        out += [
            f"COV_BASIS = {cov_basis}",
            f"COV_REF_FRAME = {ref}",
            "COV_TYPE = ANGLE",
        ]
        out += [" ".join(number_text(x) for x in (0.0, *(np.asarray(var) / DEG**2))), "COV_STOP"]
    return write_text_atomic(path, "\n".join(out) + "\n")


# ------------------------------------------------------------------------------------------ reader
class _Rd:
    def __init__(self, path):
        self.path = path

    def error(self, problem, line=None, field=None, text=None):
        return ParseError(problem, path=self.path, line=line, field=field, text=text)


def _items(rd, lines):
    items = []
    for k, raw in enumerate(lines, start=1):
        ln = raw.strip()
        if not ln:
            continue
        if not TEXT.match(ln):
            raise rd.error("non-ASCII or control character (KVN is ASCII)", k, text=raw)
        if ln == "COMMENT" or ln.startswith("COMMENT "):
            items.append((k, "COMMENT", ln[7:].strip(), raw))
        elif re.match(r"^[A-Z_]+_(START|STOP)$", ln):
            items.append((k, ln, None, raw))
        elif (m := KVN_LINE.match(ln)) is not None:
            value = re.sub(r"\s*\[[^\]]*\]$", "", m[2])  # a trailing [unit]
            items.append((k, m[1], value, raw))
        else:
            items.append((k, None, ln, raw))  # a data line
    return items


def _code(rd, name, k, key, raw, frame_names):
    code = frame_names.code(name)
    if code is None:
        if not re.match(r"^[A-Z0-9][A-Z0-9_\-]*$", name):
            raise rd.error("expected a frame name", k, key, raw)
        return name  # a frame we do not know (a principal-axes frame, another mission's): kept by name
    return code


def read_acm(path, *, frame_names=DEFAULT_FRAME_NAMES):
    """Read an ACM (module docstring); returns :class:`AttitudeComprehensiveMessage`.

    Raises
    ------
    ParseError
        Anything malformed, unsupported or inconsistent, naming the file, line and keyword.
    """
    rd = _Rd(path)
    lines = read_lines(path)
    items = _items(rd, lines)
    _check_version(rd, items)
    comments = []
    header, i = _header(rd, items, comments)
    meta, i = _metadata(rd, items, i, len(lines), comments)
    atts, covs = _data_blocks(rd, items, i, len(lines), frame_names)
    return AttitudeComprehensiveMessage(str(path), header, meta, tuple(atts), covs, tuple(comments))


def _check_version(rd, items):
    if not items or items[0][1] != "CCSDS_ACM_VERS":
        k = items[0][0] if items else 1
        raise rd.error("the first keyword must be CCSDS_ACM_VERS", k, "CCSDS_ACM_VERS")
    if items[0][2] != ACM_VERSION:
        raise rd.error(f"unsupported ACM version (this reader reads {ACM_VERSION})", items[0][0],
                       "CCSDS_ACM_VERS", items[0][3])  # fmt: skip


def _keywords(rd, items, i, stop, allowed, where, comments):
    """The keywords of ``items[i:]`` up to the ``stop`` keyword (or the end), and its index."""
    values = {}
    while i < len(items) and items[i][1] != stop:
        k, key, value, raw = items[i]
        if key == "COMMENT":
            comments.append(value)
        elif key in allowed:
            if key in values:
                raise rd.error("keyword given twice", k, key, raw)
            values[key] = value
        else:
            raise rd.error(f"keyword not allowed in the ACM {where}", k, key, raw)
        i += 1
    return values, i


def _header(rd, items, comments):
    """The header keywords (after the version line); returns them and the index of META_START."""
    header, i = _keywords(rd, items, 1, "META_START", _HEADER_KEYS, "header", comments)
    for key in ("CREATION_DATE", "ORIGINATOR"):
        if key not in header:
            raise rd.error("mandatory keyword missing from the ACM header", None, key)
    return header, i


def _metadata(rd, items, i, n_lines, comments):
    """The metadata block starting at ``items[i]``; returns it and the index after META_STOP."""
    if i >= len(items):
        raise rd.error("no META_START block", n_lines, "META_START")
    meta, i = _keywords(rd, items, i + 1, "META_STOP", _META_KEYS, "metadata", comments)
    if i >= len(items):
        raise rd.error("file ends in the metadata (META_STOP missing)", n_lines, "META_STOP")
    for key in ("OBJECT_NAME", "TIME_SYSTEM", "EPOCH_TZERO"):
        if key not in meta:
            raise rd.error("mandatory keyword missing from the ACM metadata", items[i][0], key)
    if meta["TIME_SYSTEM"] not in TIME_SYSTEMS:
        raise rd.error(f"time system must be one of {TIME_SYSTEMS}", None, "TIME_SYSTEM", meta["TIME_SYSTEM"])
    if epoch_problem(meta["EPOCH_TZERO"]):
        raise rd.error(epoch_problem(meta["EPOCH_TZERO"]), None, "EPOCH_TZERO", meta["EPOCH_TZERO"])
    return meta, i + 1


def _data_blocks(rd, items, i, n_lines, frame_names):
    """The ATT and COV blocks from ``items[i]`` to the end; returns the ATT list and the COV dict."""
    atts, covs = [], {}
    while i < len(items):
        k, key, _value, raw = items[i]
        if key == "ATT_START":
            att, i = _att_block(rd, items, i + 1, frame_names)
            atts.append(att)
        elif key == "COV_START":
            ref, cov, i = _cov_block(rd, items, i + 1, frame_names)
            if ref in covs:
                raise rd.error(f"a second COV block for COV_REF_FRAME {ref}", k, "COV_REF_FRAME", raw)
            covs[ref] = cov
        elif key is not None and key.endswith("_START") and key[:-6] in _OTHER:
            raise rd.error("only ATT and COV blocks are read (this block would be dropped)", k, key, raw)
        else:
            raise rd.error("expected ATT_START or COV_START", k, key, raw)
    if not atts:
        raise rd.error("no ATT block", n_lines, "ATT_START")
    return atts, covs


def _block(rd, items, i, stop, keys):
    seen, comments, rows = {}, [], []
    while True:
        if i >= len(items):
            raise rd.error(f"file ends inside a block ({stop} missing)", items[-1][0], stop)
        k, key, value, raw = items[i]
        i += 1
        if key == stop:
            return seen, comments, rows, i
        if key == "COMMENT":
            if seen or rows:
                raise rd.error("block COMMENT lines must come right after the block start", k, key, raw)
            comments.append(value)
        elif key is None:
            rows.append((k, value, raw))
        elif key in keys:
            if key in seen:
                raise rd.error("keyword given twice", k, key, raw)
            if rows:
                raise rd.error("keyword after the data lines", k, key, raw)
            seen[key] = (value, k, raw)
        else:
            raise rd.error("keyword not allowed in this block", k, key, raw)


def _numbers(rd, rows, n, bound):
    t, vals = [], []
    for k, text, raw in rows:
        toks = text.split()
        if len(toks) != n + 1:
            raise rd.error(f"expected a time and {n} values, got {len(toks)} fields", k, text=raw)
        nums = [parse_number(x, path=rd.path, line=k, field="data", text=raw, bound=bound) for x in toks]
        t.append(nums[0])
        vals.append(nums[1:])
    t = np.asarray(t)
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise rd.error("times must increase", rows[int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1][0])
    return t, np.asarray(vals, dtype=np.float64).reshape(len(rows), n)


def _att_block(rd, items, i, frame_names):
    start = items[i - 1][0]
    seen, comments, rows, i = _block(rd, items, i, "ATT_STOP", _ATT_KEYS)
    for key in ("REF_FRAME_A", "REF_FRAME_B", "NUMBER_STATES", "ATT_TYPE"):
        if key not in seen:
            raise rd.error(f"mandatory keyword missing from the ATT block of line {start}", start, key)
    v, k, raw = seen["ATT_TYPE"]
    if v != "QUATERNION" or "RATE_TYPE" in seen:
        raise rd.error("only ATT_TYPE = QUATERNION without rates is read", k, "ATT_TYPE", raw)
    v, k, raw = seen["NUMBER_STATES"]
    if v != "4":
        raise rd.error("a quaternion has NUMBER_STATES = 4", k, "NUMBER_STATES", raw)
    if not rows:
        raise rd.error("ATT block without data lines", start, "ATT_START")
    codes = {key: _code(rd, *seen[key][:1], seen[key][1], key, seen[key][2], frame_names)
             for key in ("REF_FRAME_A", "REF_FRAME_B")}  # fmt: skip
    if codes["REF_FRAME_A"] == codes["REF_FRAME_B"]:
        raise rd.error("REF_FRAME_B equals REF_FRAME_A", seen["REF_FRAME_B"][1], "REF_FRAME_B")
    t, v4 = _numbers(rd, rows, 4, 1.0 + NORM_MAX)
    q = np.concatenate([v4[:, 3:], v4[:, :3]], axis=1)  # scalar last -> first
    dev = np.abs(np.linalg.norm(q, axis=1) - 1.0)
    if np.any(dev > NORM_MAX):
        j = int(np.flatnonzero(dev > NORM_MAX)[0])
        raise rd.error(f"quaternion norm off 1 by {dev[j]:.3g}", rows[j][0], "data", rows[j][2])
    att_id = seen.get("ATT_ID", (None,))[0]
    return AcmAttitude(att_id, codes["REF_FRAME_B"], codes["REF_FRAME_A"], t, q, tuple(comments)), i


def _cov_block(rd, items, i, frame_names):
    start = items[i - 1][0]
    seen, _, rows, i = _block(rd, items, i, "COV_STOP", _COV_KEYS)
    for key in ("COV_BASIS", "COV_REF_FRAME", "COV_TYPE"):
        if key not in seen:
            raise rd.error(f"mandatory keyword missing from the COV block of line {start}", start, key)
    v, k, raw = seen["COV_TYPE"]
    if v != "ANGLE":
        raise rd.error("only COV_TYPE = ANGLE is read", k, "COV_TYPE", raw)
    if not rows:
        raise rd.error("COV block without data lines", start, "COV_START")
    ref = _code(rd, seen["COV_REF_FRAME"][0], seen["COV_REF_FRAME"][1], "COV_REF_FRAME",
                seen["COV_REF_FRAME"][2], frame_names)  # fmt: skip
    t, var = _numbers(rd, rows, 3, 1e12)
    if np.any(var < 0.0):
        j = int(np.flatnonzero(np.any(var < 0.0, axis=1))[0])
        raise rd.error("negative variance", rows[j][0], "data", rows[j][2])
    return ref, (t, var * DEG**2), i
