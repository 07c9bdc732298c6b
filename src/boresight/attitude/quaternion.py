"""Attitude quaternions: scalar first, passive, Hamilton product ([SB] Sec. 3).

The one convention of the package, stated as identities (each one is a test):

* ``q = (q0, q1, q2, q3)``, scalar first, float64, shape ``(..., 4)``.
* ``dcm_from_quat(q_BI) == C_BI`` with ``v_B = C_BI @ v_I`` and
  ``C(q) = (q0² − |v|²) I + 2 v vᵀ − 2 q0 [v×]`` — the paper's Λ of Eq. (2), Basilisk's β_BN and
  CCSDS ``(QC, Q1, Q2, Q3)`` for a rotation from the inertial frame to the body.
* ``compose(q_CB, q_BI) == quat_mul(q_BI, q_CB)`` (Hamilton product), so that
  ``dcm_from_quat(compose(a, b)) == dcm_from_quat(a) @ dcm_from_quat(b)``.
* ``quat_from_rotvec(phi)`` turns the frame by ``|phi|`` about ``phi``:
  ``C = cos φ I + (1 − cos φ) e eᵀ − sin φ [e×]``.

Single outputs are canonical (q0 ≥ 0); time series are made sign-continuous instead
(:func:`make_continuous`).
"""

import numpy as np

from .._checks import as_float64, check_finite, describe_index
from ..errors import InputError

__all__ = [
    "NORM_ERROR_TOL",
    "NORM_REPAIR_TOL",
    "canonical",
    "compose",
    "conj",
    "dcm_from_quat",
    "identity_quat",
    "make_continuous",
    "normalize",
    "quat_angle",
    "quat_from_dcm",
    "quat_from_rotvec",
    "quat_mul",
    "relative_angle",
    "rotate",
    "rotvec_from_quat",
]

NORM_REPAIR_TOL = 1e-6
"""|‖q‖ − 1| above this is renormalized *and counted* (docs/reliability.md §2)."""

NORM_ERROR_TOL = 1e-3
"""|‖q‖ − 1| above this is an error: such a quaternion points at a units or format bug."""

DCM_REPAIR_TOL = 1e-12
"""max |CᵀC − I| above this: the DCM is projected onto SO(3) (and counted)."""

DCM_ERROR_TOL = 1e-6
"""max |CᵀC − I| above this is an error (docs/reliability.md §6)."""


def _quat(q, name="q"):
    arr = as_float64(q, name, (4,))
    check_finite(arr, name)
    return arr


