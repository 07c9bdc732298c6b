"""Strict reader of CCSDS APM files (CCSDS 504.0-B-2, [CCSDS-ADM]; layout: :mod:`boresight.io.apm`).

:func:`read_apm` reads the files that :func:`~boresight.io.apm_message.write_apm` writes (and other
APMs that use only quaternion blocks and the frame names of :mod:`boresight.io.apm_message`): any
malformed or inconsistent input is one :class:`~boresight.errors.ParseError` naming the file, line
and field.

Reader rules (docs/reliability.md §23-24): UTF-8 (BOM and CRLF accepted), ``KEYWORD = value`` lines, blank
lines anywhere; keywords only in their section and order (header, metadata, ``EPOCH``, blocks);
mandatory keywords present, none repeated; only quaternion blocks (other blocks are refused:
the reader would otherwise drop data); plain decimal numbers; ``|‖q‖ − 1| ≤ 1e-6`` is kept as
written, up to ``1e-3`` renormalised with a :class:`~boresight.errors.DataRepairWarning`, beyond
an error; covariance finite, symmetric and positive semi-definite.
"""

import re
import warnings

import numpy as np

from .._lexing import parse_number, read_lines
from ..constants import ARCSEC
from ..errors import DataRepairWarning, InputError, ParseError
from ._kvn import (
    DEFAULT_FRAME_NAMES,
    KVN_LINE,
    NORM_KEEP,
    NORM_MAX,
    STRUCT,
    STRUCT_LINE,
    TEXT,
    epoch_problem,
    store_keyword,
)
from .apm_message import (
    APM_MAX_COV_RAD2,
    APM_VERSION,
    TIME_SYSTEMS,
    ApmQuaternion,
    AttitudeParameterMessage,
    apm_frame_code,
    covariance_problem,
)

__all__ = ["read_apm"]

_SIGMA_RTOL = 1e-9

_HEADER_KEYS = ("CREATION_DATE", "ORIGINATOR", "MESSAGE_ID", "CLASSIFICATION")
_META_KEYS = ("OBJECT_NAME", "OBJECT_ID", "CENTER_NAME", "TIME_SYSTEM")
_QUAT_KEYS = ("REF_FRAME_A", "REF_FRAME_B", "Q1", "Q2", "Q3", "QC")
_QUAT_OPTIONAL = ("Q1_DOT", "Q2_DOT", "Q3_DOT", "QC_DOT")
_OTHER_BLOCKS = ("EULER", "ANGVEL", "SPIN", "INERTIA", "MAN")


class _Reader:
    """State of one strict pass over the KVN lines."""

    def __init__(self, path):
        self.path = path
        self.skip = False

    def error(self, problem, line=None, field=None, text=None):
        return ParseError(problem, path=self.path, line=line, field=field, text=text)


def read_apm(path, *, frame_names=DEFAULT_FRAME_NAMES, companion=True, other_blocks="refuse"):
    """Read an APM written by :func:`~boresight.io.apm_message.write_apm` (or any APM 2.0 of quaternions).

    Parameters
    ----------
    path : str or path-like
        The KVN file.
    frame_names : CcsdsFrameNames
        Names of our frames (default: the SANA names of :mod:`boresight.io._kvn`); the names of
        earlier boresight files and standard celestial frames are read too.
    companion : bool
        When the header names a companion ACM (``boresight: companion_acm = FILE``), also return the
        ACM's rotations that the APM does not hold (with their covariances).
    other_blocks : {"refuse", "skip"}
        What to do with EULER, ANGVEL, SPIN, INERTIA and MAN blocks: refuse the file (default: their
        data would be dropped), or skip them, each listed in ``skipped_blocks`` with its line.

    Returns
    -------
    AttitudeParameterMessage
        With each block as :class:`ApmQuaternion` (covariance from the ``boresight:`` comments).

    Raises
    ------
    ParseError
        Anything malformed or inconsistent, naming the file, line, keyword and text.
    """
    lines = read_lines(path)
    rd = _Reader(path)
    items = []  # (line number, keyword, value, raw text)
    for k, raw in enumerate(lines, start=1):
        ln = raw.strip()
        if not ln:
            continue
        if not TEXT.match(ln):
            raise rd.error("non-ASCII or control character (KVN is ASCII)", k, text=raw)
        if ln == "COMMENT" or ln.startswith("COMMENT "):
            items.append((k, "COMMENT", ln[7:].strip(), raw))
            continue
        if re.match(r"^[A-Z_]+_(START|STOP)$", ln):
            items.append((k, ln, None, raw))
            continue
        m = KVN_LINE.match(ln)
        if m is None:
            raise rd.error("expected 'KEYWORD = value', 'COMMENT text' or a block delimiter", k, text=raw)
        if not m[2]:
            raise rd.error("empty value", k, field=m[1], text=raw)
        items.append((k, m[1], m[2], raw))
    if not items:
        raise rd.error("empty file: expected 'CCSDS_APM_VERS = 2.0' on the first line", len(lines) or None)
    items = _unwrap_meta(rd, items)
    pos = _read_header_meta(rd, items)
    if other_blocks not in ("refuse", "skip"):
        raise InputError(f"other_blocks must be 'refuse' or 'skip', got {other_blocks!r}")
    rd.skip = other_blocks == "skip"
    msg = _read_data(rd, items, pos, lines, frame_names)
    return _with_companion(rd, msg, frame_names) if companion else msg


