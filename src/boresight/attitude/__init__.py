"""Pure attitude math: quaternions, MRPs, kinematics, Wahba solvers and error angles ([SB] Sec. 3-5).

No I/O, no time scales, no plotting. Conventions: ``docs/conventions.md``.
"""

from .error_angles import TiltTwist, TiltTwistSigma, tilt_and_twist, tilt_twist_sigma
from .kinematics import mrp_rate, omega_from_mrp_rate, omega_from_quat_rate, quat_rate
from .mrp import mrp_from_quat, mrp_relative, mrp_shadow, quat_from_mrp, quat_from_mrp_relative
from .quaternion import (
    canonical,
    compose,
    conj,
    dcm_from_quat,
    identity_quat,
    make_continuous,
    normalize,
    quat_angle,
    quat_from_dcm,
    quat_from_rotvec,
    quat_mul,
    relative_angle,
    rotate,
    rotvec_from_quat,
)
from .wahba import WahbaResult, q_method, quest, quest_ragged, svd_wahba

__all__ = [
    "TiltTwist",
    "TiltTwistSigma",
    "WahbaResult",
    "canonical",
    "compose",
    "conj",
    "dcm_from_quat",
    "identity_quat",
    "make_continuous",
    "mrp_from_quat",
    "mrp_rate",
    "mrp_relative",
    "mrp_shadow",
    "normalize",
    "omega_from_mrp_rate",
    "omega_from_quat_rate",
    "q_method",
    "quat_angle",
    "quat_from_dcm",
    "quat_from_mrp",
    "quat_from_mrp_relative",
    "quat_from_rotvec",
    "quat_mul",
    "quat_rate",
    "quest",
    "quest_ragged",
    "relative_angle",
    "rotate",
    "rotvec_from_quat",
    "svd_wahba",
    "tilt_and_twist",
    "tilt_twist_sigma",
]
