"""KVN pieces shared by the CCSDS APM and AEM modules (CCSDS 504.0-B-2, [CCSDS-ADM]).

The APM (:mod:`boresight.io.apm_message`, :mod:`boresight.io.apm_reader`) and the AEM
(:mod:`boresight.io.aem_message`, :mod:`boresight.io.aem_reader`) write and read the same KVN
grammar: printable-ASCII ``KEYWORD = value`` lines, ``COMMENT`` lines of which those starting with
:data:`STRUCT` (``boresight:``) carry our structured ``name = value`` fields, CCSDS epochs, and
scalar-first quaternions whose norm is kept, renormalised or refused by the same tolerances.
"""

import calendar
import re

__all__ = [
    "EPOCH",
    "KVN_LINE",
    "NORM_KEEP",
    "NORM_MAX",
    "STRUCT",
    "STRUCT_LINE",
    "TEXT",
    "epoch_problem",
    "number_text",
    "store_keyword",
]

TEXT = re.compile(r"^[\x20-\x7e]*$")
"""Printable ASCII (KVN text), no tab or control character."""
KVN_LINE = re.compile(r"^([A-Z][A-Z0-9_]*)\s*=\s*(.*?)\s*$")
"""``KEYWORD = value`` (groups: keyword, value without outer blanks)."""
STRUCT = "boresight:"
"""Prefix of the COMMENT lines that carry our structured fields (reserved in free comments)."""
STRUCT_LINE = re.compile(r"^boresight:\s*([a-z0-9_]+)\s*=\s*(.*?)\s*$")
"""A structured comment's text ``boresight: name = value`` (groups: name, value)."""
EPOCH = re.compile(r"^(\d{4})-(?:(\d{2})-(\d{2})|(\d{3}))T(\d{2}):(\d{2}):(\d{2})(\.\d{1,12})?Z?$")
"""A CCSDS epoch, calendar or day-of-year form, at most 12 decimals (syntax only: :func:`epoch_problem`)."""
NORM_MAX = 1e-3
"""Largest ``|‖q‖ − 1|`` accepted for a quaternion (beyond: an error)."""
NORM_KEEP = 1e-6
"""Largest ``|‖q‖ − 1|`` a reader keeps as written (above, up to :data:`NORM_MAX`: renormalised)."""


def epoch_problem(text):
    """Why ``text`` is not an APM epoch (None if it is)."""
    m = EPOCH.match(text)
    if m is None:
        return "expected YYYY-MM-DDThh:mm:ss[.f] or YYYY-DDDThh:mm:ss[.f]"
    y = int(m[1])
    if m[4] is not None:
        days = 366 if calendar.isleap(y) else 365
        if not 1 <= int(m[4]) <= days:
            return f"day of year {m[4]} out of range"
    else:
        mo, d = int(m[2]), int(m[3])
        if not 1 <= mo <= 12 or not 1 <= d <= calendar.monthrange(y, mo)[1]:
            return "invalid calendar date"
    if int(m[5]) > 23 or int(m[6]) > 59 or int(m[7]) > 60:
        return "hour, minute or second out of range"
    return None


def number_text(x):
    """KVN text of a number: ``repr`` of the float64, the shortest text that reads back bit-exact."""
    return repr(float(x))


def store_keyword(rd, seen, key, value, k, raw):
    """Record ``seen[key] = (value, k, raw)``; ``rd.error`` naming the first line if ``key`` repeats."""
    if key in seen:
        raise rd.error(f"keyword given twice (first on line {seen[key][1]})", k, key, raw)
    seen[key] = (value, k, raw)
