"""The telemetry mapping file (``telemetry.toml``): how a run's flight telemetry differs from the
run-directory formats of ``docs/formats.md``.

A mapping file names, for each telemetry stream it changes, the file(s) to read, the column names
that differ, the quaternion convention and the time form, scale and epoch; every value is converted
on read into the documented conventions (:mod:`boresight.io.mapped_csv`) and counted. A stream the
file does not name is read in its run-directory format. The keys are documented in
``docs/flight-data.md`` ("The mapping file"); any other key is an error naming it.

Layout::

    format = "boresight-telemetry-map"
    format_version = 1
    time = "iso"              # defaults of both streams: "iso" or "seconds"
    time_scale = "GPS"        # UTC, TAI, TT, GPS (GPS = TAI - 19 s) or TDB
    epoch = "..."             # for time = "seconds": the origin of the file's seconds, in time_scale

    [star_trackers]
    file = "st.csv"           # one file for all heads, or
    files = { ST1 = "star_tracker_ST1.csv", ST2 = "star_tracker_ST2.csv" }   # one per head
    quaternion_order = "scalar-last"          # of the four quaternion columns as listed
    quaternion_maps = "inertial-to-head"      # or "head-to-inertial"
    [star_trackers.columns]
    t_s = "time_gps"
    tracker = "head"
    quaternion = ["qx", "qy", "qz", "qw"]
    valid = "ok"
    flags = "status"

    [telescope_stars]
    file = "tdi.csv"
    mag_band = "Gaia G"
    [telescope_stars.columns]
    t_s = "time_gps"
    column_px = "col"
"""

import pathlib
import tomllib
from dataclasses import dataclass
from types import MappingProxyType

from ..errors import InputError, ParseError
from ..frames.time import Epoch

__all__ = [
    "MAP_FILE",
    "MAP_FORMAT",
    "MAP_TIME_SCALES",
    "StreamMap",
    "TelemetryMap",
    "file_epoch",
    "read_telemetry_map",
]

MAP_FILE = "telemetry.toml"
"""The mapping file's name in a run directory (read when present)."""
MAP_FORMAT = "boresight-telemetry-map"
MAP_TIME_SCALES = ("UTC", "TAI", "TT", "GPS", "TDB")
"""Time scales of a mapped file (GPS = TAI − 19 s, a uniform scale like TAI)."""
GPS_MINUS_TAI_S = -19.0

_TIME_KEYS = ("time", "time_scale", "epoch")
_ST_COLUMNS = ("t_s", "tracker", "quaternion", "valid", "flags")
_TEL_COLUMNS = ("t_s", "chip", "column_px", "drift_px", "mag")
_ST_KEYS = (*_TIME_KEYS, "file", "files", "aem", "quaternion_order", "quaternion_maps", "columns")
_TEL_KEYS = (*_TIME_KEYS, "file", "mag_band", "columns")
_TOP_KEYS = ("format", "format_version", *_TIME_KEYS, "star_trackers", "telescope_stars")


@dataclass(frozen=True)
class StreamMap:
    """How one telemetry stream is given.

    Attributes
    ----------
    stream : str
        ``star_trackers`` or ``telescope_stars``.
    files : tuple of (str or None, pathlib.Path)
        ``(None, path)`` for one file of all heads (or the telescope), else ``(head, path)`` per head,
        ``head`` a head name or index as written in the mapping.
    columns : Mapping[str, str or tuple]
        The file's name of each canonical column (``quaternion``: the four names in file order).
    explicit : frozenset of str
        The canonical columns the mapping names (these must be in the file; the others may be absent
        where optional).
    time : str
        ``iso`` (ISO-8601 date-time strings) or ``seconds`` (SI seconds after ``epoch``).
    time_scale : str
        One of :data:`MAP_TIME_SCALES`.
    epoch : str or None
        Origin of the seconds (``time = "seconds"``), an ISO-8601 date-time in ``time_scale``;
        None: the run epoch.
    quaternion_order : str
        ``scalar-first`` or ``scalar-last`` (trackers).
    quaternion_maps : str
        ``inertial-to-head`` (v_T = C(q) v_I, the run-directory convention) or ``head-to-inertial``
        (v_I = C(q) v_T: q is q_IT and is conjugated on read).
    mag_band : str or None
        Magnitude band of the telescope's ``mag`` column.
    source : str
        The mapping file, for messages.
    aem : bool
        The files are CCSDS AEMs, one per head (trackers): they declare their own frames, time
        system and quaternion order, so no column, time or quaternion key applies.
    """

    stream: str
    files: tuple
    columns: MappingProxyType
    explicit: frozenset
    time: str
    time_scale: str
    epoch: str | None
    quaternion_order: str = "scalar-first"
    quaternion_maps: str = "inertial-to-head"
    mag_band: str | None = None
    source: str = ""
    aem: bool = False

    @property
    def per_head(self):
        """True when the stream is one file per head."""
        return self.files[0][0] is not None

    def describe(self):
        """One line for the run metadata: what is converted."""
        parts = [f"time {self.time} {self.time_scale}" + (f" from {self.epoch}" if self.epoch else "")]
        if self.aem:
            return "one CCSDS AEM per head"
        if self.stream == "star_trackers":
            parts.append(f"quaternion {self.quaternion_order}, {self.quaternion_maps}")
            parts.append("one file per head" if self.per_head else "one file")
        return "; ".join(parts)


