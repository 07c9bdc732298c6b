"""The orbit of a run directory: ``orbit.csv``, a CCSDS OEM, an SP3 file or a TLE, on the run's time axis.

:func:`read_run_orbit` looks for, in this order, ``orbit.csv`` (boresight orbit CSV), ``orbit.oem``
(CCSDS OEM, :func:`boresight.frames.oem.read_oem`), ``orbit.sp3`` (SP3-c/d,
:func:`boresight.io.sp3.read_sp3`) and ``orbit.tle`` (a two-line element set,
:class:`boresight.frames.orbit.TLEOrbit`), and returns an
:class:`~boresight.frames.ephemeris_table.EphemerisTable` whose ``t_s`` are seconds after the
**run's** epoch (that of ``instrument.toml``), whatever the file's own epoch and time scale:

* **Tables** (CSV, OEM, SP3) may start before and end after the run: the table is re-referenced to
  the run epoch (``t_s + (table epoch − run epoch)`` in elapsed SI seconds) and cut to the samples
  needed — those covering the run's span plus ``nodes`` samples on each side, so that every query in
  the span uses the same interpolation stencil as the whole file. A table that does not cover the
  span is refused, with the span it covers and the span needed in the message. The span needed is
  that of the telescope registrations (where calibrate evaluates the orbit) and of the tracker
  records (the span a polygon pass's ground points lie in); the tracker span may overrun the table by
  less than one of its steps (a head's time-tag offset puts its last records a few ms past a table
  that ends at the scan's end; the orbit is never evaluated at tracker times).
* **SP3**: the file's one satellite (a file of several is refused, naming them: keep the spacecraft's
  records); ITRS → GCRS with ``eop`` (an :class:`~boresight.frames.eop.EarthOrientation`) or zero EOP,
  as :mod:`boresight.io.sp3` states in ``metadata["eop"]``.
* **TLE**: ``orbit.tle`` holds the two lines, optionally after a name line (the "3LE" layout);
  ``#`` lines and blank lines are skipped. sgp4 (WGS72, TEME → GCRS) is tabulated every
  :data:`TLE_STEP_S` over the span needed (plus ``nodes`` steps each side): interpolation adds
  < 1e-6 m to sgp4's own km-level error. ``eop`` gives sgp4's UT1 − UTC at the run epoch (default 0).
  ``metadata["tle_age_days"]`` is the run epoch minus the TLE epoch.

``metadata`` gains ``orbit_source`` (``csv``, ``oem``, ``sp3``, ``tle``), ``epoch_shift_s`` (table
epoch − run epoch), ``samples_in_file`` (the records the reader kept) and ``samples_used`` (those after
the cut), ``covered_s`` (the file's span, run seconds) and ``needed_s``.

Record-level defects (docs/reliability.md §26): ``strict`` is passed to the table's reader; with
``strict=False`` a bad state vector is rejected, counted in ``rejected``, and the table is the file's
without it. A rejected record leaves a longer step, judged by the table's own rules as a missing record
is: the span check above (a rejected first or last record can leave the run uncovered), and for an
SP3 table (``max_gap_s`` = 1.5 epoch intervals) the gap check: a gap with telescope registrations
inside it is refused. The orbit CSV and the OEM are read without a gap limit, as before: their
Hermite stencil spans a missing or rejected record.
"""

import pathlib

import numpy as np

from ..errors import DataRangeError, InputError, ParseError
from ..frames.ephemeris_table import EphemerisTable

__all__ = ["ORBIT_FILES", "TLE_STEP_S", "read_run_orbit", "read_tle_file"]

ORBIT_FILES = ("orbit.csv", "orbit.oem", "orbit.sp3", "orbit.tle")
"""The orbit files of a run directory, in the order they are looked for."""
TLE_STEP_S = 10.0
"""Tabulation step of a TLE orbit [s]."""
_SAME_EPOCH_S = 1e-6


