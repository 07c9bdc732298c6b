"""Smoothing and interpolation of measured series ([SB] Sec. 3-4).

Polynomial least squares (Eq. (1), solved stably), Savitzky-Golay filters (uniform and
time-aware), cubic vector splines over gap-split segments, and the attitude smoother that chains
them on MRPs relative to piecewise reference attitudes. Imports only numpy, scipy and
:mod:`boresight.attitude`; no I/O, time scales or plotting.
"""

from .attitude_smoother import AttitudeSmoother, SmootherAccounting, SmootherPiece
from .polyfit import Polynomial, polyfit, polyfit_normal_equations
from .savgol import check_savgol_args, savgol_time, savgol_uniform
from .segments import check_times, locate, segment_slices
from .spline import VectorSpline

__all__ = [
    "AttitudeSmoother",
    "Polynomial",
    "SmootherAccounting",
    "SmootherPiece",
    "VectorSpline",
    "check_savgol_args",
    "check_times",
    "locate",
    "polyfit",
    "polyfit_normal_equations",
    "savgol_time",
    "savgol_uniform",
    "segment_slices",
]
