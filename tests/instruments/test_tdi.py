"""TDI registration: crossing times, columns, roll drift, noise, cover and losses ([SB] Sec. 5)."""

import numpy as np
import pytest

from boresight.attitude import compose, conj, identity_quat, quat_from_rotvec, rotate
from boresight.constants import ARCSEC, DEG
from boresight.errors import InputError
from boresight.instruments import (
    LOSS_REASONS,
    CentroidNoise,
    TelescopeGeometry,
    direction_S_from_focal,
    focal_from_ccd,
    image_on_ccd,
    pixel_from_ccd,
    pixel_from_direction_S,
    register_transits,
)

RATE = 0.015 * DEG  # rad/s about b2
TIME_TOL = 1e-6  # s: the crossing-time requirement
DRIFT_TOL = 2e-6  # px (≈ 1e-6 arcsec)
COLUMN_TOL = 1e-6  # px
Q0 = quat_from_rotvec(np.array([0.3, -1.1, 0.7]))  # inertial start attitude


class Scan:
    """Constant pitch rate plus optional attitude-control wobble (a few arcsec)."""

    def __init__(self, wobble_arcsec=0.0):
        self.amp = wobble_arcsec * ARCSEC * np.array([1.0, 0.6, -0.8])
        self.freq = 2 * np.pi / np.array([17.0, 23.0, 11.0])

    def _w(self, t):
        return self.amp * np.sin(np.multiply.outer(t, self.freq) + 0.3)

    def q_BI(self, t):
        t = np.asarray(t, dtype=float)
        q_R = compose(quat_from_rotvec(np.multiply.outer(t, [0.0, RATE, 0.0])), Q0)
        return compose(quat_from_rotvec(self._w(t)), q_R)

    def omega_BI_B(self, t):
        t = np.asarray(t, dtype=float)
        w = self._w(t)
        w_dot = self.amp * self.freq * np.cos(np.multiply.outer(t, self.freq) + 0.3)
        base = np.array([0.0, RATE, 0.0])
        return w_dot + rotate(quat_from_rotvec(w), np.broadcast_to(base, w.shape))


def stars_crossing(geometry, scan, q_SB, x2, t_star):
    """Inertial directions of stars whose image is at (x2, readout line) at t_star."""
    x = np.column_stack([x2, np.full_like(x2, geometry.readout_line_m)])
    u_S = direction_S_from_focal(geometry, focal_from_ccd(geometry, x))
    return rotate(conj(scan.q_BI(t_star)), rotate(conj(q_SB), u_S))


def constant(u_I):
    return lambda i, t: u_I[i]


def register(geometry, scan, u_I, t_guess, *, mag=None, q_SB=None, seed=1, direction_I=None, **kw):
    n = len(t_guess)
    return register_transits(
        geometry,
        identity_quat() if q_SB is None else q_SB,
        scan.q_BI,
        scan.omega_BI_B,
        constant(u_I) if direction_I is None else direction_I,
        np.full(n, 8.0) if mag is None else mag,
        np.arange(n),
        t_guess,
        rng=np.random.default_rng(seed),
        **kw,
    )


def on_chip_x2(geometry, rng, n):
    chip = rng.integers(0, len(geometry.chip_columns), n)
    col = rng.uniform(0.0, 2047.0, n)
    return geometry.chip_starts_m[chip] + (col + 0.5) * geometry.pixel_pitch_m, chip, col


