"""Fast region queries on a catalog: magnitude-limited cones and the strip swept by a field of view.

Both use the catalog's kd-tree (scipy ``cKDTree`` on ICRS unit vectors, built once per
:class:`~boresight.sky.catalog.Catalog` and cached on it); an angle θ is the chord
``2 sin(θ/2)`` in the tree. Queries run on catalog (epoch) directions: pad the radius by the
largest correction you will apply afterwards (aberration ≤ 26", proper motion ≤ 10.4"/yr × Δt)
if stars right at the edge matter, then test apparent directions exactly.

Strip semantics
    The attitude history is a sequence of K samples, either boresight unit vectors ``(K, 3)`` (a
    circular field of radius ``half_width``) or attitude quaternions ``q_SI (K, 4)`` (a
    rectangular field ``|atan(u_S2/u_S1)| ≤ hw2``, ``|atan(u_S3/u_S1)| ≤ hw3`` about the line of
    sight s1). A star is in the strip when it is inside the field at a sample *or between two
    consecutive samples*: for the circular field, within ``half_width`` of the great-circle arc
    joining the two boresights; for the rectangle, when the segment joining its gnomonic field
    coordinates at the two samples crosses the field box (the star's track, linear between
    samples; exact for great-circle scans without roll change, second order in the step otherwise).
"""

import numpy as np

from .._checks import as_float64, check_finite
from ..errors import InputError

__all__ = ["chord_from_angle", "cone", "strip"]


def chord_from_angle(angle):
    """Chord length ``2 sin(θ/2)`` between unit vectors separated by ``angle`` [rad] (θ ≤ π)."""
    return 2.0 * np.sin(0.5 * np.minimum(np.asarray(angle, dtype=np.float64), np.pi))


def _check_radius(radius, name="radius"):
    r = float(radius)
    if not (np.isfinite(r) and 0.0 <= r <= np.pi):
        raise InputError(
            f"expected {name} in [0, π] rad, got {radius!r} (convert degrees with constants.DEG)"
        )
    return r


def _mag_filter(catalog, idx, mag_limit):
    if mag_limit is None:
        return idx
    return idx[catalog.mag[idx] <= float(mag_limit)]


def cone(catalog, center_I, radius, mag_limit=None):
    """Stars within ``radius`` of a direction, optionally no fainter than ``mag_limit``.

    Parameters
    ----------
    catalog : Catalog
        Catalog to search (catalog-epoch ICRS directions).
    center_I : array_like, shape (3,) or (M, 3)
        Cone axis (need not be normalised), ICRS.
    radius : float
        Cone half-angle [rad], in [0, π].
    mag_limit : float, optional
        Keep stars with ``mag <= mag_limit``.

    Returns
    -------
    ndarray of intp, shape (n,), or list of M such arrays
        Sorted catalog row indices.
    """
    c = as_float64(center_I, "center_I", (3,))
    if c.ndim > 2:
        raise InputError(f"expected center_I of shape (3,) or (M, 3), got {c.shape}")
    check_finite(c, "center_I")
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        raise InputError("center_I has a zero vector; pass a direction")
    r = _check_radius(radius)
    hits = catalog.kdtree.query_ball_point(c / norm, chord_from_angle(r), return_sorted=True)
    if c.ndim == 1:
        return _mag_filter(catalog, np.asarray(hits, dtype=np.intp), mag_limit)
    return [_mag_filter(catalog, np.asarray(h, dtype=np.intp), mag_limit) for h in hits]


def _pointing(pointing, half_width):
    p = as_float64(pointing, "pointing")
    if p.ndim != 2 or p.shape[1] not in (3, 4) or p.shape[0] < 1:
        raise InputError(f"expected boresights of shape (K, 3) or q_SI of shape (K, 4), got {p.shape}")
    check_finite(p, "pointing")
    if p.shape[1] == 3:
        norm = np.linalg.norm(p, axis=-1, keepdims=True)
        if np.any(norm == 0.0):
            raise InputError("pointing has a zero boresight vector")
        if np.ndim(half_width) != 0:
            raise InputError(
                "a circular field (boresights of shape (K, 3)) takes one half_width; pass q_SI for a box"
            )
        return p / norm, None, _check_radius(half_width, "half_width")
    from ..attitude import dcm_from_quat

    hw = np.broadcast_to(np.asarray(half_width, dtype=np.float64), (2,))
    if not np.all(np.isfinite(hw) & (hw > 0.0) & (hw < 0.5 * np.pi)):
        raise InputError(f"expected rectangular half-widths in (0, π/2) rad, got {half_width!r}")
    q = p / np.linalg.norm(p, axis=-1, keepdims=True)
    C_SI = dcm_from_quat(q)
    return C_SI[:, 0, :], C_SI, (float(hw[0]), float(hw[1]))