def read_tle_file(path):
    """The two lines of a TLE file (``(line1, line2)``; an optional name line before them).

    Raises
    ------
    ParseError
        Not exactly one TLE (a line 1 starting ``1 `` followed by a line 2 starting ``2 ``), naming
        the file and line.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParseError(f"cannot read the TLE file: {exc}", path=path) from None
    rows = [(k, ln.rstrip()) for k, ln in enumerate(text.splitlines(), start=1)]
    rows = [(k, ln) for k, ln in rows if ln.strip() and not ln.lstrip().startswith("#")]
    if rows and not rows[0][1].startswith("1 ") and len(rows) == 3:
        rows = rows[1:]  # name line of a 3LE
    if len(rows) != 2:
        raise ParseError(
            f"expected one TLE (a name line optional, then line 1 and line 2), got {len(rows)} lines",
            path=path,
            line=rows[0][0] if rows else None,
        )
    (k1, l1), (k2, l2) = rows
    if not l1.startswith("1 "):
        raise ParseError("TLE line 1 must start with '1 '", path=path, line=k1, text=l1)
    if not l2.startswith("2 "):
        raise ParseError("TLE line 2 must start with '2 '", path=path, line=k2, text=l2)
    return l1, l2


def _needed_span(tel_t_s, st_t_s):
    tel = np.asarray(tel_t_s, dtype=np.float64)
    st = np.asarray(st_t_s, dtype=np.float64)
    tel_span = (float(tel.min()), float(tel.max())) if tel.size else None
    st_span = (float(st.min()), float(st.max())) if st.size else None
    return tel_span, st_span


def _union(*spans):
    s = [x for x in spans if x is not None]
    return (min(a for a, _ in s), max(b for _, b in s)) if s else None


def _rereference(table, inst_epoch, path, kind, tel_span, st_span):
    """The table on the run's time axis, cut to the samples the run needs; refused if not covering."""
    shift = round(inst_epoch.seconds_until(table.epoch), 9)  # epochs are written to the nanosecond
    same = abs(shift) <= _SAME_EPOCH_S
    t = table.t_s if same else table.t_s + shift
    lo, hi = float(t[0]), float(t[-1])
    step = float(np.max(np.diff(t))) if t.size > 1 else 0.0
    needed = _union(tel_span, st_span)
    if needed is not None:
        tol = _SAME_EPOCH_S
        short = tel_span is not None and (tel_span[0] < lo - tol or tel_span[1] > hi + tol)
        if st_span is not None and (st_span[0] < lo - step or st_span[1] > hi + step):
            short = True
        if short:
            raise ParseError(
                f"the {kind} orbit covers t_s {lo:.3f} .. {hi:.3f} s after the run epoch "
                f"{inst_epoch.iso(3)} {inst_epoch.scale} ({table.epoch.iso(3)} {table.epoch.scale} + "
                f"{float(table.t_s[0]):.3f} .. {float(table.t_s[-1]):.3f} s), but the run needs "
                f"{needed[0]:.3f} .. {needed[1]:.3f} s: supply an orbit covering the whole run",
                path=path,
                field="epoch",
            )
    n_file = int(t.size)
    if needed is None:
        a, b = 0, n_file
    else:
        k = table.nodes
        a = max(0, int(np.searchsorted(t, needed[0], side="right")) - 1 - k)
        b = min(n_file, int(np.searchsorted(t, needed[1], side="left")) + 1 + k)
    meta = dict(table.metadata)
    meta.update(
        {
            "orbit_source": kind,
            "epoch_shift_s": 0.0 if same else float(shift),
            "samples_in_file": n_file,
            "samples_used": int(b - a),
            "covered_s": [lo, hi],
            "needed_s": None if needed is None else list(needed),
        }
    )
    if same and a == 0 and b == n_file:
        table.metadata = meta
        return table
    return EphemerisTable(
        inst_epoch,
        t[a:b],
        table.r_I[a:b],
        table.v_I[a:b],
        nodes=table.nodes,
        max_gap_s=table.max_gap_s,
        source=table.source,
        metadata=meta,
    )


def _tle_table(path, inst_epoch, tel_span, st_span, eop):
    from ..frames.ephemeris_table import tabulate
    from ..frames.orbit import TLEOrbit

    l1, l2 = read_tle_file(path)
    dut1 = 0.0 if eop is None else float(eop.at(inst_epoch, 0.0)[0])
    try:
        orbit = TLEOrbit(l1, l2, epoch=inst_epoch, dut1_s=dut1)
    except InputError as exc:  # a malformed TLE: name the file
        raise ParseError(str(exc), path=path) from None
    needed = _union(tel_span, st_span) or (0.0, 0.0)
    k0 = int(np.floor(needed[0] / TLE_STEP_S)) - 4
    k1 = int(np.ceil(needed[1] / TLE_STEP_S)) + 4
    t = np.arange(k0, k1 + 1, dtype=np.float64) * TLE_STEP_S
    try:
        table = tabulate(orbit, t)
    except DataRangeError as exc:
        raise ParseError(str(exc), path=path) from None
    table.source = str(path)
    table.metadata = {
        "tle_line1": l1,
        "tle_line2": l2,
        "tle_epoch": orbit.tle_epoch.iso(6),
        "tle_age_days": orbit.tle_epoch.seconds_until(inst_epoch) / 86400.0,
        "dut1_s": dut1,
        "tabulation_step_s": TLE_STEP_S,
    }
    return table