def _unwrap_meta(rd, items):
    """Drop a META_START/META_STOP pair around the metadata (ccsds-ndm-py writes one; the APM has none)."""
    keys = [it[1] for it in items]
    if "META_START" not in keys and "META_STOP" not in keys:
        return items
    first_data = next(
        (j for j, key in enumerate(keys) if key == "EPOCH" or key in ("QUAT_START", "EULER_START")),
        len(keys),
    )
    a = keys.index("META_START") if "META_START" in keys else None
    b = keys.index("META_STOP") if "META_STOP" in keys else None
    if (
        a is None
        or b is None
        or not a < b < first_data
        or keys.count("META_START") + keys.count("META_STOP") != 2
    ):
        k, _, _, raw = items[a if a is not None else b]
        raise rd.error("META_START and META_STOP must enclose the metadata, once", k, "META_START", raw)
    return [it for j, it in enumerate(items) if j not in (a, b)]


def _with_companion(rd, msg, frame_names):
    """The message with the companion ACM's other rotations appended (``companion_acm`` set)."""
    import dataclasses
    import pathlib

    from .acm import read_acm

    name = None
    rest = []
    for c in msg.comments:
        m = STRUCT_LINE.match(c) if c.startswith(STRUCT) else None
        if m is not None and m[1] == "companion_acm":
            name = m[2]
        else:
            rest.append(c)
    if name is None:
        return msg
    acm_path = pathlib.Path(rd.path).parent / name
    if not acm_path.is_file():
        raise rd.error(f"the companion ACM {name} is missing", None, "companion_acm")
    acm = read_acm(acm_path, frame_names=frame_names)
    if acm.epoch.rstrip("Z") != msg.epoch.rstrip("Z") or acm.time_system != msg.time_system:
        raise rd.error(
            f"the companion ACM {name} has EPOCH_TZERO {acm.epoch} {acm.time_system}, the APM "
            f"{msg.epoch} {msg.time_system}",
            None,
            "companion_acm",
        )
    have = {(r.frame, r.relative_to) for r in msg.rotations}
    extra = tuple(r for r in acm.rotations() if (r.frame, r.relative_to) not in have)
    return dataclasses.replace(msg, rotations=msg.rotations + extra, comments=tuple(rest), companion_acm=name)


def _read_header_meta(rd, items):
    """Parse the header and metadata; returns (position after them, dict of values)."""
    k, key, value, raw = items[0]
    if key != "CCSDS_APM_VERS":
        raise rd.error("the first keyword must be CCSDS_APM_VERS", k, field=key, text=raw)
    if value != APM_VERSION:
        raise rd.error(f"unsupported APM version (this reader reads {APM_VERSION})", k, field=key, text=raw)
    vals = {"header_comments": [], "meta_comments": []}
    i = 1
    section = "header"
    seen = {}
    while i < len(items):
        k, key, value, raw = items[i]
        if key == "COMMENT":
            if section == "header" and seen:
                _require(rd, seen, ("CREATION_DATE", "ORIGINATOR"), k, "header")
                section = "meta"  # a comment after the header keywords opens the metadata
            if section == "meta" and "OBJECT_NAME" in seen:
                break  # metadata comments come before OBJECT_NAME: this one opens the data section
            vals[f"{section}_comments"].append(value)
        elif key in _HEADER_KEYS and section == "header":
            store_keyword(rd, seen, key, value, k, raw)
        elif key in _META_KEYS:
            if section == "header":
                _require(rd, seen, ("CREATION_DATE", "ORIGINATOR"), k, "header")
                section = "meta"
            store_keyword(rd, seen, key, value, k, raw)
        elif key == "EPOCH" or key.endswith("_START"):
            break
        else:
            where = "header" if section == "header" else "metadata"
            raise rd.error(f"keyword not allowed in the APM {where}", k, key, raw)
        i += 1
    end = items[i][0] if i < len(items) else items[-1][0]
    _require(rd, seen, ("CREATION_DATE", "ORIGINATOR"), end, "header")
    _require(rd, seen, ("OBJECT_NAME", "OBJECT_ID", "TIME_SYSTEM"), end, "metadata")
    meta_order = [key for key in seen if key in _META_KEYS]
    if meta_order[0] != "OBJECT_NAME":
        _, kk, raw = seen[meta_order[0]]
        raise rd.error("OBJECT_NAME must be the first metadata keyword", kk, meta_order[0], raw)
    for key in ("CREATION_DATE",):
        v, kk, raw = seen[key]
        problem = epoch_problem(v)
        if problem:
            raise rd.error(problem, kk, key, raw)
    v, kk, raw = seen["TIME_SYSTEM"]
    if v not in TIME_SYSTEMS:
        raise rd.error(f"time system must be one of {TIME_SYSTEMS}", kk, "TIME_SYSTEM", raw)
    vals.update({key: v for key, (v, _, _) in seen.items()})
    return i, vals


