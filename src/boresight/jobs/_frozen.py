"""Deep freezing of the jobs' results: read-only arrays, read-only dicts and lists, frozen dataclasses.

Every result a job returns is a frozen dataclass whose ``__post_init__`` calls :func:`freeze_fields`:
arrays become read-only copies (``flags.writeable`` False), dicts and lists become
:class:`FrozenDict` / :class:`FrozenList` (still ``dict`` / ``list`` for ``json``, ``==`` and
``isinstance``, but any write raises ``TypeError``), and nested dataclasses are copied with their
fields frozen the same way. Nothing handed in is changed: whatever must change is copied.
"""

import copy
import dataclasses

import numpy as np

__all__ = ["FrozenDict", "FrozenList", "freeze", "freeze_fields"]


def _read_only(self, *args, **kwargs):
    raise TypeError(f"{type(self).__name__} is read-only (a job's result): copy it first, e.g. dict(x)")


class FrozenDict(dict):
    """A ``dict`` that refuses every write (``TypeError``); ``dict(d)`` gives a writable copy."""

    __slots__ = ()
    __setitem__ = __delitem__ = __ior__ = _read_only
    clear = pop = popitem = setdefault = update = _read_only

    def __reduce__(self):
        return (type(self), (dict(self),))

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


class FrozenList(list):
    """A ``list`` that refuses every write (``TypeError``); ``list(x)`` gives a writable copy."""

    __slots__ = ()
    __setitem__ = __delitem__ = __iadd__ = __imul__ = _read_only
    append = extend = insert = pop = remove = clear = sort = reverse = _read_only

    def __reduce__(self):
        return (type(self), (list(self),))

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


def _frozen_array(a):
    if not a.flags.writeable and a.base is None:
        return a  # already a read-only array owning its data
    out = np.array(a, copy=True)
    out.flags.writeable = False
    return out


def freeze(value):
    """``value`` with every array, dict, list and dataclass in it made read-only (module docstring).

    Arrays are copied (unless already read-only and owning their data), so the caller's are untouched;
    a nested dataclass is shallow-copied and its fields frozen; other objects are returned as they are.
    """
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            out = np.empty(value.shape, dtype=object)
            for k, v in enumerate(value.flat):
                out.flat[k] = freeze(v)
            out.flags.writeable = False
            return out
        return _frozen_array(value)
    if isinstance(value, FrozenDict | FrozenList):
        return value
    if isinstance(value, dict):
        return FrozenDict({k: freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return FrozenList(freeze(v) for v in value)
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        return tuple(freeze(v) for v in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = copy.copy(value)
        for f in dataclasses.fields(value):
            if f.init and hasattr(value, f.name):  # init=False fields are caches: left as they are
                object.__setattr__(out, f.name, freeze(getattr(value, f.name)))
        return out
    return value


def freeze_fields(obj):
    """Freeze every field of the (frozen) dataclass ``obj`` in place: call from ``__post_init__``."""
    for f in dataclasses.fields(obj):
        if f.init:
            object.__setattr__(obj, f.name, freeze(getattr(obj, f.name)))
