"""CCSDS Attitude Parameter Message (APM), KVN, ADM version 2 (CCSDS 504.0-B-2, [CCSDS-ADM]).

The calibrated fixed rotations (q_VA, q_VS, each head's q_TA, ...) are written as one APM with one
quaternion logical block per rotation (blocks may repeat, 504.0-B-2 3.2.4.4), all at one ``EPOCH``.
:func:`write_apm` writes it atomically; :func:`read_apm` is a strict reader for the files it writes
(and for other APMs that use only quaternion blocks and our frame names): any malformed or
inconsistent input is one :class:`~boresight.errors.ParseError` naming the file, line and field.

This module is the public entry point; the code lives in :mod:`boresight.io.apm_message` (the data
model, frame names, quaternion convention, covariance comments and the writer) and
:mod:`boresight.io.apm_reader` (the strict reader and its rules).

Layout (504.0-B-2 tables 3-1 to 3-3)::

    CCSDS_APM_VERS = 2.0
    COMMENT ...                          header comments (after the version line only)
    CREATION_DATE = 2026-03-20T00:00:00  passed in explicitly: no wall-clock read
    ORIGINATOR = boresight
    [MESSAGE_ID = ...]
    OBJECT_NAME = ...                    metadata (COMMENT lines only before OBJECT_NAME)
    OBJECT_ID = ...
    [CENTER_NAME = ...]
    TIME_SYSTEM = UTC
    EPOCH = 2026-03-20T00:08:20.000000000
    QUAT_START
    COMMENT ...                          block comments, right after QUAT_START
    REF_FRAME_A = STARTRACKER_CLUSTER_A
    REF_FRAME_B = TELESCOPE_CCD_V
    Q1 = ...
    Q2 = ...
    Q3 = ...
    QC = ...
    QUAT_STOP
"""

from .apm_message import (
    APM_FRAME_NAMES,
    APM_VERSION,
    TIME_SYSTEMS,
    ApmQuaternion,
    AttitudeParameterMessage,
    apm_frame_code,
    apm_frame_name,
    apm_text,
    write_apm,
)
from .apm_reader import read_apm

__all__ = [
    "APM_FRAME_NAMES",
    "APM_VERSION",
    "TIME_SYSTEMS",
    "ApmQuaternion",
    "AttitudeParameterMessage",
    "apm_frame_code",
    "apm_frame_name",
    "apm_text",
    "read_apm",
    "write_apm",
]