def _require(rd, seen, keys, k, where):
    for key in keys:
        if key not in seen:
            raise rd.error(f"mandatory keyword missing from the APM {where}", k, key)


def _read_data(rd, items, pos, lines, frame_names):
    i, vals = pos
    data_comments = []
    while i < len(items) and items[i][1] == "COMMENT":
        data_comments.append(items[i][2])
        i += 1
    if i >= len(items) or items[i][1] != "EPOCH":
        k, raw = (items[i][0], items[i][3]) if i < len(items) else (len(lines), None)
        raise rd.error("expected EPOCH at the start of the APM data", k, "EPOCH", raw)
    k, _, epoch, raw = items[i]
    problem = epoch_problem(epoch)
    if problem:
        raise rd.error(problem, k, "EPOCH", raw)
    i += 1
    rotations = []
    skipped = []
    while i < len(items):
        k, key, _, raw = items[i]
        if key == "QUAT_START":
            rot, i = _read_quat_block(rd, items, i + 1, lines, frame_names)
            if any(r.frame == rot.frame and r.relative_to == rot.relative_to for r in rotations):
                raise rd.error(f"a second block for q_{rot.name}", k, "QUAT_START", raw)
            rotations.append(rot)
            continue
        if key.endswith("_START") and key[:-6] in _OTHER_BLOCKS:
            if not rd.skip:
                raise rd.error("only quaternion blocks are read (this block would be dropped)", k, key, raw)
            stop = f"{key[:-6]}_STOP"
            j = next((j for j in range(i + 1, len(items)) if items[j][1] == stop), None)
            if j is None:
                raise rd.error(f"file ends inside a {key[:-6]} block ({stop} missing)", len(lines), stop)
            skipped.append(f"{key[:-6]} (line {k})")
            i = j + 1
            continue
        raise rd.error("expected QUAT_START", k, key, raw)
    if not rotations:
        raise rd.error("no quaternion block (QUAT_START ... QUAT_STOP)", len(lines), "QUAT_START")
    try:
        return AttitudeParameterMessage(
            epoch=epoch,
            time_system=vals["TIME_SYSTEM"],
            creation_date=vals["CREATION_DATE"],
            rotations=tuple(rotations),
            originator=vals["ORIGINATOR"],
            object_name=vals["OBJECT_NAME"],
            object_id=vals["OBJECT_ID"],
            message_id=vals.get("MESSAGE_ID"),
            center_name=vals.get("CENTER_NAME"),
            comments=tuple(vals["header_comments"] + vals["meta_comments"] + data_comments),
            skipped_blocks=tuple(skipped),
        )
    except InputError as exc:  # a value the message refuses (already checked above; kept as a net)
        raise rd.error(str(exc), items[0][0]) from None


