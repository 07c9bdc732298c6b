"""``boresight compare``: two calibrations of the same spacecraft tested against each other.

Reads the ``result.json`` of two calibration report directories (``docs/formats.md``) and compares
the products that do not depend on which heads defined the cluster frame A
(:mod:`boresight.calibration.comparison`): each head's q_VT_p used in both, and q_VA in the common
frame A' of the heads used in both. Each difference comes with its covariance (the two calibrations
are independent data), χ² (3 dof), p-value and a verdict at ``alpha``. The report directory holds
``result.json`` and ``index.html``. The results are immutable (read-only arrays, frozen dataclasses).
"""

import json
import pathlib
from dataclasses import dataclass

import numpy as np

from ..calibration.comparison import common_frame_alignment, compare_rotations
from ..constants import ARCSEC
from ..errors import InputError, ParseError
from ._frozen import freeze_fields

__all__ = ["CalibrationProducts", "Comparison", "compare_reports", "read_calibration_products"]


@dataclass(frozen=True)
class CalibrationProducts:
    """What ``compare`` needs of one calibration report: heads, q_VT_p and their joint covariance."""

    path: str
    heads: tuple
    names: tuple
    q_VT: np.ndarray
    cov_joint: np.ndarray
    q_TB_nominal: np.ndarray
    q_VA: np.ndarray
    q_VA_cov: np.ndarray
    epoch: str
    time_scale: str

    def __post_init__(self):
        freeze_fields(self)


@dataclass(frozen=True)
class Comparison:
    """The differences B − A (V axes) per common head and in the common cluster frame."""

    report_a: str
    report_b: str
    heads_common: tuple
    heads_only_a: tuple
    heads_only_b: tuple
    per_head: tuple
    common_frame: object
    same_heads_q_VA: object
    alpha: float
    epoch: str
    time_scale: str

    def __post_init__(self):
        freeze_fields(self)

    @property
    def significant(self):
        return any(d.significant for d in (*self.per_head, self.common_frame))


def _field(doc, path, keys):
    cur = doc
    for k in keys:
        if not isinstance(cur, dict) or k not in cur:
            raise ParseError(
                "not a boresight calibration result (missing field); give a report directory written by"
                " 'boresight calibrate'",
                path=path,
                field=".".join(keys),
            )
        cur = cur[k]
    return cur


def _array(doc, path, keys, shape):
    value = _field(doc, path, keys)
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != shape or not np.all(np.isfinite(a)):
        raise ParseError(f"expected a finite array of shape {shape}", path=path, field=".".join(keys))
    return a


def read_calibration_products(report_dir):
    """:class:`CalibrationProducts` from ``REPORT_DIR/result.json`` (ParseError naming the field)."""
    path = pathlib.Path(report_dir) / "result.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParseError("no result.json: not a calibration report directory", path=path) from None
    except OSError as exc:
        raise ParseError(f"cannot read: {exc.strerror or exc}", path=path) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ParseError(f"not valid JSON: {exc}", path=path) from None
    if _field(doc, path, ["format"]) != "boresight-result":
        raise ParseError("not a boresight result file", path=path, field="format")
    if int(_field(doc, path, ["format_version"])) < 2:
        raise ParseError(
            "a result.json of format_version 1 has no q_VT products; calibrate the run again",
            path=path,
            field="format_version",
        )
    heads = _field(doc, path, ["estimates", "q_VT", "heads"])
    if not isinstance(heads, list) or not heads:
        raise ParseError("expected a non-empty list of heads", path=path, field="estimates.q_VT.heads")
    H = len(heads)
    q_VT = np.array([_array(h, path, ["q"], (4,)) for h in heads])
    q_TB = np.array([_array(h, path, ["q_TB_nominal"], (4,)) for h in heads])
    return CalibrationProducts(
        path=str(pathlib.Path(report_dir)),
        heads=tuple(int(_field(h, path, ["head"])) for h in heads),
        names=tuple(str(_field(h, path, ["name"])) for h in heads),
        q_VT=q_VT,
        cov_joint=_array(doc, path, ["estimates", "q_VT", "cov_joint_rad2"], (3 * H, 3 * H)),
        q_TB_nominal=q_TB,
        q_VA=_array(doc, path, ["estimates", "q_VA", "q"], (4,)),
        q_VA_cov=_array(doc, path, ["estimates", "q_VA", "cov_rad2"], (3, 3)),
        epoch=str(_field(doc, path, ["epoch"])),
        time_scale=str(_field(doc, path, ["time_scale"])),
    )


