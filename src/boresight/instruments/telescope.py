"""Telescope geometry: inverted pinhole projection, the CCD frame V, TDI chips ([SB] Sec. 2, 5, 7).

Frames (``docs/conventions.md``)
--------------------------------
* **S** telescope optical frame, s1 = line of sight; ``q_SB`` mounts it in the body (the paper takes
  S = B). The ACAC scan turns the body about b2 (= s2 when S = B), so images move along s3 and the
  cross-scan direction is s2.
* **F** focal-plane image field frame: origin at the focal-plane centre O_i, axes parallel to S. A
  point of the focal plane is ``yz = (y, z)`` [m] (its s2, s3 components). The lens (the projection
  centre) sits at ``+f s1`` from O_i.
* **V** CCD frame, v1 = −s1 nominally: ``Q_VS0`` is the 180° turn about s2, so that
  ``v1 = −s1, v2 = s2, v3 = −s3``. v2 runs along the CCD lines (cross-scan; the column index grows
  along v2), v3 along the columns: the TDI charge-transfer direction. For a positive pitch rate
  ``omega_S2 > 0`` the images move along +v3, i.e. with the transfer. The true CCD frame is
  ``q_VS = compose(quat_from_rotvec((roll, tilt2, tilt3)), Q_VS0)`` (rotation vector in V axes: θ is
  the roll about v1, the paper's fixed V-S turn), and its origin O_v sits at ``ccd_offset_m = (dy, dz)``
  in F.

Projection ([SB] Sec. 5, 7)
---------------------------
* Pinhole with image inversion: a direction ``u_S`` (near +s1) images at
  ``(y, z) = −f (u_S2 / u_S1, u_S3 / u_S1)``; optional radial distortion
  ``yz_d = yz (1 + k1 ρ²)``, ``ρ² = (y² + z²) / f²``, inverted by Newton steps on the radius.
* The image on the CCD is where the chief ray (from the lens through the focal-plane point) meets the
  CCD plane (through O_v, normal v1); a tilted CCD is handled exactly. Its in-plane V coordinates are
  ``x_V = (x2, x3)`` [m] relative to O_v.
* Pixels: chips sit side by side along v2 with gaps, the whole line centred on O_v; within chip k,
  ``column_px`` has the pixel centres at integers (``−0.5 ≤ column_px < n_k − 0.5``). Along v3,
  ``row_px = (x3 − readout_line_m) / pitch``: 0 on the readout line, the TDI zone is
  ``−tdi_stages ≤ row_px ≤ 0``.
* The measured direction is the unit vector from the image point through the lens:
  :func:`direction_V_from_pixel` gives ``u_V ≈ −v1`` near the centre. With the geometry's
  ``nominal()`` it is what the ground software computes; with the true geometry it inverts the
  forward projection exactly.

Image motion ([SB] Eq. (5), rotational part)
--------------------------------------------
For a direction at infinity, ``u̇_S = u_S × ω_S`` (passive frames, ``ω_S = C_SB omega_BI_B``).
Differentiating the inverted pinhole gives, in normed coordinates ``ỹ = y/f, z̃ = z/f``::

    ỹ' = ω3 (1 + ỹ²) + z̃ ω1 − ỹ z̃ ω2
    z̃' = −ω2 (1 + z̃²) − ỹ ω1 + ỹ z̃ ω3

This is the rotational part of Eq. (5), ``[ỹ'; z̃'] = [[ỹ, 1, 0], [z̃, 0, 1]] (a, b, c)`` with
``a = −ỹ ω3 + z̃ ω2``, ``b = −ω3 − z̃ ω1``, ``c = ω2 + ỹ ω1``, *with the opposite overall sign*: the
printed formula holds for the opposite sense of ω (the rotation of the star field relative to S).
Typesetting typos in the printed Eq. (5): ``ω^{e_3}_{e3}`` stands for ``ω^s_{e3}`` and the third row's
``ṽ_{e1}`` for ``ṽ_{e3}``. Tested against finite differences of the projection.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from .._checks import as_float64, check_finite
from ..attitude import compose, dcm_from_quat, quat_from_rotvec
from ..constants import ARCSEC, DEG
from ..errors import InputError

__all__ = [
    "IN_GAP",
    "OFF_CHIP",
    "ON_CHIP",
    "Q_VS0",
    "CentroidNoise",
    "PixelPosition",
    "TelescopeGeometry",
    "ccd_from_direction_S",
    "ccd_from_focal",
    "ccd_from_pixel",
    "ccd_velocity",
    "direction_S_from_focal",
    "direction_S_from_pixel",
    "direction_V_from_pixel",
    "distort_focal",
    "focal_from_ccd",
    "focal_from_direction_S",
    "focal_velocity",
    "matched_line_period",
    "normed_image_velocity",
    "pixel_from_ccd",
    "pixel_from_direction_S",
    "undistort_focal",
]

Q_VS0 = np.array([0.0, 0.0, 1.0, 0.0])
"""Nominal q_VS: 180° about s2, so ``v1 = −s1, v2 = s2, v3 = −s3`` (C_VS0 = diag(−1, 1, −1))."""

ON_CHIP, IN_GAP, OFF_CHIP = 0, 1, 2
"""Status codes of :class:`PixelPosition`: on a chip, in a gap between chips, beyond the line's ends."""