def _read_quat_block(rd, items, i, lines, frame_names):
    """Parse one block from items[i] (after QUAT_START); returns (ApmQuaternion, next index)."""
    start_line = items[i - 1][0]
    seen = {}
    comments = []
    struct = {}
    while True:
        if i >= len(items):
            raise rd.error("file ends inside a quaternion block (QUAT_STOP missing)", len(lines), "QUAT_STOP")
        k, key, value, raw = items[i]
        i += 1
        if key == "QUAT_STOP":
            break
        if key == "COMMENT":
            if seen:
                raise rd.error("block COMMENT lines must come right after QUAT_START", k, key, raw)
            if value.startswith(STRUCT):
                m = STRUCT_LINE.match(value)
                if m is None:
                    raise rd.error("expected 'COMMENT boresight: name = value'", k, key, raw)
                if m[1] in struct:
                    raise rd.error(f"'{m[1]}' given twice (first on line {struct[m[1]][1]})", k, m[1], raw)
                struct[m[1]] = (m[2], k, raw)
            else:
                comments.append(value)
            continue
        if key not in _QUAT_KEYS + _QUAT_OPTIONAL:
            raise rd.error("keyword not allowed in a quaternion block", k, key, raw)
        store_keyword(rd, seen, key, value, k, raw)
    _require(rd, seen, _QUAT_KEYS, items[i - 1][0], f"quaternion block of line {start_line}")
    frames = {}
    for key in ("REF_FRAME_A", "REF_FRAME_B"):
        v, k, raw = seen[key]
        code = apm_frame_code(v, frame_names)
        if code is None:
            raise rd.error(
                f"unknown frame name; expected one of {[frame_names.name(c) for c in 'IBVSA']}, "
                f"{frame_names.head.replace('{n}', 'n')} or a standard celestial frame (EME2000 ...)",
                k,
                key,
                raw,
            )
        frames[key] = code
    if frames["REF_FRAME_A"] == frames["REF_FRAME_B"]:
        v, k, raw = seen["REF_FRAME_B"]
        raise rd.error("REF_FRAME_B equals REF_FRAME_A", k, "REF_FRAME_B", raw)
    comp = {}
    for key in ("QC", "Q1", "Q2", "Q3", *(c for c in _QUAT_OPTIONAL if c in seen)):
        v, k, raw = seen[key]
        comp[key] = parse_number(v, path=rd.path, line=k, field=key, text=raw, bound=1.0 + NORM_MAX)
    q = np.array([comp["QC"], comp["Q1"], comp["Q2"], comp["Q3"]])
    dev = abs(float(np.linalg.norm(q)) - 1.0)
    if dev > NORM_MAX:
        v, k, raw = seen["QC"]
        problem = f"quaternion norm off 1 by {dev:.3g} (> {NORM_MAX}): not a unit quaternion"
        raise rd.error(problem, k, "QC", raw)
    if dev > NORM_KEEP:
        warnings.warn(
            f"{rd.path}:{start_line}: quaternion block renormalised (norm off 1 by {dev:.3g})",
            DataRepairWarning,
            stacklevel=4,
        )
        q = q / np.linalg.norm(q)
    cov = _read_struct(rd, struct, start_line)
    try:
        rot = ApmQuaternion(
            frame=frames["REF_FRAME_B"],
            relative_to=frames["REF_FRAME_A"],
            q=tuple(float(x) for x in q),
            cov_rad2=cov,
            comments=tuple(comments),
        )
    except InputError as exc:  # checked above; kept as a net so that only ParseError leaves
        raise rd.error(str(exc), start_line, "QUAT_START") from None
    if "rotation" in struct:
        v, k, raw = struct["rotation"]
        if v != f"q_{rot.name}":
            problem = f"rotation name disagrees with the frames (expected q_{rot.name})"
            raise rd.error(problem, k, "rotation", raw)
    return rot, i


def _numbers(rd, entry, field, n, bound):
    v, k, raw = entry
    toks = v.split()
    if len(toks) != n:
        raise rd.error(f"expected {n} numbers, got {len(toks)}", k, field, raw)
    return [parse_number(t, path=rd.path, line=k, field=field, text=raw, bound=bound) for t in toks]


def _read_struct(rd, struct, start_line):
    """Covariance (or None) from the ``boresight:`` comments of one block, checked."""
    rows = [f"covariance_rad2_row{j}" for j in (1, 2, 3)]
    known = {"rotation", "sigma_arcsec", *rows}
    for name, (_, k, raw) in struct.items():
        if name not in known:
            raise rd.error(f"unknown boresight comment field (expected one of {sorted(known)})", k, name, raw)
    present = [r in struct for r in rows]
    if not any(present):
        if "sigma_arcsec" in struct:
            _, k, raw = struct["sigma_arcsec"]
            raise rd.error("sigma_arcsec without the covariance rows", k, "sigma_arcsec", raw)
        return None
    if not all(present):
        missing = rows[present.index(False)]
        raise rd.error("covariance rows incomplete", start_line, missing)
    P = np.array([_numbers(rd, struct[r], r, 3, APM_MAX_COV_RAD2) for r in rows])
    problem = covariance_problem(P)
    if problem:
        _, k, raw = struct[rows[0]]
        raise rd.error(f"covariance {problem}", k, rows[0], raw)
    if "sigma_arcsec" in struct:
        sig = np.array(_numbers(rd, struct["sigma_arcsec"], "sigma_arcsec", 3, 1e12))
        expect = np.sqrt(np.clip(np.diag(P), 0.0, None)) / ARCSEC
        if np.any(np.abs(sig - expect) > _SIGMA_RTOL * np.maximum(expect, 1e-300) + 1e-300):
            _, k, raw = struct["sigma_arcsec"]
            raise rd.error(
                f"sigma_arcsec disagrees with the covariance diagonal (expected {expect.tolist()})",
                k,
                "sigma_arcsec",
                raw,
            )
    return tuple(tuple(float(x) for x in row) for row in P)