def read_run_orbit(
    run_dir, inst_epoch, *, telescope_t_s=(), tracker_t_s=(), eop=None, strict=True, rejected=None
):
    """The run's orbit on its time axis (module docstring).

    Parameters
    ----------
    run_dir : path-like
    inst_epoch : Epoch
        The run's epoch (``instrument.toml``).
    telescope_t_s, tracker_t_s : array_like
        Record times [s after ``inst_epoch``] whose span the orbit must cover.
    eop : EarthOrientation, optional
        For an SP3 file's ITRS → GCRS rotation and a TLE's UT1 − UTC (default zero EOP).
    strict : bool
        Passed to the table's reader: a record-level defect of one state vector is a ParseError
        (default); with False that record is rejected and counted (docs/reliability.md §26). A TLE
        has no records to reject.
    rejected : dict, optional
        Filled with the reader's rejected records by reason (every reason of that reader listed):
        :data:`~boresight.frames._orbit_records.ORBIT_REJECTION_REASONS` for the CSV and the OEM,
        the SP3 reader's own reasons for an SP3 file, nothing for a TLE. The table's
        ``metadata["samples_in_file"]`` is then the number of records the reader kept.

    Returns
    -------
    (EphemerisTable, pathlib.Path)

    Raises
    ------
    ParseError
        No orbit file, a malformed one, an SP3 file of several satellites, an orbit that does not
        cover the run (with the spans), or one with a gap longer than its ``max_gap_s`` (an SP3 file's
        1.5 epoch intervals; a rejected record leaves such a gap like a missing one) with telescope
        registrations inside it.
    """
    from ..frames.oem import read_oem
    from ..frames.orbit_csv import read_orbit_csv
    from .sp3 import read_sp3_file, sp3_ephemeris

    run = pathlib.Path(run_dir)
    tel_span, st_span = _needed_span(telescope_t_s, tracker_t_s)
    for name in ORBIT_FILES:
        path = run / name
        if path.is_file():
            break
    else:
        raise ParseError(
            f"missing orbit file: expected one of {', '.join(ORBIT_FILES)}", path=run / "orbit.csv"
        )
    kind = path.suffix[1:]
    if kind == "tle":
        table = _tle_table(path, inst_epoch, tel_span, st_span, eop)
    elif kind == "sp3":
        sp3 = read_sp3_file(path)
        sats = sp3.satellites
        if len(sats) != 1:
            raise ParseError(
                f"orbit.sp3 must hold the spacecraft only, it has {len(sats)} satellites "
                f"({', '.join(sats[:10])}{' ...' if len(sats) > 10 else ''}): keep the spacecraft's records",
                path=path,
                line=3,
                field="satellite",
            )
        table = sp3_ephemeris(sp3, sats[0], eop=eop, strict=strict, rejected=rejected)
    elif kind == "oem":
        table = read_oem(path, strict=strict, rejected=rejected)
    else:
        table = read_orbit_csv(path, strict=strict, rejected=rejected)
    table = _rereference(table, inst_epoch, path, kind, tel_span, st_span)
    _check_gaps(table, telescope_t_s, path, kind)
    return table, path


def _check_gaps(table, telescope_t_s, path, kind):
    """Refuse a table whose gaps (steps above its ``max_gap_s``) hold telescope registrations.

    The table would refuse those queries later (a DataRangeError deep in the calibration); here the
    refusal names the file and the gap, as the span check does. A gap between registrations is
    harmless: the orbit is only evaluated at their times.
    """
    if table.max_gap_s is None or table.t_s.size < 2:
        return
    t = table.t_s
    gaps = np.flatnonzero(np.diff(t) > table.max_gap_s)
    tel = np.sort(np.asarray(telescope_t_s, dtype=np.float64))
    for g in gaps:
        a, b = float(t[g]), float(t[g + 1])
        k = int(np.searchsorted(tel, a, side="right"))
        if k < tel.size and tel[k] < b:
            raise ParseError(
                f"the {kind} orbit has a gap from t_s {a:.3f} to {b:.3f} s after the run epoch "
                f"({b - a:.3f} s, longer than its max_gap_s = {table.max_gap_s:g} s; records rejected: "
                f"{_rejected_of(table)}) with telescope registrations inside it, the first at t_s "
                f"{float(tel[k]):.3f} s: supply an orbit without the gap",
                path=path,
            )


def _rejected_of(table):
    """The reader's rejected records of ``table`` by reason, the nonzero ones (or 'none')."""
    meta = table.metadata
    acc = meta.get("accounting")
    counts = dict(acc.rejected) if acc is not None else dict(meta.get("rejected", {}))
    shown = {k: v for k, v in counts.items() if v}
    return shown or "none"