_MIN_COS_FIELD = np.cos(10.0 * DEG)  # directions further than 10° off s1 are outside any projection
_UNDISTORT_STEPS = 6


def matched_line_period(focal_length_m, pixel_pitch_m, scan_rate_rad_s):
    """TDI line period [s] matched to a scan rate: ``pitch / (f · ω)``.

    The image of a star near the optical axis moves at ``f ω`` [m/s] in the focal plane; shifting the
    charge one line per ``pitch / (f ω)`` keeps the packet under the image. 4 m, 9 µm, 0.015°/s give
    8.594 ms.
    """
    f, p, w = float(focal_length_m), float(pixel_pitch_m), abs(float(scan_rate_rad_s))
    if not (f > 0 and p > 0 and w > 0):
        raise InputError(
            f"matched_line_period needs positive focal length, pitch and rate, got f = {f} m,"
            f" pitch = {p} m, rate = {w} rad/s"
        )
    return p / (f * w)


@dataclass(frozen=True)
class CentroidNoise:
    """Photon-limited measurement noise of a TDI registration (DESIGN §5; values marked * there).

    ``σ(m) = sqrt(sigma_floor² + (sigma_ref · 10^(0.2 (m − ref_magnitude)))²)`` [angle, 1σ per axis]:
    in the cross-scan direction it is column noise (``σ f / pitch`` px); along scan it is timing noise
    ``σ_t = σ f / |ẋ3|`` (angle over the image speed). The drift noise scales the same way from
    ``drift_sigma_ref_px`` (an assumption: the accuracy of the cross-column image motion measured
    within one accumulation). Measured magnitudes get ``magnitude_sigma_mag`` Gaussian noise.
    """

    sigma_ref_arcsec: float = 0.3
    ref_magnitude: float = 9.0
    sigma_floor_arcsec: float = 0.0
    drift_sigma_ref_px: float = 0.02
    magnitude_sigma_mag: float = 0.05

    def __post_init__(self):
        for name in ("sigma_ref_arcsec", "sigma_floor_arcsec", "drift_sigma_ref_px", "magnitude_sigma_mag"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"CentroidNoise.{name} must be a finite value ≥ 0, got {v}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "ref_magnitude", float(self.ref_magnitude))

    def _scale(self, magnitude):
        return 10.0 ** (0.2 * (np.asarray(magnitude, dtype=np.float64) - self.ref_magnitude))

    def sigma_rad(self, magnitude):
        """Centroid noise [rad] (1σ per axis) at the given magnitude(s)."""
        s = self.sigma_ref_arcsec * self._scale(magnitude)
        return np.hypot(self.sigma_floor_arcsec, s) * ARCSEC

    def drift_sigma_px(self, magnitude):
        """Drift noise [px] (1σ) at the given magnitude(s)."""
        return self.drift_sigma_ref_px * self._scale(magnitude)


@dataclass(frozen=True)
class PixelPosition:
    """Pixel coordinates of image points (arrays of the batch shape).

    ``chip`` is the chip index (−1 off the chips), ``column_px`` the column coordinate within the chip
    (pixel centres at integers; NaN off the chips), ``row_px`` the along-column coordinate from the
    readout line (+v3 positive), ``status`` one of ``ON_CHIP``, ``IN_GAP``, ``OFF_CHIP``.
    """

    chip: np.ndarray
    column_px: np.ndarray
    row_px: np.ndarray
    status: np.ndarray


def _default_chips():
    return (2048, 2048, 2048, 2048, 2048)


@dataclass(frozen=True)
class TelescopeGeometry:
    """Telescope and TDI CCD geometry, nominal design plus the true placement of the CCD.

    Parameters
    ----------
    focal_length_m : float
        Equivalent focal length f [m] (DESIGN §5: 4.0*).
    pixel_pitch_m : float
        Pixel pitch [m] (9 µm* → 0.464"/px).
    chip_columns : tuple of int
        Column count of each chip, in order along +v2. Default 5 × 2048: with 1 mm gaps the line is
        96.16 mm = 1.377° wide, covering the 1.3° cross-scan field.
    chip_gap_m : float
        Dead gap between neighbouring chips [m].
    tdi_stages : int
        TDI stages (rows) N of the accumulation (128*).
    scan_rate_rad_s : float
        Nominal scan rate [rad/s] the line period is matched to (0.015°/s).
    line_period_s : float, optional
        TDI line period [s]; default :func:`matched_line_period` of the above.
    readout_line_m : float, optional
        x3 of the readout line in V [m]; default ``tdi_stages · pitch / 2``, which centres the TDI zone
        on O_v (the zone is ``[readout_line_m − N pitch, readout_line_m]``).
    magnitude_limit : float
        Detection limit (G ≤ 9.5*).
    distortion_k1 : float
        Radial distortion coefficient (dimensionless, in normed radius), 0 for none.
    ccd_roll_rad : float
        True CCD roll θ about v1 [rad] (DESIGN §5: ~1 arcmin*); 0 nominally.
    ccd_tilt_rad : (float, float)
        True CCD tilts about v2 and v3 [rad] (the detector plane's tilt against the focal plane).
    ccd_offset_m : (float, float)
        True position (dy, dz) of the CCD origin O_v in F [m].
    noise : CentroidNoise
        Measurement noise model of the registrations.

    Notes
    -----
    The defaults of ``line_period_s`` and ``readout_line_m`` are resolved once, at construction;
    ``dataclasses.replace(g, focal_length_m=...)`` keeps the resolved values, so pass
    ``line_period_s=None, readout_line_m=None`` to have them recomputed.
    """

    focal_length_m: float = 4.0
    pixel_pitch_m: float = 9.0e-6
    chip_columns: tuple = field(default_factory=_default_chips)
    chip_gap_m: float = 1.0e-3
    tdi_stages: int = 128
    scan_rate_rad_s: float = 0.015 * DEG
    line_period_s: float | None = None
    readout_line_m: float | None = None
    magnitude_limit: float = 9.5
    distortion_k1: float = 0.0
    ccd_roll_rad: float = 0.0
    ccd_tilt_rad: tuple = (0.0, 0.0)
    ccd_offset_m: tuple = (0.0, 0.0)
    noise: CentroidNoise = field(default_factory=CentroidNoise)

    def __post_init__(self):
        set_ = object.__setattr__  # frozen: normalise the fields once, here
        for name in ("focal_length_m", "pixel_pitch_m", "scan_rate_rad_s"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"TelescopeGeometry.{name} must be finite and > 0, got {v}")
            set_(self, name, v)
        chips = tuple(int(n) for n in np.atleast_1d(self.chip_columns))
        if not chips or min(chips) < 1:
            raise InputError(f"TelescopeGeometry.chip_columns must list ≥ 1 positive counts, got {chips}")
        set_(self, "chip_columns", chips)
        gap = float(self.chip_gap_m)
        if not (np.isfinite(gap) and gap >= 0):
            raise InputError(f"TelescopeGeometry.chip_gap_m must be ≥ 0, got {gap}")
        set_(self, "chip_gap_m", gap)
        if int(self.tdi_stages) < 1:
            raise InputError(f"TelescopeGeometry.tdi_stages must be ≥ 1, got {self.tdi_stages}")
        set_(self, "tdi_stages", int(self.tdi_stages))
        if self.line_period_s is None:
            lp = matched_line_period(self.focal_length_m, self.pixel_pitch_m, self.scan_rate_rad_s)
        else:
            lp = float(self.line_period_s)
            if not (np.isfinite(lp) and lp > 0):
                raise InputError(f"TelescopeGeometry.line_period_s must be > 0, got {lp}")
        set_(self, "line_period_s", lp)
        zr = 0.5 * self.tdi_length_m if self.readout_line_m is None else float(self.readout_line_m)
        set_(self, "readout_line_m", zr)
        for name in ("magnitude_limit", "distortion_k1", "ccd_roll_rad"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise InputError(f"TelescopeGeometry.{name} must be finite, got {v}")
            set_(self, name, v)
        for name in ("ccd_tilt_rad", "ccd_offset_m"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (2,) or not np.all(np.isfinite(v)):
                raise InputError(f"TelescopeGeometry.{name} must be two finite numbers, got {v!r}")
            set_(self, name, (float(v[0]), float(v[1])))
        if max(abs(self.ccd_roll_rad), *map(abs, self.ccd_tilt_rad)) > 0.1:
            raise InputError(
                "TelescopeGeometry CCD placement angles must be small (|angle| ≤ 0.1 rad), got roll"
                f" {self.ccd_roll_rad}, tilts {self.ccd_tilt_rad}; is a value in degrees, not radians?"
            )
        if not isinstance(self.noise, CentroidNoise):
            got = type(self.noise).__name__
            raise InputError(f"TelescopeGeometry.noise must be a CentroidNoise, got {got}")

    # --- derived quantities -------------------------------------------------------------------------
    @property
    def tdi_length_m(self):
        """Length of the TDI zone along v3 [m]: ``tdi_stages · pitch``."""
        return self.tdi_stages * self.pixel_pitch_m

    @property
    def chip_starts_m(self):
        """x2 [m] of each chip's first column edge, shape (n_chips,); the line is centred on O_v."""
        widths = np.asarray(self.chip_columns, dtype=np.float64) * self.pixel_pitch_m
        starts = np.concatenate([[0.0], np.cumsum(widths[:-1] + self.chip_gap_m)])
        return starts - 0.5 * self.line_width_m

    @property
    def chip_ends_m(self):
        """x2 [m] of each chip's last column edge, shape (n_chips,)."""
        return self.chip_starts_m + np.asarray(self.chip_columns, dtype=np.float64) * self.pixel_pitch_m

    @property
    def line_width_m(self):
        """Total width of the chip line along v2, gaps included [m]."""
        return sum(self.chip_columns) * self.pixel_pitch_m + (len(self.chip_columns) - 1) * self.chip_gap_m

    @property
    def q_VS(self):
        """True CCD attitude relative to S: ``compose(quat_from_rotvec((θ, tilt2, tilt3)), Q_VS0)``."""
        rv = np.array([self.ccd_roll_rad, *self.ccd_tilt_rad])
        return compose(quat_from_rotvec(rv), Q_VS0)

    @property
    def C_VS(self):
        """DCM of :attr:`q_VS`, ``x_V = C_VS x_S``."""
        return dcm_from_quat(self.q_VS)

    def nominal(self):
        """The same design with the CCD placement errors removed (what the ground software assumes).

        Distortion, chips, readout line and noise are design values and are kept.
        """
        return replace(self, ccd_roll_rad=0.0, ccd_tilt_rad=(0.0, 0.0), ccd_offset_m=(0.0, 0.0))


# --- focal plane ------------------------------------------------------------------------------------
def _yz(yz, name="yz"):
    arr = as_float64(yz, name, (2,))
    check_finite(arr, name)
    return arr


def _unit3(u, name):
    arr = as_float64(u, name, (3,))
    check_finite(arr, name)
    return arr


def distort_focal(geometry, yz_ideal):
    """Distorted focal-plane point ``yz (1 + k1 ρ²)``, ``ρ² = |yz|² / f²``, shape (..., 2) [m]."""
    yz = _yz(yz_ideal, "yz_ideal")
    k1, f = geometry.distortion_k1, geometry.focal_length_m
    if k1 == 0.0:
        return yz.copy()
    rho2 = np.sum(yz * yz, axis=-1, keepdims=True) / f**2
    return yz * (1.0 + k1 * rho2)


def undistort_focal(geometry, yz):
    """Inverse of :func:`distort_focal` by Newton steps on the radius (to a few 1e-16 relative)."""
    yz = _yz(yz)
    k1, f = geometry.distortion_k1, geometry.focal_length_m
    if k1 == 0.0:
        return yz.copy()
    r_d = np.linalg.norm(yz, axis=-1) / f
    r = r_d.copy()
    for _ in range(_UNDISTORT_STEPS):  # r + k1 r³ = r_d
        r = r - (r + k1 * r**3 - r_d) / (1.0 + 3.0 * k1 * r**2)
    scale = np.where(r_d > 0, r / np.where(r_d > 0, r_d, 1.0), 1.0)
    return yz * scale[..., None]


def focal_from_direction_S(geometry, u_S):
    """Focal-plane point (y, z) [m], shape (..., 2), of directions u_S, shape (..., 3).

    Pinhole with image inversion: ``(y, z) = −f (u_S2, u_S3) / u_S1``, then distortion. Directions
    more than 10° off +s1 give NaN.
    """
    u = _unit3(u_S, "u_S")
    n = np.linalg.norm(u, axis=-1)
    ok = u[..., 0] > _MIN_COS_FIELD * n
    u1 = np.where(ok, u[..., 0], np.nan)
    yz = -geometry.focal_length_m * u[..., 1:] / u1[..., None]
    if not ok.all():
        out = np.full(yz.shape, np.nan)
        out[ok] = distort_focal(geometry, yz[ok])
        return out
    return distort_focal(geometry, yz)


def direction_S_from_focal(geometry, yz):
    """Unit direction u_S, shape (..., 3), from the focal-plane point through the lens (undistorted)."""
    yz = undistort_focal(geometry, yz)
    f = geometry.focal_length_m
    v = np.concatenate([np.full((*yz.shape[:-1], 1), f), -yz], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def normed_image_velocity(yz_normed, omega_S):
    """Rotational image motion velocity in normed focal coordinates, shape (..., 2) [1/s].

    ``ỹ' = ω3 (1 + ỹ²) + z̃ ω1 − ỹ z̃ ω2``, ``z̃' = −ω2 (1 + z̃²) − ỹ ω1 + ỹ z̃ ω3`` for a direction at
    infinity seen from a frame S turning at ``omega_S`` [rad/s] (components in S). This is the
    rotational part of [SB] Eq. (5) with the opposite overall sign (see the module docstring).
    """
    p = _yz(yz_normed, "yz_normed")
    w = _unit3(omega_S, "omega_S")
    y, z = p[..., 0], p[..., 1]
    w1, w2, w3 = w[..., 0], w[..., 1], w[..., 2]
    # [SB] Eq. (5), rotational terms: a = −ỹ ω3 + z̃ ω2, b = −ω3 − z̃ ω1, c = ω2 + ỹ ω1;
    # the pinhole derivation gives minus the printed combination: −(ỹ a + b, z̃ a + c)
    a = -y * w3 + z * w2
    b = -w3 - z * w1
    c = w2 + y * w1
    return -np.stack([y * a + b, z * a + c], axis=-1)


def focal_velocity(geometry, u_S, omega_S):
    """Focal-plane point (..., 2) [m] of u_S and its velocity (..., 2) [m/s] under rotation ``omega_S``.

    The ideal (undistorted) velocity is ``f`` times :func:`normed_image_velocity`; distortion maps it
    through its Jacobian ``(1 + k1 ρ²) I + 2 k1 p pᵀ / f²``.
    """
    u = _unit3(u_S, "u_S")
    f, k1 = geometry.focal_length_m, geometry.distortion_k1
    u1 = np.where(u[..., 0] > _MIN_COS_FIELD * np.linalg.norm(u, axis=-1), u[..., 0], np.nan)
    p = -u[..., 1:] / u1[..., None]  # normed ideal coordinates
    pdot = normed_image_velocity(np.nan_to_num(p), omega_S)
    pdot = np.where(np.isnan(p), np.nan, pdot)
    if k1 != 0.0:
        rho2 = np.sum(p * p, axis=-1, keepdims=True)
        pd = pdot * (1.0 + k1 * rho2) + 2.0 * k1 * p * np.sum(p * pdot, axis=-1, keepdims=True)
        p = p * (1.0 + k1 * rho2)
        pdot = pd
    return f * p, f * pdot


# --- CCD plane --------------------------------------------------------------------------------------
def _ccd_axes(geometry):
    """(C_VS rows n = v1, e2 = v2, e3 = v3 in S; O_v in S; lens L in S)."""
    C = geometry.C_VS
    O = np.array([0.0, *geometry.ccd_offset_m])
    L = np.array([geometry.focal_length_m, 0.0, 0.0])
    return C[0], C[1], C[2], O, L


def ccd_from_focal(geometry, yz):
    """In-plane CCD coordinates ``x_V = (x2, x3)`` [m], shape (..., 2), of focal-plane points.

    The chief ray from the lens through the (distorted) focal-plane point meets the CCD plane
    (through O_v, normal v1); ``x_V`` are the v2, v3 components of that point relative to O_v.
    """
    x, _ = _ccd_map(geometry, _yz(yz), None)
    return x


def _ccd_map(geometry, yz, yz_dot):
    n, e2, e3, O, L = _ccd_axes(geometry)
    P = np.concatenate([np.zeros((*yz.shape[:-1], 1)), yz], axis=-1)
    d = P - L
    nd = d @ n
    lam = ((O - L) @ n) / nd
    X = L + lam[..., None] * d
    r = X - O
    x = np.stack([r @ e2, r @ e3], axis=-1)
    if yz_dot is None:
        return x, None
    Pdot = np.concatenate([np.zeros((*yz_dot.shape[:-1], 1)), yz_dot], axis=-1)
    Xdot = lam[..., None] * (Pdot - d * ((Pdot @ n) / nd)[..., None])
    return x, np.stack([Xdot @ e2, Xdot @ e3], axis=-1)


def focal_from_ccd(geometry, x_V):
    """Focal-plane point (y, z) [m] of in-plane CCD coordinates: inverse of :func:`ccd_from_focal`."""
    x = _yz(x_V, "x_V")
    _, e2, e3, O, L = _ccd_axes(geometry)
    X = O + x[..., :1] * e2 + x[..., 1:] * e3
    d = X - L
    mu = -L[0] / d[..., 0]
    P = L + mu[..., None] * d
    return P[..., 1:]


def ccd_from_direction_S(geometry, u_S):
    """In-plane CCD coordinates (..., 2) [m] of the image of directions u_S (NaN outside the field)."""
    x, _ = _ccd_map(geometry, focal_from_direction_S(geometry, u_S), None)
    return x


def ccd_velocity(geometry, u_S, omega_S):
    """CCD coordinates ``x_V`` (..., 2) [m] of the image of u_S and their velocity (..., 2) [m/s].

    Analytic chain: :func:`normed_image_velocity` → distortion Jacobian → ray-plane intersection,
    ``Ẋ = λ (Ṗ − d (n·Ṗ)/(n·d))``. ``omega_S`` [rad/s] is the angular velocity of S relative to the
    inertial frame in S components (``C_SB omega_BI_B``).
    """
    yz, yz_dot = focal_velocity(geometry, u_S, omega_S)
    return _ccd_map(geometry, yz, yz_dot)


# --- pixels -----------------------------------------------------------------------------------------
def pixel_from_ccd(geometry, x_V):
    """Chip, column and row of in-plane CCD coordinates ``x_V`` (..., 2) [m]: a :class:`PixelPosition`."""
    x = as_float64(x_V, "x_V", (2,))
    p = geometry.pixel_pitch_m
    starts, ends = geometry.chip_starts_m, geometry.chip_ends_m
    x2 = x[..., 0]
    finite = np.isfinite(x2)
    x2f = np.where(finite, x2, 0.0)
    k = np.searchsorted(starts, x2f, side="right") - 1
    kc = np.clip(k, 0, len(starts) - 1)
    off = ~finite | (k < 0) | (x2f >= ends[-1])
    gap = ~off & (x2f >= ends[kc])
    status = np.where(off, OFF_CHIP, np.where(gap, IN_GAP, ON_CHIP))
    on = status == ON_CHIP
    chip = np.where(on, kc, -1)
    column = np.where(on, (x2f - starts[kc]) / p - 0.5, np.nan)
    row = (x[..., 1] - geometry.readout_line_m) / p
    return PixelPosition(chip=chip, column_px=column, row_px=row, status=status)


def ccd_from_pixel(geometry, chip, column_px, row_px=0.0):
    """In-plane CCD coordinates (..., 2) [m] of (chip, column, row): inverse of :func:`pixel_from_ccd`."""
    chip = np.asarray(chip)
    n_chips = len(geometry.chip_columns)
    if not np.issubdtype(chip.dtype, np.integer) or np.any((chip < 0) | (chip >= n_chips)):
        raise InputError(f"chip must be integer indices in [0, {n_chips}), got {chip!r}")
    col = as_float64(column_px, "column_px")
    row = as_float64(row_px, "row_px")
    p = geometry.pixel_pitch_m
    x2 = geometry.chip_starts_m[chip] + (col + 0.5) * p
    x3 = geometry.readout_line_m + row * p
    x2, x3 = np.broadcast_arrays(x2, x3)
    return np.stack([x2, x3], axis=-1)


def pixel_from_direction_S(geometry, u_S):
    """:class:`PixelPosition` of the image of directions u_S (..., 3) with this (true) geometry."""
    return pixel_from_ccd(geometry, ccd_from_direction_S(geometry, u_S))


def direction_S_from_pixel(geometry, chip, column_px, row_px=0.0):
    """Unit direction u_S (..., 3) of the star imaged at (chip, column, row), with this geometry."""
    x = ccd_from_pixel(geometry, chip, column_px, row_px)
    return direction_S_from_focal(geometry, focal_from_ccd(geometry, x))


def direction_V_from_pixel(geometry, chip, column_px, row_px=0.0):
    """Measured unit direction u_V (..., 3) of a registration: from the image point through the lens.

    ``u_V = C_VS u_S`` with u_S from :func:`direction_S_from_pixel`; near the centre ``u_V ≈ −v1``.
    Pass ``geometry.nominal()`` for what the ground software computes from a registration (chip,
    column, readout line ``row_px = 0``); the true geometry inverts the forward projection exactly.
    """
    u_S = direction_S_from_pixel(geometry, chip, column_px, row_px)
    return u_S @ geometry.C_VS.T