def _angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("...i,...i->...", a, b))


def _near_arc(u, b0, b1, r):
    """True where u is within r of the great-circle arc b0→b1 (arrays of shape (P, 3))."""
    inside = (_angle(u, b0) <= r) | (_angle(u, b1) <= r)
    n = np.cross(b0, b1)
    nn = np.linalg.norm(n, axis=-1)
    ok = nn > 1e-15
    n = n / np.where(ok, nn, 1.0)[:, None]
    un = np.einsum("ij,ij->i", u, n)
    f = u - un[:, None] * n
    between = (np.einsum("ij,ij->i", np.cross(b0, f), n) >= 0.0) & (
        np.einsum("ij,ij->i", np.cross(f, b1), n) >= 0.0
    )
    return inside | (ok & between & (np.arcsin(np.minimum(np.abs(un), 1.0)) <= r))


def _gnomonic(C_SI, u):
    u_S = np.einsum("pij,pj->pi", C_SI, u)
    front = u_S[:, 0] > 0.0
    x = np.where(front, u_S[:, 0], 1.0)
    return np.stack([u_S[:, 1] / x, u_S[:, 2] / x], axis=-1), front


def _segment_hits_box(p0, p1, half):
    """Liang–Barsky: does the segment p0→p1 (shape (P, 2)) meet the box |y| ≤ half[0], |z| ≤ half[1]?"""
    d = p1 - p0
    t0 = np.zeros(len(p0))
    t1 = np.ones(len(p0))
    ok = np.ones(len(p0), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            for sign in (1.0, -1.0):
                a = sign * d[:, axis]
                q = half[axis] - sign * p0[:, axis]
                ratio = q / a
                t1 = np.where(a > 0.0, np.minimum(t1, ratio), t1)
                t0 = np.where(a < 0.0, np.maximum(t0, ratio), t0)
                ok &= ~((a == 0.0) & (q < 0.0))
    return ok & (t0 <= t1)


def _in_box(C_SI, u, k0, k1, half):
    g0, f0 = _gnomonic(C_SI[k0], u)
    g1, f1 = _gnomonic(C_SI[k1], u)
    return f0 & f1 & _segment_hits_box(g0, g1, half)


def strip(catalog, pointing, half_width, mag_limit=None):
    """Stars inside the region that a field of view sweeps along an attitude history.

    Parameters
    ----------
    catalog : Catalog
        Catalog to search.
    pointing : array_like, shape (K, 3) or (K, 4)
        Boresight unit vectors in ICRS/GCRS axes (circular field), or attitude quaternions
        ``q_SI`` (scalar first, passive; rectangular field about s1), in time order.
    half_width : float or (float, float)
        Circular field: its radius [rad]. Rectangular field: the half-widths [rad] along s2 and s3
        (one value: a square).
    mag_limit : float, optional
        Keep stars with ``mag <= mag_limit``.

    Returns
    -------
    ndarray of intp
        Sorted catalog row indices of the stars in the strip (see the module docstring).
    """
    from scipy.spatial import cKDTree

    b, C_SI, hw = _pointing(pointing, half_width)
    K = b.shape[0]
    step = float(np.max(_angle(b[:-1], b[1:]))) if K > 1 else 0.0
    r_bound = hw if C_SI is None else float(np.arctan(np.hypot(np.tan(hw[0]), np.tan(hw[1]))))
    reach = min(np.pi, r_bound + 0.5 * step + 1e-9)
    pairs = cKDTree(b).sparse_distance_matrix(catalog.kdtree, chord_from_angle(reach), output_type="ndarray")
    k, j = pairs["i"].astype(np.intp), pairs["j"].astype(np.intp)
    if mag_limit is not None:
        keep = catalog.mag[j] <= float(mag_limit)
        k, j = k[keep], j[keep]
    u = catalog.u_I[j]
    hit = np.zeros(k.size, dtype=bool)
    if C_SI is None:
        for k0, k1 in ((np.maximum(k - 1, 0), k), (k, np.minimum(k + 1, K - 1))):
            hit |= _near_arc(u, b[k0], b[k1], hw)
    else:
        tan_hw = (np.tan(hw[0]), np.tan(hw[1]))
        for k0, k1 in ((np.maximum(k - 1, 0), k), (k, np.minimum(k + 1, K - 1))):
            hit |= _in_box(C_SI, u, k0, k1, tan_hw)
    return np.unique(j[hit])
