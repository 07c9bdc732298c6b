"""The estimators of the calibration pipeline ([SB] Sec. 5-7).

Stage 2, the cluster attitude q_AI(t) ([SB] Sec. 6), is :mod:`.cluster_attitude`: resampling of the
heads onto common times, the full 3x3-weighted fusion of any ≥ 2 valid heads, the paper's limited
two-boresight QUEST case, and the calibration of the per-head mounts relative to the virtual
cluster frame A. Conventions: ``docs/conventions.md``.
"""

from .cluster_attitude import (
    ClusterAttitude,
    MountEstimate,
    ResampledHead,
    boresight_from_quat,
    estimate_mounts,
    estimate_mounts_gridded,
    fuse_boresights,
    fuse_heads,
    invalid_intervals,
    resample_head,
    resample_heads,
)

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
