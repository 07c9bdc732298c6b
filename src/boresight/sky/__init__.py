"""Star catalogs, proper motion, apparent directions and fast region queries ([SB] Sec. 3-4 inputs).

The apparent-place policy (catalog epoch → proper motion → parallax, deflection, aberration for
Earth + spacecraft velocity = apparent direction in GCRS axes, for telescope and trackers alike)
is stated in :mod:`boresight.sky.aberration`.
"""

from .aberration import (
    ApparentResult,
    ObserverState,
    aberrate,
    apparent_directions,
    apparent_directions_per_star,
    apparent_from_natural,
    observer_state,
)
from .catalog import Catalog, radec_from_unit, unit_from_radec
from .catalog_cut import CatalogCut, cut_cone, cut_strip, write_catalog_cut
from .csv_catalog import load_csv, write_csv
from .gaia_export import load_gaia_export
from .gaia_repair import GaiaRepairResult, repair_gaia
from .identified_motion import identified_position_uncertainty
from .loaders import cache_dir, check_gaia_proper_motions, load_default_catalog, load_gaia, load_hipparcos
from .propermotion import ProperMotionResult, jd_tdb_from_jyear, propagate
from .query import chord_from_angle, cone, strip
from .true_motion import crossmatch_hipparcos, position_uncertainty, true_motion

__all__ = [
    "ApparentResult",
    "Catalog",
    "CatalogCut",
    "GaiaRepairResult",
    "ObserverState",
    "ProperMotionResult",
    "aberrate",
    "apparent_directions",
    "apparent_directions_per_star",
    "apparent_from_natural",
    "cache_dir",
    "check_gaia_proper_motions",
    "chord_from_angle",
    "cone",
    "crossmatch_hipparcos",
    "cut_cone",
    "cut_strip",
    "identified_position_uncertainty",
    "jd_tdb_from_jyear",
    "load_csv",
    "load_default_catalog",
    "load_gaia",
    "load_gaia_export",
    "load_hipparcos",
    "observer_state",
    "position_uncertainty",
    "propagate",
    "radec_from_unit",
    "repair_gaia",
    "strip",
    "true_motion",
    "unit_from_radec",
    "write_catalog_cut",
    "write_csv",
]