@pytest.mark.parametrize(
    "q_SB", [identity_quat(), quat_from_rotvec(np.array([0.0, 0.0, 0.4 * DEG]))], ids=["S=B", "tilted"]
)
def test_crossing_time_and_column_of_constructed_stars(rng, q_SB):
    g = TelescopeGeometry(ccd_roll_rad=60 * ARCSEC, ccd_offset_m=(20e-6, -10e-6), distortion_k1=0.5)
    scan = Scan(wobble_arcsec=3.0)
    x2, chip, col = on_chip_x2(g, rng, 2000)
    t_star = rng.uniform(0.0, 1000.0, 2000)
    u_I = stars_crossing(g, scan, q_SB, x2, t_star)
    r = register(g, scan, u_I, t_star + rng.uniform(-20, 20, 2000), q_SB=q_SB)
    assert len(r) == 2000
    i = r.star_index
    assert np.max(np.abs(r.truth.t_s - t_star[i])) < TIME_TOL
    np.testing.assert_array_equal(r.chip, chip[i])
    np.testing.assert_allclose(r.truth.column_px, col[i], rtol=0, atol=COLUMN_TOL)
    # the column is where the projection puts the star at t_s
    u_S = rotate(q_SB, rotate(scan.q_BI(r.truth.t_s), u_I[i]))
    pix = pixel_from_direction_S(g, u_S)
    np.testing.assert_allclose(pix.column_px, r.truth.column_px, rtol=0, atol=COLUMN_TOL)
    np.testing.assert_allclose(pix.row_px, 0.0, atol=COLUMN_TOL)
    assert np.all(np.diff(r.t_s) >= 0)  # sorted by measured time


