"""Atomic file output (RELIABILITY 25): a temporary file beside the target, then a rename."""

import os
import pathlib
import tempfile

__all__ = ["write_text_atomic"]


def write_text_atomic(path, text, *, encoding="utf-8"):
    """Write ``text`` to ``path`` so that readers see either the old file or the whole new one.

    The parent directory is created if needed. On any failure the temporary file is removed and the
    target is left as it was. Returns the path as a ``pathlib.Path``.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding=encoding, newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise
    return path
