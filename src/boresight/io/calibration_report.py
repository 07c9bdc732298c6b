"""Reading back a calibration report's ``result.json`` (``docs/formats.md``, "Report directory"):
the one place where ``reconstruct`` and ``refine`` take the settings the calibration used.

:func:`read_result_cluster_settings` returns ``config.cluster`` of the file (``max_gap_s``,
``max_rate_deg_s``, ``smoother_window``, ``smoother_order``), each checked for type and range, so
that a hand-edited or damaged file is one :class:`~boresight.errors.ParseError` naming the file and
the field (docs/reliability.md §23, §28), never a failure further on.
:func:`read_result_head_rotations` returns the joint covariance of the q_VT_p (``estimates.q_VT``),
which ``reconstruct`` uses for the head-mount errors.
"""

import json
import math

from .._lexing import read_text
from ..errors import ParseError

__all__ = [
    "MAX_RESULT_BYTES",
    "RESULT_CLUSTER_KEYS",
    "read_result_cluster_settings",
    "read_result_head_rotations",
]

MAX_RESULT_BYTES = 1 << 28
"""Largest result.json read [bytes]."""
RESULT_CLUSTER_KEYS = ("max_gap_s", "max_rate_deg_s", "smoother_window", "smoother_order")


def _positive_float(v):
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v) and v > 0


def _count(v, lo):
    return not isinstance(v, bool) and isinstance(v, int) and lo <= v <= 100_000


_RULES = {
    "max_gap_s": (_positive_float, "a finite number of seconds > 0"),
    "max_rate_deg_s": (_positive_float, "a finite rate in deg/s > 0"),
    "smoother_window": (lambda v: _count(v, 1) and v % 2 == 1, "an odd integer number of samples >= 1"),
    "smoother_order": (lambda v: _count(v, 0), "an integer degree >= 0"),
}


def _load(path):
    """The JSON document of ``path``; ParseError when it cannot be read or is not JSON."""
    text = read_text(path, MAX_RESULT_BYTES)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParseError(f"not valid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    except RecursionError:
        raise ParseError("not valid JSON: nested too deeply", path=path) from None


def read_result_cluster_settings(path):
    """``config.cluster`` of the calibration report ``path`` (``result.json``), validated.

    Returns
    -------
    dict
        ``{key: value}`` for :data:`RESULT_CLUSTER_KEYS` (floats for the first two, ints after).

    Raises
    ------
    ParseError
        The file cannot be read, is not JSON, or a field is missing or out of range; the message
        names the file and the field (``config.cluster.max_gap_s`` ...).
    """
    doc = _load(path)
    node = doc
    for i, key in enumerate(("config", "cluster")):
        if not isinstance(node, dict) or key not in node:
            where = ".".join(("config", "cluster")[: i + 1])
            raise ParseError(
                "missing in the calibration report (was it written by boresight calibrate?)",
                path=path,
                field=where,
            )
        node = node[key]
    if not isinstance(node, dict):
        raise ParseError(f"expected an object, got {type(node).__name__}", path=path, field="config.cluster")
    out = {}
    for key in RESULT_CLUSTER_KEYS:
        field = f"config.cluster.{key}"
        if key not in node:
            raise ParseError("missing in the calibration report", path=path, field=field)
        ok, want = _RULES[key]
        v = node[key]
        if not ok(v):
            raise ParseError(f"expected {want}, got {json.dumps(v)[:60]}", path=path, field=field)
        out[key] = float(v) if key.endswith("_s") else int(v)
    if out["smoother_order"] >= out["smoother_window"]:
        raise ParseError(
            f"expected an order below smoother_window = {out['smoother_window']}, "
            f"got {out['smoother_order']}",
            path=path,
            field="config.cluster.smoother_order",
        )
    return out


def read_result_head_rotations(path):
    """``(heads, cov_joint, q_VA_direct)`` of a calibration report, or None when absent.

    ``heads`` a tuple of head indices, ``cov_joint`` the (3H, 3H) joint covariance of
    ``estimates.q_VT`` as a nested list [rad², V axes], checked for shape and finiteness, and the
    q of ``estimates.q_VA_direct`` (the solve the q_VT_p belong to); a malformed entry is a
    :class:`~boresight.errors.ParseError`.
    """
    doc = _load(path)
    est = doc.get("estimates") if isinstance(doc, dict) else None
    vt = est.get("q_VT") if isinstance(est, dict) else None
    if not isinstance(vt, dict) or vt.get("cov_joint_rad2") is None:
        return None
    field = "estimates.q_VT"
    try:
        heads = tuple(int(h["head"]) for h in vt["heads"])
        J = [[float(x) for x in row] for row in vt["cov_joint_rad2"]]
        q_direct = [float(x) for x in doc["estimates"]["q_VA_direct"]["q"]]
    except (KeyError, TypeError, ValueError):
        raise ParseError("expected heads [{head: int}] and cov_joint_rad2 [[number]]", path=path,
                         field=field) from None  # fmt: skip
    n = 3 * len(heads)
    if len(J) != n or any(len(row) != n for row in J) or not all(math.isfinite(x) for r in J for x in r):
        raise ParseError(f"cov_joint_rad2 must be a finite {n} x {n} matrix for {len(heads)} heads",
                         path=path, field=f"{field}.cov_joint_rad2")  # fmt: skip
    return heads, J, q_direct