@dataclass(frozen=True)
class TelemetryMap:
    """A read mapping file: the :class:`StreamMap` of each stream it names (None: run-directory format)."""

    path: str
    star_trackers: StreamMap | None
    telescope_stars: StreamMap | None


def _err(path, key, problem):
    return ParseError(problem, path=path, field=key)


def _choice(path, table, key, allowed, default, where):
    value = table.get(key, default)
    if value not in allowed:
        shown = " | ".join(repr(a) for a in allowed)
        raise _err(path, f"{where}{key}", f"expected {shown}, got {value!r}")
    return value


def _string(path, table, key, where, default=None):
    value = table.get(key, default)
    if value is not None and (not isinstance(value, str) or not value.strip()):
        raise _err(path, f"{where}{key}", f"expected a non-empty string, got {value!r}")
    return value


def _unknown(path, table, known, where):
    for key in table:
        if key not in known:
            raise _err(path, f"{where}{key}", f"unknown key (known: {', '.join(known)})")


def _stream(path, run_dir, name, table, defaults):
    where = f"{name}."
    if not isinstance(table, dict):
        raise _err(path, name, f"expected a table [{name}], got {type(table).__name__}")
    known = _ST_KEYS if name == "star_trackers" else _TEL_KEYS
    _unknown(path, table, known, where)
    time, scale, epoch = _stream_time(path, table, defaults, where)
    files, aem = _stream_files(path, run_dir, name, table, where)
    cols = table.get("columns", {})
    columns = _stream_columns(path, name, cols, where)
    if name == "star_trackers" and files[0][0] is not None and "tracker" in cols:
        raise _err(path, f"{where}columns.tracker", "one file per head has no head column: remove the key")
    return StreamMap(
        stream=name,
        files=files,
        columns=MappingProxyType(columns),
        explicit=frozenset(cols),
        time=time,
        time_scale=scale,
        epoch=epoch,
        source=str(path),
        aem=aem,
        **_stream_options(path, name, table, where),
    )


def _stream_time(path, table, defaults, where):
    """The time form, time scale and epoch of a stream (its own keys over the mapping's defaults)."""
    tdef = {**defaults, **{k: table[k] for k in _TIME_KEYS if k in table}}
    time = _choice(path, tdef, "time", ("iso", "seconds"), "seconds", where)
    if tdef.get("time_scale") == "UT1":  # a scale of the Earth's rotation, not of any on-board clock
        why = "UT1 is the Earth's rotation, not a clock that tags telemetry"
        raise _err(path, f"{where}time_scale", f"{why}: give the clock's scale (UTC, TAI, TT, GPS or TDB)")
    scale = _choice(path, tdef, "time_scale", MAP_TIME_SCALES, "UTC", where)
    epoch = _string(path, tdef, "epoch", where)
    if time == "iso" and epoch is not None:
        raise _err(path, f"{where}epoch", "an epoch is for time = 'seconds'; ISO-8601 times carry their date")
    if epoch is not None:
        try:
            file_epoch(epoch, scale)
        except InputError as exc:
            raise _err(path, f"{where}epoch", f"invalid epoch in {scale}: {exc}") from None
    return time, scale, epoch