def test_crossing_time_matches_bisection(rng):
    """Wobbling attitude and time-dependent (aberrated) directions: Newton vs brute-force bisection."""
    g = TelescopeGeometry(ccd_roll_rad=-45 * ARCSEC, ccd_tilt_rad=(1e-3, 2e-3))
    scan = Scan(wobble_arcsec=5.0)
    n = 500
    x2, _, _ = on_chip_x2(g, rng, n)
    t_star = rng.uniform(0.0, 1000.0, n)
    u0 = stars_crossing(g, scan, identity_quat(), x2, t_star)
    drift_dir = np.cross(u0, rng.normal(size=(n, 3)))
    drift_dir /= np.linalg.norm(drift_dir, axis=-1, keepdims=True)

    def direction_I(i, t):  # an apparent direction changing by ~20" over 1000 s
        return u0[i] + (2e-8 * (t - 500.0))[:, None] * drift_dir[i]

    r = register(g, scan, u0, t_star, direction_I=direction_I)
    assert len(r) + r.lost["gap"] == n
    i = r.star_index

    def x3(t):
        x, _ = image_on_ccd(g, identity_quat(), scan.q_BI, scan.omega_BI_B, direction_I, i, t)
        return x[:, 1] - g.readout_line_m

    lo, hi = t_star[i] - 5.0, t_star[i] + 5.0
    assert np.all(x3(lo) < 0)
    assert np.all(x3(hi) > 0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = x3(mid) < 0
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    assert np.max(np.abs(r.truth.t_s - 0.5 * (lo + hi))) < TIME_TOL
    # the apparent-direction change moved the crossings by far more than the tolerance
    assert np.max(np.abs(r.truth.t_s - t_star[i])) > 1000 * TIME_TOL


@pytest.mark.parametrize(
    ("roll_arcsec", "readout_line_m"),
    [(60.0, None), (0.0, None), (-60.0, None), (0.0, 20e-3), (60.0, 20e-3)],
    ids=["theta=1'", "theta=0", "theta=-1'", "theta=0,off-centre", "theta=1',off-centre"],
)
def test_drift_equals_geometric_prediction(rng, roll_arcsec, readout_line_m):
    """drift ≈ N tan θ + N x2 (x3_mid + θ x2) / f²: the roll term plus the rotational field term."""
    th = roll_arcsec * ARCSEC
    g = TelescopeGeometry(ccd_roll_rad=th, readout_line_m=readout_line_m)
    scan = Scan()
    x2, _, _ = on_chip_x2(g, rng, 1000)
    t_star = rng.uniform(0.0, 1000.0, 1000)
    r = register(g, scan, stars_crossing(g, scan, identity_quat(), x2, t_star), t_star)
    x2 = x2[r.star_index]
    N, f = g.tdi_stages, g.focal_length_m
    x3_mid = g.readout_line_m - 0.5 * g.tdi_length_m
    predicted = N * np.tan(th) + N * x2 * (x3_mid + th * x2) / f**2
    np.testing.assert_allclose(r.truth.drift_px, predicted, rtol=0, atol=DRIFT_TOL)
    if th == 0 and readout_line_m is None:
        assert np.max(np.abs(r.truth.drift_px)) < DRIFT_TOL  # centred zone: no first-order field term
    # the accumulation lasts N line periods (the line rate is matched to the scan)
    acc = r.truth.t_s - r.truth.t_enter_s
    np.testing.assert_allclose(acc, N * g.line_period_s, rtol=1e-3)


def test_noise_statistics(rng):
    noise = CentroidNoise(sigma_ref_arcsec=0.3, ref_magnitude=9.0, drift_sigma_ref_px=0.02)
    g = TelescopeGeometry(noise=noise, chip_columns=(10000,), chip_gap_m=0.0)
    scan = Scan()
    n = 100_000
    x2 = rng.uniform(-0.04, 0.04, n)
    t_star = rng.uniform(0.0, 1000.0, n)
    mag = np.where(np.arange(n) % 2 == 0, 7.0, 9.4)
    u_I = stars_crossing(g, scan, identity_quat(), x2, t_star)
    r = register(g, scan, u_I, t_star, mag=mag, seed=7)
    assert len(r) == n
    m = r.truth.magnitude
    q_BI, w_BI = scan.q_BI, scan.omega_BI_B
    _, xd = image_on_ccd(g, identity_quat(), q_BI, w_BI, constant(u_I), r.star_index, r.truth.t_s)
    f, p = g.focal_length_m, g.pixel_pitch_m
    for mk in (7.0, 9.4):
        s = m == mk
        sig = 0.3 * ARCSEC * 10 ** (0.2 * (mk - 9.0))
        checks = {
            "time": ((r.t_s - r.truth.t_s) * xd[:, 1] / f, sig),
            "column": ((r.column_px - r.truth.column_px) * p / f, sig),
            "drift": (r.drift_px - r.truth.drift_px, 0.02 * 10 ** (0.2 * (mk - 9.0))),
            "magnitude": (r.magnitude - r.truth.magnitude, 0.05),
        }
        for name, (err, expected) in checks.items():
            e = err[s]
            assert np.std(e) == pytest.approx(expected, rel=0.03), name
            assert abs(np.mean(e)) < 5 * expected / np.sqrt(e.size), name


def test_cover_schedule(rng):
    g = TelescopeGeometry()
    scan = Scan()
    T = g.tdi_stages * g.line_period_s  # ~1.1 s accumulation
    t_star = np.array([50.0, 100.0 + 0.5 * T, 200.0, 450.0 + 1.5 * T, 450.0 + 0.5 * T, 99.99, 549.0])
    x2 = np.full(t_star.size, 1e-3)
    u_I = stars_crossing(g, scan, identity_quat(), x2, t_star)
    r = register(g, scan, u_I, t_star, cover_open=[(0.0, 100.0), (450.0, 550.0)])
    np.testing.assert_array_equal(np.sort(r.star_index), [0, 3, 5, 6])
    assert r.lost["cover_closed"] == 3
    assert np.all(r.truth.t_enter_s >= 0.0)
    closed = register(g, scan, u_I, t_star, cover_open=[])
    assert len(closed) == 0
    assert closed.lost["cover_closed"] == t_star.size


def test_losses_are_counted_by_reason(rng):
    g = TelescopeGeometry()
    scan = Scan()
    starts, ends = g.chip_starts_m, g.chip_ends_m
    x2 = np.array(
        [
            0.5 * (ends[0] + starts[1]),  # gap
            0.5 * (ends[3] + starts[4]),  # gap
            ends[1] - 0.1 * g.pixel_pitch_m,  # last column of chip 1: registered
            starts[0] - 1e-4,  # off the line
            ends[-1] + 1e-4,  # off the line
            0.0,  # fainter than the limit
            0.02,  # registered
            0.02,  # crossing outside the search interval
        ]
    )
    t_star = np.linspace(10.0, 90.0, x2.size)
    mag = np.full(x2.size, 8.0)
    mag[5] = 9.6
    t_guess = t_star.copy()
    t_guess[7] += 100.0
    u_I = stars_crossing(g, scan, identity_quat(), x2, t_star)
    r = register(g, scan, u_I, t_guess, mag=mag, search_halfwidth_s=30.0)
    assert r.lost == {"below_limit": 1, "no_crossing": 1, "off_chip": 2, "gap": 2, "cover_closed": 0}
    assert set(r.lost) == set(LOSS_REASONS)
    assert r.n_candidates == len(r) + sum(r.lost.values())
    np.testing.assert_array_equal(np.sort(r.star_index), [2, 6])
    np.testing.assert_array_equal(r.chip[np.argsort(r.star_index)], [1, 3])
    assert pixel_from_ccd(g, np.array([ends[1] - 0.1 * g.pixel_pitch_m, 0.0])).column_px == pytest.approx(
        2047.4
    )


def test_star_behind_or_against_transfer_is_no_crossing():
    g = TelescopeGeometry()
    scan = Scan()
    u_I = stars_crossing(g, scan, identity_quat(), np.array([0.0, 0.0]), np.array([50.0, 50.0]))
    u_I[1] = -u_I[1]  # behind the telescope
    r = register(g, scan, u_I, np.array([50.0, 50.0]))
    assert len(r) == 1
    assert r.lost["no_crossing"] == 1

    class Reverse(Scan):  # scanning backwards: images move against the charge transfer
        def q_BI(self, t):
            return super().q_BI(-np.asarray(t, dtype=float))

        def omega_BI_B(self, t):
            return -super().omega_BI_B(-np.asarray(t, dtype=float))

    back = Reverse()
    u_I = stars_crossing(g, back, identity_quat(), np.array([0.0]), np.array([50.0]))
    r = register(g, back, u_I, np.array([50.0]))
    assert len(r) == 0
    assert r.lost["no_crossing"] == 1


def test_reproducible_and_noise_independent_of_losses(rng):
    g = TelescopeGeometry()
    scan = Scan()
    x2, _, _ = on_chip_x2(g, rng, 100)
    t_star = rng.uniform(0, 1000, 100)
    u_I = stars_crossing(g, scan, identity_quat(), x2, t_star)
    a = register(g, scan, u_I, t_star, seed=3)
    b = register(g, scan, u_I, t_star, seed=3)
    np.testing.assert_array_equal(a.t_s, b.t_s)
    np.testing.assert_array_equal(a.column_px, b.column_px)
    mag = np.full(100, 8.0)
    mag[::2] = 10.0  # lose half: the others keep their noise draws
    c = register(g, scan, u_I, t_star, seed=3, mag=mag)
    keep = np.isin(a.star_index, c.star_index)
    np.testing.assert_array_equal(np.sort(a.column_px[keep]), np.sort(c.column_px))


def test_input_validation():
    g = TelescopeGeometry()
    scan = Scan()
    u_I = stars_crossing(g, scan, identity_quat(), np.array([0.0]), np.array([50.0]))
    with pytest.raises(InputError, match="Generator"):
        register_transits(
            g, identity_quat(), scan.q_BI, scan.omega_BI_B, constant(u_I), [8.0], [0], [50.0], rng=1
        )
    with pytest.raises(InputError, match="one shape"):
        register(g, scan, u_I, np.array([50.0, 60.0]), mag=np.array([8.0]))
    with pytest.raises(InputError, match="cover_open"):
        register(g, scan, u_I, np.array([50.0]), cover_open=[(10.0, 5.0)])
