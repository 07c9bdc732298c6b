"""The few exception and warning classes that boresight raises.

Every error message says what was expected, what came, where (file/line, record index or time
tag) and, where possible, what to do about it (``../docs/conventions.md``, RELIABILITY).

Exceptions
----------
BoresightError
    Base class of everything the package raises on purpose.
InputError
    Bad input values or shapes (NaN quaternion, zero norm, negative weight, even SG window ...).
    Also a ``ValueError`` so that generic callers can catch it as one.
DataRangeError
    A query outside the data, or inside a gap, without an explicit extrapolation bound.

Warnings
--------
BoresightWarning
    Base class of the package's warnings.
ConvergenceWarning
    An iteration hit its cap; the result comes from the fall-back method (residual in the text).
DataRepairWarning
    Input was repaired within tolerance (renormalized quaternion, projected DCM); counts in text.
GeometryWarning
    The geometry is poorly conditioned (e.g. roll about a small field's axis far worse than tilt).
"""

__all__ = [
    "BoresightError",
    "BoresightWarning",
    "ConvergenceWarning",
    "DataRangeError",
    "DataRepairWarning",
    "GeometryWarning",
    "InputError",
]


class BoresightError(Exception):
    """Base class of the exceptions that boresight raises on purpose."""


class InputError(BoresightError, ValueError):
    """Input values or shapes that the computation cannot accept; the message names the fix."""


class DataRangeError(InputError):
    """A query time outside the data or inside a gap, with no explicit extrapolation bound."""


class BoresightWarning(UserWarning):
    """Base class of boresight's warnings."""


class ConvergenceWarning(BoresightWarning):
    """An iteration did not converge within its cap; a fall-back result was used."""


class DataRepairWarning(BoresightWarning):
    """Input was repaired within a documented tolerance (and counted)."""


class GeometryWarning(BoresightWarning):
    """Poorly conditioned geometry: some axis is far less observable than the others."""