def compare_reports(report_a, report_b, *, alpha=0.01):
    """Compare two calibration reports (class :class:`Comparison`).

    Raises
    ------
    ParseError
        A report that is not a calibration result of format_version ≥ 2.
    InputError
        No head used by both calibrations (nothing in common to compare).
    """
    a, b = read_calibration_products(report_a), read_calibration_products(report_b)
    common = tuple(p for p in a.heads if p in b.heads)
    if not common:
        raise InputError(
            f"the calibrations share no head ({a.path}: {list(a.heads)}, {b.path}: {list(b.heads)}):"
            " their frames cannot be related"
        )
    ia = [a.heads.index(p) for p in common]
    ib = [b.heads.index(p) for p in common]
    per_head = []
    for p, i, j in zip(common, ia, ib, strict=True):
        ca = a.cov_joint[3 * i : 3 * i + 3, 3 * i : 3 * i + 3]
        cb = b.cov_joint[3 * j : 3 * j + 3, 3 * j : 3 * j + 3]
        per_head.append(compare_rotations(f"q_VT head {p}", a.q_VT[i], ca, b.q_VT[j], cb, alpha=alpha))
    qa, Pa = common_frame_alignment(a.q_VT, a.cov_joint, a.q_TB_nominal, ia)
    qb, Pb = common_frame_alignment(b.q_VT, b.cov_joint, b.q_TB_nominal, ib)
    common_frame = compare_rotations(
        "q_VA in the common frame of heads " + ", ".join(map(str, common)), qa, Pa, qb, Pb, alpha=alpha
    )
    same = None
    if set(a.heads) == set(b.heads):  # the same definition of A: the reported q_VA compare directly
        same = compare_rotations("q_VA (same heads)", a.q_VA, a.q_VA_cov, b.q_VA, b.q_VA_cov, alpha=alpha)
    return Comparison(
        report_a=a.path,
        report_b=b.path,
        heads_common=common,
        heads_only_a=tuple(p for p in a.heads if p not in common),
        heads_only_b=tuple(p for p in b.heads if p not in common),
        per_head=tuple(per_head),
        common_frame=common_frame,
        same_heads_q_VA=same,
        alpha=float(alpha),
        epoch=a.epoch,
        time_scale=a.time_scale,
    )


def _difference_dict(d):
    return {
        "name": d.name,
        "delta_V_arcsec": (d.delta / ARCSEC).tolist(),
        "sigma_arcsec": (np.sqrt(np.diag(d.cov)) / ARCSEC).tolist(),
        "cov_rad2": d.cov,
        "chi2": d.chi2,
        "dof": 3,
        "p_value": d.p_value,
        "significant": d.significant,
    }


def write_comparison_report(cmp, out_dir, *, creation_date=None):
    """Write ``result.json`` and ``index.html`` of a :class:`Comparison`; returns the paths."""
    from ..io.report import ReportHeader, write_index_html, write_result_json

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    header = ReportHeader(epoch=cmp.epoch, time_scale=cmp.time_scale, creation_date=creation_date)
    diffs = [*cmp.per_head, cmp.common_frame] + ([cmp.same_heads_q_VA] if cmp.same_heads_q_VA else [])
    body = {
        "format_name": "boresight-compare",
        "report_a": cmp.report_a,
        "report_b": cmp.report_b,
        "heads_common": list(cmp.heads_common),
        "heads_only_a": list(cmp.heads_only_a),
        "heads_only_b": list(cmp.heads_only_b),
        "alpha": cmp.alpha,
        "differences": [_difference_dict(d) for d in diffs],
        "significant": cmp.significant,
        "note": "B − A, V axes; the two calibrations are taken as independent data",
    }
    paths = [str(write_result_json(out / "result.json", body, header=header))]
    facts = [("report A", cmp.report_a), ("report B", cmp.report_b)]
    facts += [
        (d.name, f"Δ = {', '.join(f'{x / ARCSEC:+.3f}' for x in d.delta)} arcsec; χ² = {d.chi2:.2f} (3 dof),"
         f" p = {d.p_value:.3g}: {'SIGNIFICANT' if d.significant else 'consistent'}")
        for d in diffs
    ]  # fmt: skip
    paths.append(
        str(write_index_html(out / "index.html", header=header, title="boresight comparison", facts=facts))
    )
    return tuple(paths)
