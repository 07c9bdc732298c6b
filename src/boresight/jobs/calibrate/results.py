"""The frozen results of the calibration job: estimates, the stage results, the outcome.

:class:`RotationEstimate` is one estimated rotation with its covariance and bound;
:class:`ClusterStage` and :class:`AlignmentStage` are what the stages of :mod:`.stages` return;
:class:`StageResults` is what :func:`~.pipeline.run_stages` chains them into; :class:`CalibrationOutcome`
is what :func:`~.pipeline.calibrate` / :func:`~.pipeline.calibrate_run` estimated, accounted and wrote.
:class:`RotationEstimate` and :class:`CalibrationOutcome` are immutable all the way down: their arrays
are read-only copies, their dicts and lists refuse writes (:mod:`boresight.jobs._frozen`).
"""

import dataclasses

import numpy as np

from ...calibration.alignment import HeadRotations
from ...calibration.attitude_errors import ClusterAttitudeModel
from ...calibration.cluster_attitude import ClusterAttitude
from ...calibration.cluster_systematics import ClusterSystematics
from ...calibration.mounts import MountEstimate
from ...calibration.star_results import StarIdResult
from ...calibration.transits import MatchedTransits
from ...calibration.windows import WindowAttitudes
from ...constants import ARCSEC
from ...instruments.telescope import TelescopeGeometry
from ...io.run_reader import RunData
from .._frozen import freeze_fields
from .config import CalibrationConfig

__all__ = ["AlignmentStage", "CalibrationOutcome", "ClusterStage", "RotationEstimate", "StageResults"]


@dataclasses.dataclass(frozen=True)
class RotationEstimate:
    """One estimated fixed rotation ``q_XY`` with its covariance and bound (rad², X axes).

    ``cov`` / ``crlb`` are of ``δθ = rotvec(compose(q_true, conj(q_est)))`` (``docs/conventions.md``);
    ``crlb`` is None where no bound is computed.
    """

    name: str
    frame: str
    relative_to: str
    q: np.ndarray
    cov: np.ndarray
    crlb: np.ndarray | None
    q_nominal: np.ndarray
    axes: tuple = ("x1", "x2", "x3")

    def __post_init__(self):
        freeze_fields(self)

    @property
    def sigma_arcsec(self):
        return np.sqrt(np.diag(self.cov)) / ARCSEC


@dataclasses.dataclass(frozen=True)
class ClusterStage:
    """Stage 2 (:func:`~.stages.stage_cluster`): heads used and excluded, mounts, fusion, smoothed model."""

    t: np.ndarray
    used: tuple
    excluded: tuple
    mounts: MountEstimate
    fused: ClusterAttitude
    limited: ClusterAttitude
    model: ClusterAttitudeModel
    model_limited: ClusterAttitudeModel | None
    systematics: ClusterSystematics
    sigma_axes: np.ndarray
    summary: dict
    accounting: dict
    warnings: tuple = ()
    gaps: dict = dataclasses.field(default_factory=dict)
    """Tracker gaps per head and of the fused attitude (``cluster_model.tracker_gaps``)."""


@dataclasses.dataclass(frozen=True)
class AlignmentStage:
    """Stages 4-5 (:func:`~.stages.stage_alignment`): windows, the alignment estimates, q_VT_p."""

    estimates: dict
    head_rotations: HeadRotations
    drift_info: dict
    windows: WindowAttitudes
    q_VI_smoothed: np.ndarray
    windows_info: dict
    sensitivity: dict
    windows_time_s: float
    warnings: tuple = ()


@dataclasses.dataclass(frozen=True)
class CalibrationOutcome:
    """Everything :func:`calibrate_run` estimated, accounted and wrote.

    Attributes
    ----------
    q_VA : RotationEstimate
        The reported alignment (``[alignment] report``: the direct GLS solve by default).
    q_VA_direct, q_VA_windows : RotationEstimate
        Direct solve over all transits (positions and column drifts); the paper's window route
        (honest covariance ``T Σ Tᵀ``).
    q_VA_positions_only : RotationEstimate
        The direct solve without the drifts (the lever arm of the field alone).
    q_VA_limited : RotationEstimate or None
        The direct solve on the paper's limited cluster attitude (two boresights, [SB] Sec. 6).
    drift : dict
        What the column drifts added to the roll about the line of sight, and the fit diagnostic.
    q_SA : RotationEstimate
        S as declared by the instrument's q_VS (the star data observe V and A, not S).
    q_TA : tuple of RotationEstimate
        Per used head.
    q_VT : HeadRotations
        The gauge-free V relative to each used head, with the joint covariance.
    heads_used, heads_excluded : tuple
        Head indices; ``heads_excluded`` as ``(index, reason)``.
    accounting : dict
        ``{stream: {"in", "used", "rejected"}}`` of every stream.
    star_id : dict
        Counts per reason, consensus support, rejections listed.
    windows : dict
        Moving-window summary.
    cluster : dict
        Fusion summary (full weights vs the limited case).
    warnings : tuple of str
    truth : dict or None
        The comparison with ``truth.json`` (only when a truth file was given).
    paths : tuple of str
        Files written.
    timings_s : dict
        Wall time per stage [s] (not written to result.json: it would break byte reproducibility).
    sensitivity : dict
        Effects that the data cannot resolve, reported instead: ``tracker_time_tag_offset`` (the q_VA
        shift per 10 ms of tracker time-tag offset, whether δt is observable, its estimate and σ;
        :func:`~boresight.calibration.time_tags.time_tag_sensitivity`).
    """

    run_dir: str
    report_dir: str
    q_VA: RotationEstimate
    q_VA_direct: RotationEstimate
    q_VA_windows: RotationEstimate
    q_VA_positions_only: RotationEstimate
    q_VA_limited: RotationEstimate | None
    drift: dict
    q_SA: RotationEstimate
    q_TA: tuple
    q_VT: HeadRotations
    heads_used: tuple
    heads_excluded: tuple
    accounting: dict
    star_id: dict
    windows: dict
    cluster: dict
    warnings: tuple
    truth: dict | None
    paths: tuple
    timings_s: dict
    sensitivity: dict
    gaps: dict = dataclasses.field(default_factory=dict)
    """The tracker gaps of result.json (per head and of the fused cluster attitude)."""

    def __post_init__(self):
        freeze_fields(self)


@dataclasses.dataclass(frozen=True)
class StageResults:
    """Intermediate results of :func:`run_stages` (for the report, tests and benchmarks)."""

    run: RunData
    config: CalibrationConfig
    geometry: TelescopeGeometry
    cluster: ClusterStage
    star_id: StarIdResult
    transits: MatchedTransits
    matched_rows: np.ndarray
    windows: WindowAttitudes
    q_VI_smoothed: np.ndarray
    estimates: dict
    head_rotations: HeadRotations
    drift_info: dict
    windows_info: dict
    q_TA: tuple
    warnings: tuple
    timings_s: dict
    sensitivity: dict
    earth_orientation: dict | None = None  # result.json's record; set by calibrate_run
