"""Two calibrations of the same spacecraft tested against each other, free of the definition of A.

The cluster frame A is the chordal mean of the body frames seen through the *used* heads' nominal
mounts (``docs/conventions.md``): two calibrations that used different heads (a head blinded in
one of them) realise different A, and their q_VA differ by that gauge, not by a change of the
spacecraft. Two products are free of it:

* ``q_VT_p`` for each head p used in both (V relative to the head's own frame), compared directly:
  ``Δ_p = rotvec(compose(q_VT_p^B, conj(q_VT_p^A)))`` (V axes) with covariance ``P_A + P_B``
  (independent data);
* q_VA in a **common definition**: A' = the chordal mean of ``q_{B_p V} = compose(conj(q_TB_p^nom),
  conj(q_VT_p))`` over the heads common to both, ``q_VA' = conj(mean)``. To first order its error
  (V axes) is the mean of the heads' ``e_VT_p``, so its covariance is ``J P_joint Jᵀ``,
  ``J = (1/n) [I … I]`` over the common heads.

The test statistic of each difference is ``χ² = Δᵀ (P_A + P_B)⁻¹ Δ`` (3 dof) with its p-value; a
difference is reported significant below ``alpha``.
"""

from dataclasses import dataclass

import numpy as np

from ..attitude import canonical, compose, conj, rotvec_from_quat
from ..errors import InputError

__all__ = ["Difference", "common_frame_alignment", "compare_rotations"]


@dataclass(frozen=True)
class Difference:
    """A rotation difference B − A [rad, V axes] with its covariance and test."""

    name: str
    delta: np.ndarray
    cov: np.ndarray
    chi2: float
    p_value: float
    significant: bool


def compare_rotations(name, q_a, cov_a, q_b, cov_b, *, alpha=0.01):
    """:class:`Difference` of two independent estimates of one rotation (V axes)."""
    from scipy.special import chdtrc  # χ² survival function, as scipy.stats.chi2.sf (not imported)

    delta = rotvec_from_quat(compose(np.asarray(q_b, float), conj(np.asarray(q_a, float))))
    cov = np.asarray(cov_a, float) + np.asarray(cov_b, float)
    chi2 = float(delta @ np.linalg.solve(cov, delta))
    p = float(chdtrc(3, chi2))
    return Difference(
        name=name, delta=delta, cov=0.5 * (cov + cov.T), chi2=chi2, p_value=p, significant=p < alpha
    )


def common_frame_alignment(q_VT, cov_joint, q_TB_nominal, select):
    """q_VA' for A' = chordal mean of the selected heads' body frames, and its covariance (V axes).

    Parameters
    ----------
    q_VT : array_like, shape (H, 4)
        ``q_{V T_p}`` of the heads of one calibration.
    cov_joint : array_like, shape (3H, 3H)
        Their joint covariance [rad², V axes].
    q_TB_nominal : array_like, shape (H, 4)
        Nominal mounts of the same heads.
    select : sequence of int
        Positions (into the arrays above) of the heads that define A'.
    """
    q_VT = np.asarray(q_VT, float)
    sel = list(select)
    if len(sel) < 1:
        raise InputError("a common cluster frame needs at least one head used by both calibrations")
    q_BV = canonical(compose(conj(np.asarray(q_TB_nominal, float)[sel]), conj(q_VT[sel])))
    # chordal mean about the first: sign-align, sum, normalise
    q_BV = q_BV * np.sign(q_BV @ q_BV[0])[:, None]
    m = q_BV.sum(axis=0)
    q_VA = canonical(conj(m / np.linalg.norm(m)))
    H = q_VT.shape[0]
    J = np.zeros((3, 3 * H))
    for p in sel:
        J[:, 3 * p : 3 * p + 3] = np.eye(3) / len(sel)
    cov = J @ np.asarray(cov_joint, float) @ J.T
    return q_VA, 0.5 * (cov + cov.T)
