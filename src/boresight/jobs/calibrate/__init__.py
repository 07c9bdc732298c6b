"""``boresight calibrate``: the ACAC calibration job, on arrays or on a run directory.

:func:`calibrate` takes the inputs in memory (:mod:`boresight.jobs.inputs`, ``docs/api.md``);
:func:`calibrate_run` reads the run (:func:`~boresight.jobs.inputs.load_run`), runs the same stages
(:mod:`.stages`, chained by :func:`run_stages`) and writes the report directory (:mod:`.report`); the
settings are :class:`CalibrationConfig` (:mod:`.config`), the results the frozen dataclasses of
:mod:`.results` (immutable: read-only arrays and dicts); :mod:`.truth` compares them with the
``truth.json`` of a simulated run.
"""

from .config import CalibrationConfig, read_config
from .pipeline import STAGES, calibrate, calibrate_run, calibration_stages, run_stages
from .results import AlignmentStage, CalibrationOutcome, ClusterStage, RotationEstimate, StageResults

__all__ = [
    "STAGES",
    "AlignmentStage",
    "CalibrationConfig",
    "CalibrationOutcome",
    "ClusterStage",
    "RotationEstimate",
    "StageResults",
    "calibrate",
    "calibrate_run",
    "calibration_stages",
    "read_config",
    "run_stages",
]