def _stream_files(path, run_dir, name, table, where):
    """The (head, path) files of a stream (head None: one file of all heads), and whether they are AEMs."""
    given = [k for k in ("file", "files", "aem") if k in table]
    if len(given) > 1:
        raise _err(
            path,
            name,
            f"give one of 'file' (one file of all heads), 'files' (one CSV per head) and 'aem' "
            f"(one CCSDS AEM per head), got {given}",
        )
    aem = "aem" in table
    if aem:
        for key in ("columns", "quaternion_order", "quaternion_maps", *_TIME_KEYS):
            if key in table:
                raise _err(
                    path, f"{where}{key}", "does not apply to an AEM (it declares its frames and time)"
                )
    if "files" in table or aem:
        key = "aem" if aem else "files"
        files = table[key]
        if not isinstance(files, dict) or not files:
            raise _err(path, f"{where}files", 'expected a table head = "file" (head name or index)')
        out = []
        for head, f in files.items():
            if not isinstance(f, str) or not f:
                raise _err(path, f"{where}files.{head}", f"expected a file name, got {f!r}")
            out.append((str(head), run_dir / f))
        return tuple(out), aem
    f = _string(path, table, "file", where, default=f"{name}.csv")
    return ((None, run_dir / f),), aem


def _stream_columns(path, name, cols, where):
    """The file column names of each canonical column (the quaternion: a tuple of four) from ``cols``."""
    if not isinstance(cols, dict):
        raise _err(path, f"{where}columns", 'expected a table [.columns] of canonical = "file name"')
    canon = _ST_COLUMNS if name == "star_trackers" else _TEL_COLUMNS
    _unknown(path, cols, canon, f"{where}columns.")
    columns = {}
    for c in canon:
        if c == "quaternion":
            q = cols.get(c, ["q0", "q1", "q2", "q3"])
            if not (isinstance(q, list) and len(q) == 4 and all(isinstance(x, str) and x for x in q)):
                raise _err(path, f"{where}columns.quaternion", f"expected four column names, got {q!r}")
            if len(set(q)) != 4:
                raise _err(path, f"{where}columns.quaternion", f"column names repeated: {q!r}")
            columns[c] = tuple(q)
        else:
            columns[c] = _string(path, cols, c, f"{where}columns.", default=c)
    names = [n for c in canon for n in (columns[c] if c == "quaternion" else (columns[c],))]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise _err(path, f"{where}columns", f"one file column for two canonical columns: {dup}")
    return columns


def _stream_options(path, name, table, where):
    """The stream's own options: the quaternion convention of star trackers, the telescope's mag_band."""
    if name != "star_trackers":
        return {"mag_band": _string(path, table, "mag_band", where)}
    return {
        "quaternion_order": _choice(
            path, table, "quaternion_order", ("scalar-first", "scalar-last"), "scalar-first", where
        ),
        "quaternion_maps": _choice(
            path,
            table,
            "quaternion_maps",
            ("inertial-to-head", "head-to-inertial"),
            "inertial-to-head",
            where,
        ),
    }


def file_epoch(text, scale):
    """The :class:`~boresight.frames.time.Epoch` of ``text`` in ``scale`` (GPS: as TAI, plus 19 s)."""
    if scale == "GPS":
        return Epoch.from_iso(text, "TAI") - GPS_MINUS_TAI_S
    return Epoch.from_iso(text, scale)


def read_telemetry_map(path, run_dir):
    """Read and check a mapping file; file names in it are relative to ``run_dir``.

    Parameters
    ----------
    path : path-like
        The mapping TOML (e.g. ``RUN_DIR/telemetry.toml``).
    run_dir : path-like
        The run directory the mapped files are in.

    Returns
    -------
    TelemetryMap

    Raises
    ------
    ParseError
        Unreadable TOML, an unknown key or a value out of its choices, naming the key.
    """
    path = pathlib.Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParseError(f"cannot read the telemetry mapping: {exc.strerror or exc}", path=path) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParseError(f"not a TOML file: {exc}", path=path) from None
    _unknown(path, data, _TOP_KEYS, "")
    if data.get("format") != MAP_FORMAT:
        raise _err(path, "format", f"expected format = {MAP_FORMAT!r}, got {data.get('format')!r}")
    if data.get("format_version") != 1:
        raise _err(path, "format_version", f"expected format_version = 1, got {data.get('format_version')!r}")
    defaults = {k: data[k] for k in _TIME_KEYS if k in data}
    run_dir = pathlib.Path(run_dir)
    streams = {
        s: _stream(path, run_dir, s, data[s], defaults) if s in data else None
        for s in ("star_trackers", "telescope_stars")
    }
    return TelemetryMap(str(path), streams["star_trackers"], streams["telescope_stars"])
