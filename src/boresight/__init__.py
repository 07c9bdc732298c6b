"""boresight: in-flight alignment calibration of a space telescope against a star-tracker cluster.

The method is Somov & Butyrin, "In-flight Alignment Calibration of a Space Telescope with a Star
Tracker Cluster" ([SB], see ``docs/references.md``). Subpackages, in import order:
``attitude`` (quaternions, MRPs, kinematics, Wahba solvers), ``smoothing`` (least squares,
Savitzky-Golay, vector splines, the attitude smoother); the sky, frames, instruments, simulation
and calibration layers follow.

The jobs (``boresight.jobs``) are the Python API, one function per command on run directories, and
on arrays for the calibration and the reconstruction: ``boresight.jobs.calibrate.calibrate`` and
``boresight.jobs.reconstruct.reconstruct`` on the inputs of ``boresight.jobs.inputs``, with immutable
results (``docs/api.md``).

Importing ``boresight`` is cheap: subpackages load on first use.
"""

import importlib

__version__ = "0.1.0.dev0"
__all__ = ["__version__", "attitude", "constants", "errors", "smoothing"]


def __getattr__(name):
    if name in {"attitude", "constants", "errors", "smoothing"}:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'boresight' has no attribute {name!r}")
