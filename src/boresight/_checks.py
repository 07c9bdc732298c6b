"""Shared argument checks: shapes, dtype upcast and finiteness, with messages that locate the fault;
the one way every reader opens an input file (:func:`read_input_bytes`)."""

import os
import pathlib
import stat

import numpy as np

from .errors import InputError, ParseError

__all__ = [
    "as_float64",
    "check_finite",
    "check_input_file",
    "describe_index",
    "path_kind",
    "read_input_bytes",
]

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def path_kind(path):
    """What ``path`` is: ``"a regular file"``, ``"a directory"``, ``"a FIFO (named pipe)"``, ...,
    ``"missing"`` (symbolic links followed; a dangling link is missing)."""
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return "missing"
    except OSError as exc:
        return f"not accessible ({exc.strerror or exc})"
    if stat.S_ISREG(mode):
        return "a regular file"
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"  # pragma: no cover


def check_input_file(path, max_bytes):
    """The size [bytes] of ``path``; ParseError unless it is a regular file of at most ``max_bytes``
    (it may raise OSError).

    A missing path, a directory, a FIFO, a device or a socket is one :class:`ParseError` that says
    which it is (a FIFO is never opened: reading it could block for ever).
    """
    kind = path_kind(path)
    if kind != "a regular file":
        what = "no such file" if kind == "missing" else f"it is {kind}, not a regular file"
        raise ParseError(f"cannot read file: {what}", path=path)
    size = pathlib.Path(path).stat().st_size
    if size > max_bytes:
        raise ParseError(
            f"file of {size} bytes is larger than the reader's cap of {max_bytes} bytes "
            "(split the file, or it is not the expected file)",
            path=path,
        )
    return size


def read_input_bytes(path, max_bytes):
    """The bytes of the input file ``path``, at most ``max_bytes`` (docs/reliability.md §23, §29).

    A missing path, a directory, a FIFO, a device or a socket is one :class:`ParseError` that says
    which it is (a FIFO is never opened: reading it could block for ever); so is a file larger than
    ``max_bytes`` or one that cannot be read (the operating system's reason).
    """
    path = pathlib.Path(path)
    try:
        check_input_file(path, max_bytes)
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ParseError(f"cannot read file: {exc.strerror or exc}", path=path) from None
    if len(data) > max_bytes:  # grew while read
        raise ParseError(f"file is larger than the reader's cap of {max_bytes} bytes", path=path)
    return data


def as_float64(x, name, trailing=None):
    """Return ``x`` as a float64 array, checking its trailing shape.

    Parameters
    ----------
    x : array_like
        Input; float32 and integer inputs are upcast (docs/reliability.md §22).
    name : str
        The argument name used in messages.
    trailing : tuple of int, optional
        Required trailing dimensions, e.g. ``(4,)`` for quaternions or ``(3, 3)`` for DCMs.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"expected {name} to be a numeric array, got {type(x).__name__}: {exc}") from None
    if trailing is not None:
        k = len(trailing)
        if arr.ndim < k or arr.shape[arr.ndim - k :] != tuple(trailing):
            want = "(..., " + ", ".join(str(d) for d in trailing) + ")"
            raise InputError(f"expected {name} of shape {want}, got {arr.shape}")
    return arr


def describe_index(flat_index, shape, t=None):
    """Human-readable location of a record: its index and, when given, its time tag."""
    idx = np.unravel_index(int(flat_index), shape) if shape else ()
    where = f"index {tuple(int(i) for i in idx)}" if len(idx) != 1 else f"row {int(idx[0])}"
    if t is not None:
        t_arr = np.broadcast_to(np.asarray(t, dtype=np.float64), shape) if shape else np.asarray(t)
        where += f" (t = {float(t_arr[idx]):.6f} s)"
    return where


def check_finite(arr, name, t=None, components=1):
    """Raise InputError naming the first record of ``arr`` with a NaN or infinite component.

    ``components`` is the number of trailing axes that make up one record (1 for vectors and
    quaternions, 2 for matrices); ``t`` optionally gives the record time tags for the message.
    """
    bad = ~np.isfinite(arr)
    if not bad.any():
        return
    rec_shape = arr.shape[: arr.ndim - components]
    rec_bad = bad.reshape(*rec_shape, -1).any(axis=-1) if components else bad
    first = int(np.flatnonzero(rec_bad)[0]) if rec_shape else 0
    n_bad = int(rec_bad.sum())
    where = describe_index(first, rec_shape, t) if rec_shape else "the single record"
    value = arr.reshape(*rec_shape, -1)[np.unravel_index(first, rec_shape)] if rec_shape else arr
    raise InputError(
        f"{name} has non-finite components at {where}: {np.array2string(np.asarray(value))}"
        f" ({n_bad} bad record(s) in all); remove or flag those records before calling"
    )