def identity_quat(shape=()):
    """Identity quaternions ``(1, 0, 0, 0)`` of batch shape ``shape``.

    Examples
    --------
    >>> from boresight.attitude import identity_quat
    >>> identity_quat()
    array([1., 0., 0., 0.])
    >>> identity_quat(2).shape
    (2, 4)
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


_MUL_BLOCK = 8192
"""Rows per block of a large :func:`quat_mul`: the columns and temporaries of a block stay in cache."""


def _mul_into(out, p, q, t1, t2):
    """``out = p ⊗ q`` on the strided columns, in the operation order of the vector formula."""
    p0, p1, p2, p3 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    mul, add, sub = np.multiply, np.add, np.subtract
    o = out[..., 0]  # p0 q0 − ((p1 q1 + p2 q2) + p3 q3)
    mul(p1, q1, out=o)
    add(o, mul(p2, q2, out=t1), out=o)
    add(o, mul(p3, q3, out=t1), out=o)
    sub(mul(p0, q0, out=t1), o, out=o)
    for k, (pk, qk, pc, qc, pd, qd) in enumerate(
        ((p1, q1, p2, q3, p3, q2), (p2, q2, p3, q1, p1, q3), (p3, q3, p1, q2, p2, q1)), start=1
    ):  # (p0 qk + q0 pk) + (p × q)_k
        o = out[..., k]
        sub(mul(pc, qc, out=o), mul(pd, qd, out=t1), out=o)
        add(add(mul(p0, qk, out=t1), mul(q0, pk, out=t2), out=t1), o, out=o)


def quat_mul(p, q):
    """Hamilton product ``p ⊗ q`` of quaternions, broadcast over leading axes.

    ``(p0 q0 − p·q,  p0 q + q0 p + p × q)``. To chain attitudes use :func:`compose`, which puts the
    factors in reading order.

    Notes
    -----
    Computed component by component on the strided columns, in the operation order of the vector
    formula (``p0 q0 − ((p1 q1 + p2 q2) + p3 q3)``, ``(p0 q1 + q0 p1) + (p2 q3 − p3 q2)``, ...), so
    the result is bit for bit that formula's; large batches go in blocks of ``_MUL_BLOCK`` rows that
    stay in cache. The inputs are checked for NaN and infinity through the output: every output
    component contains every component of both factors, so a non-finite input always gives a
    non-finite output, and only then are the inputs searched for the record to name.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import quat_mul
    >>> i, j = np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 0.0])
    >>> quat_mul(i, j)  # Hamilton: i j = k
    array([0., 0., 0., 1.])
    """
    p = as_float64(p, "p", (4,))
    q = as_float64(q, "q", (4,))
    try:
        shape = np.broadcast_shapes(p.shape, q.shape)
    except ValueError:
        raise InputError(
            f"p of shape {p.shape} and q of shape {q.shape} do not broadcast to (..., 4)"
        ) from None
    out = np.empty(shape)
    rows = out.size // 4
    if rows == 0:
        check_finite(p, "p")
        check_finite(q, "q")
        return out
    with np.errstate(invalid="ignore"):  # a non-finite input is reported below, not warned about
        if rows <= _MUL_BLOCK or not all(x.shape == shape or x.size == 4 for x in (p, q)):
            _mul_into(out, p, q, np.empty(shape[:-1]), np.empty(shape[:-1]))
        else:  # same shape or one single quaternion: flat row blocks
            o2, p2, q2 = (x.reshape(-1, 4) for x in (out, p, q))
            t1, t2 = np.empty(_MUL_BLOCK), np.empty(_MUL_BLOCK)
            for s in range(0, rows, _MUL_BLOCK):
                blk = slice(s, min(s + _MUL_BLOCK, rows))
                m = blk.stop - blk.start
                _mul_into(o2[blk], p2 if p2.shape[0] == 1 else p2[blk], q2 if q2.shape[0] == 1 else q2[blk],
                          t1[:m], t2[:m])  # fmt: skip
        finite = np.isfinite(np.add.reduce(out, axis=None))
    if not finite:
        check_finite(p, "p")  # names the record; finite inputs whose product overflows pass through
        check_finite(q, "q")
    return out


def compose(q_CB, q_BI):
    """Attitude of C relative to I from q_CB and q_BI, in reading order: ``C_CI = C_CB @ C_BI``.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import compose, dcm_from_quat, quat_from_rotvec
    >>> q_CB = quat_from_rotvec([0.0, 0.0, np.pi / 2])
    >>> q_BI = quat_from_rotvec([np.pi / 2, 0.0, 0.0])
    >>> q_CI = compose(q_CB, q_BI)  # read right to left: I -> B -> C
    >>> np.allclose(dcm_from_quat(q_CI), dcm_from_quat(q_CB) @ dcm_from_quat(q_BI))
    True
    """
    return quat_mul(q_BI, q_CB)


def conj(q):
    """Conjugate ``(q0, −q1, −q2, −q3)``: the inverse rotation of a unit quaternion (q_BI → q_IB).

    Examples
    --------
    >>> from boresight.attitude import conj
    >>> conj([0.5, 0.5, 0.5, 0.5])
    array([ 0.5, -0.5, -0.5, -0.5])
    """
    q = _quat(q)
    out = -q
    out[..., 0] = q[..., 0]
    return out


def normalize(q, *, t=None, name="q", return_count=False):
    """Unit quaternions from telemetry, with the checks of docs/reliability.md §1-2.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first quaternions; float32 is upcast.
    t : array_like, shape (...), optional
        Time tags [s], used only to locate bad records in error messages.
    name : str
        Argument name for messages.
    return_count : bool
        Also return the number of records whose norm was off by more than ``NORM_REPAIR_TOL``.

    Raises
    ------
    InputError
        A NaN or infinite component (naming the record and its time), a zero norm, or a norm off
        by more than ``NORM_ERROR_TOL`` (a units or format bug, not noise).

    Examples
    --------
    >>> from boresight.attitude import normalize
    >>> q, n_repaired = normalize([1.0, 0.0, 0.0, 1e-4], return_count=True)
    >>> print(f"{q[0]:.9f} {q[3]:.9f} {n_repaired}")
    0.999999995 0.000100000 0
    """
    q = as_float64(q, name, (4,))
    check_finite(q, name, t=t)
    norm = np.linalg.norm(q, axis=-1)
    dev = np.abs(norm - 1.0)
    if np.any(dev > NORM_ERROR_TOL):
        flat = np.flatnonzero(dev > NORM_ERROR_TOL)
        where = describe_index(flat[0], norm.shape, t) if norm.shape else "the single record"
        kind = "zero norm" if norm.flat[flat[0]] == 0 else f"norm {norm.flat[flat[0]]:.9g}"
        raise InputError(
            f"{name} at {where} has {kind}; unit quaternions are expected (|‖q‖−1| ≤ {NORM_ERROR_TOL:g})."
            f" {flat.size} record(s) fail: check the column order, scaling or units of the source"
        )
    out = q / norm[..., None]
    if return_count:
        return out, int(np.count_nonzero(dev > NORM_REPAIR_TOL))
    return out


def canonical(q):
    """The sign of each quaternion that has q0 > 0 (or, when q0 = 0, the first non-zero component > 0).

    Examples
    --------
    >>> from boresight.attitude import canonical
    >>> canonical([-0.5, 0.5, -0.5, 0.5])
    array([ 0.5, -0.5,  0.5, -0.5])
    >>> canonical([0.0, -1.0, 0.0, 0.0]) + 0.0  # 180°: the first non-zero component decides
    array([0., 1., 0., 0.])
    """
    q = _quat(q)
    lead = q[..., 0]
    if np.any(lead == 0.0):  # exactly 180°: the first non-zero vector component decides
        lead = lead.copy()
        for k in (1, 2, 3):
            lead = np.where(lead == 0.0, q[..., k], lead)
    return q * np.where(lead < 0.0, -1.0, 1.0)[..., None]


def make_continuous(q, *, axis=0, return_count=False):
    """Flip signs along a time axis so that consecutive quaternions have a non-negative dot product.

    The first sample keeps its sign. Returns the flipped series and, with ``return_count``, the
    number of sign changes that were undone (docs/reliability.md §4).

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import make_continuous
    >>> q = np.array([[1.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    >>> q_c, n_flipped = make_continuous(q, return_count=True)
    >>> q_c[:, 0], n_flipped
    (array([1., 1., 1.]), 2)
    """
    q = _quat(q)
    if q.ndim < 2:
        raise InputError(f"make_continuous needs a time series of shape (N, ..., 4), got {q.shape}")
    ax = axis % (q.ndim - 1)
    qm = np.moveaxis(q, ax, 0)
    dots = np.sum(qm[1:] * qm[:-1], axis=-1)
    flips = dots < 0.0
    sign = np.ones(qm.shape[:-1])
    sign[1:] = np.cumprod(np.where(flips, -1.0, 1.0), axis=0)
    out = np.moveaxis(qm * sign[..., None], 0, ax)
    if return_count:
        return out, int(np.count_nonzero(flips))
    return out


def dcm_from_quat(q):
    """Direction cosine matrix C(q), shape (..., 3, 3): ``dcm_from_quat(q_BI) == C_BI``.

    ``C = ((q0² − |v|²) I + 2 v vᵀ − 2 q0 [v×]) / ‖q‖²``; the division makes the result an exact
    rotation for quaternions that are not quite unit.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import dcm_from_quat, quat_from_rotvec
    >>> q_BI = quat_from_rotvec([0.0, 0.0, np.pi / 2])  # B turned by +90° about z
    >>> np.round(dcm_from_quat(q_BI), 12) + 0.0  # passive: v_B = C_BI @ v_I
    array([[ 0.,  1.,  0.],
           [-1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    q = _quat(q)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    if np.any(n2 == 0.0):
        raise InputError("dcm_from_quat got a zero quaternion; unit quaternions are expected")
    C = np.empty((*q.shape[:-1], 3, 3))
    C[..., 0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    C[..., 1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    C[..., 2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    C[..., 0, 1] = 2.0 * (q1 * q2 + q0 * q3)
    C[..., 1, 0] = 2.0 * (q1 * q2 - q0 * q3)
    C[..., 1, 2] = 2.0 * (q2 * q3 + q0 * q1)
    C[..., 2, 1] = 2.0 * (q2 * q3 - q0 * q1)
    C[..., 2, 0] = 2.0 * (q1 * q3 + q0 * q2)
    C[..., 0, 2] = 2.0 * (q1 * q3 - q0 * q2)
    return C / n2[..., None, None]


def _project_so3(C):
    """Nearest rotation matrix in the Frobenius norm (polar decomposition by SVD)."""
    U, _, Vt = np.linalg.svd(C)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def quat_from_dcm(C, *, return_count=False):
    """Canonical quaternion of a direction cosine matrix: ``quat_from_dcm(C_BI) == q_BI``.

    Robust at all angles (Shepperd's choice of the largest of 1 + tr C and 1 + 2 C_kk − tr C).
    A matrix that departs from orthonormality by more than ``DCM_REPAIR_TOL`` is first projected onto
    SO(3) by SVD (counted; ``return_count`` returns the count); by more than ``DCM_ERROR_TOL``, or
    with a negative determinant, it is an error (docs/reliability.md §6).

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import quat_from_dcm
    >>> C_BI = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> np.round(quat_from_dcm(C_BI), 6) + 0.0
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    C = as_float64(C, "C", (3, 3))
    check_finite(C, "C", components=2)
    dev = np.abs(np.swapaxes(C, -1, -2) @ C - np.eye(3)).max(axis=(-1, -2))
    det = np.linalg.det(C)
    if np.any(dev > DCM_ERROR_TOL) or np.any(det < 0):
        bad = (dev > DCM_ERROR_TOL) | (det < 0)
        first = int(np.flatnonzero(bad)[0])
        where = describe_index(first, dev.shape) if dev.shape else "the single matrix"
        raise InputError(
            f"C at {where} is not a rotation matrix (max |CᵀC − I| = {dev.flat[first]:.3g},"
            f" det = {det.flat[first]:.6g}); tolerance {DCM_ERROR_TOL:g}. Check transposition and units"
        )
    repair = dev > DCM_REPAIR_TOL
    n_repaired = int(np.count_nonzero(repair))
    if n_repaired:
        C = np.where(repair[..., None, None], _project_so3(C), C)
    c11, c22, c33 = C[..., 0, 0], C[..., 1, 1], C[..., 2, 2]
    tr = c11 + c22 + c33
    # Rows of the symmetric matrix 4 q qᵀ; the row with the largest diagonal is the best conditioned.
    rows = np.stack(
        [
            np.stack(
                [
                    1 + tr,
                    C[..., 1, 2] - C[..., 2, 1],
                    C[..., 2, 0] - C[..., 0, 2],
                    C[..., 0, 1] - C[..., 1, 0],
                ],
                -1,
            ),
            np.stack(
                [
                    C[..., 1, 2] - C[..., 2, 1],
                    1 + 2 * c11 - tr,
                    C[..., 0, 1] + C[..., 1, 0],
                    C[..., 0, 2] + C[..., 2, 0],
                ],
                -1,
            ),
            np.stack(
                [
                    C[..., 2, 0] - C[..., 0, 2],
                    C[..., 0, 1] + C[..., 1, 0],
                    1 + 2 * c22 - tr,
                    C[..., 1, 2] + C[..., 2, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    C[..., 0, 1] - C[..., 1, 0],
                    C[..., 0, 2] + C[..., 2, 0],
                    C[..., 1, 2] + C[..., 2, 1],
                    1 + 2 * c33 - tr,
                ],
                -1,
            ),
        ],
        axis=-2,
    )
    diag = np.stack([1 + tr, 1 + 2 * c11 - tr, 1 + 2 * c22 - tr, 1 + 2 * c33 - tr], axis=-1)
    k = np.argmax(diag, axis=-1)
    q = np.take_along_axis(rows, k[..., None, None], axis=-2)[..., 0, :]
    q = canonical(q / np.linalg.norm(q, axis=-1, keepdims=True))
    if return_count:
        return q, n_repaired
    return q


def quat_from_rotvec(phi):
    """Quaternion of the rotation vector ``phi`` [rad], shape (..., 3) → (..., 4).

    The frame turns by ``|phi|`` about ``phi``: ``(cos(|phi|/2), sin(|phi|/2) phi/|phi|)``, with the
    series of sin(x/2)/x near zero.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import quat_from_rotvec
    >>> np.round(quat_from_rotvec([0.0, 0.0, np.pi / 2]), 6) + 0.0
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    phi = as_float64(phi, "phi", (3,))
    check_finite(phi, "phi")
    theta = np.linalg.norm(phi, axis=-1)
    small = theta < 1e-4
    half_sinc = np.where(
        small, 0.5 - theta**2 / 48.0 + theta**4 / 3840.0, np.sin(0.5 * theta) / np.where(small, 1.0, theta)
    )
    return np.concatenate([np.cos(0.5 * theta)[..., None], half_sinc[..., None] * phi], axis=-1)


def rotvec_from_quat(q):
    """Rotation vector [rad] of the short rotation, angle in [0, π]: inverse of :func:`quat_from_rotvec`.

    The angle is ``2 atan2(|v|, |q0|)`` (accurate at all angles); near zero the series of
    atan(x)/x is used.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import rotvec_from_quat
    >>> s = np.sqrt(0.5)
    >>> np.round(rotvec_from_quat([s, 0.0, 0.0, s]), 6) + 0.0  # 90° about z [rad]
    array([0.      , 0.      , 1.570796])
    """
    q = canonical(_quat(q))
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q0 = q[..., 0]
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    x = n / np.where(q0 > 0, q0, 1.0)
    small = (x < 1e-4) & (q0 > 0)
    safe_n = np.where(n > 0, n, 1.0)
    scale = np.where(
        small,
        2.0 / np.where(q0 > 0, q0, 1.0) * (1.0 - x**2 / 3.0 + x**4 / 5.0),
        2.0 * np.arctan2(n, q0) / safe_n,
    )
    return scale[..., None] * v


def quat_angle(q):
    """Rotation angle [rad] in [0, π] of each quaternion (2 atan2(|v|, |q0|), exact near 0 and π).

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import quat_angle, quat_from_rotvec
    >>> print(f"{np.degrees(quat_angle(quat_from_rotvec([0.0, 0.3, 0.4]))):.6f}")
    28.647890
    """
    q = _quat(q)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def relative_angle(q_a, q_b):
    """Angle [rad] of the rotation between two attitudes of the same frame pair (sign-blind).

    Examples
    --------
    >>> from boresight.attitude import quat_from_rotvec, relative_angle
    >>> from boresight.constants import ARCSEC
    >>> q_a = quat_from_rotvec([0.0, 0.0, 1.0])
    >>> q_b = quat_from_rotvec([0.0, 0.0, 1.0 + 5.0 * ARCSEC])
    >>> print(f"{relative_angle(q_a, q_b) / ARCSEC:.6f}")
    5.000000
    """
    return quat_angle(compose(q_a, conj(q_b)))


def rotate(q_BI, v_I):
    """Components in B of vectors given in I: ``v_B = C_BI @ v_I``, broadcast over leading axes.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import quat_from_rotvec, rotate
    >>> q_BI = quat_from_rotvec([0.0, 0.0, np.pi / 2])
    >>> np.round(rotate(q_BI, [1.0, 0.0, 0.0]), 12) + 0.0  # x_I seen in B
    array([ 0., -1.,  0.])
    """
    q = _quat(q_BI, "q_BI")
    v = as_float64(v_I, "v_I", (3,))
    q0 = q[..., :1]
    u = q[..., 1:]
    n2 = np.sum(q * q, axis=-1, keepdims=True)
    out = (q0 * q0 - np.sum(u * u, -1, keepdims=True)) * v
    out = out + 2.0 * np.sum(u * v, -1, keepdims=True) * u - 2.0 * q0 * np.cross(u, v)
    return out / n2
