"""The estimators of the calibration pipeline ([SB] Sec. 5-7).

Stage 2, the cluster attitude q_AI(t) ([SB] Sec. 6): :mod:`.head_samples` brings the heads onto
common times; :mod:`.cluster_attitude` fuses any ≥ 2 valid heads with full 3x3 weights (and the
paper's limited two-boresight QUEST case); :mod:`.mounts` calibrates the per-head mounts relative
to the virtual cluster frame A. Conventions: ``docs/conventions.md``.
"""

from .cluster_attitude import ClusterAttitude, boresight_from_quat, fuse_boresights, fuse_heads
from .head_samples import ResampledHead, invalid_intervals, resample_head, resample_heads
from .mounts import MountEstimate, estimate_mounts, estimate_mounts_gridded

__all__ = [
    "ClusterAttitude",
    "MountEstimate",
    "ResampledHead",
    "boresight_from_quat",
    "estimate_mounts",
    "estimate_mounts_gridded",
    "fuse_boresights",
    "fuse_heads",
    "invalid_intervals",
    "resample_head",
    "resample_heads",
]
