"""Star identification of TDI transits (stage 3 of the calibration): consensus lock-in, χ² gate,
ambiguity, accounting.

Synthetic transits come from :func:`boresight.instruments.register_transits` on the real Gaia catalog
(G ≤ 9.5) in the strip swept by a constant pitch rate of 0.015°/s, with apparent directions
(aberration for Earth + a 475 km orbit) on both sides, a true alignment off nominal by arcminutes, a CCD
roll of 1 arcmin and a smooth 1" (1σ per axis) error on the cluster attitude given to the identifier.
"""

import functools

import numpy as np
import pytest

from boresight.attitude import compose, conj, quat_from_rotvec, rotate, rotvec_from_quat
from boresight.calibration.star_id import identify_stars
from boresight.calibration.star_results import MATCHED, REJECTION_REASONS, StarIdConfig
from boresight.constants import ARCSEC, DEG
from boresight.errors import GeometryWarning
from boresight.frames import Epoch, KeplerOrbit
from boresight.instruments import Q_VS0, TelescopeGeometry, register_transits
from boresight.sky import apparent_directions_per_star, load_default_catalog
from boresight.sky.catalog import Catalog

ARCMIN = 60.0 * ARCSEC
RATE = 0.015 * DEG  # rad/s about b2
ATT_SIGMA = 1.0 * ARCSEC  # 1σ per axis of the cluster attitude error given to the identifier
Q_AB = quat_from_rotvec(np.array([0.2, -0.4, 0.9]))  # cluster frame A in the body (any fixed rotation)
Q_BI0 = quat_from_rotvec(np.array([0.3, -1.1, 0.7]))  # start attitude
Q_VA_NOM = compose(Q_VS0, conj(Q_AB))  # S = B nominally: q_VA = q_VS0 ∘ q_SB ∘ q_BA
EPOCH = Epoch.from_iso("2026-03-20T00:00:00")


@functools.cache
def catalog():
    return load_default_catalog()


@functools.cache
def orbit():
    return KeplerOrbit.circular(EPOCH, 475e3)


def q_BI(t):
    t = np.asarray(t, dtype=np.float64)
    return compose(quat_from_rotvec(np.multiply.outer(t, [0.0, RATE, 0.0])), Q_BI0)


def omega_BI_B(t):
    return np.broadcast_to([0.0, RATE, 0.0], (*np.shape(t), 3)).copy()


class ClusterAttitude:
    """q_AI(t) = the true one with a smooth error of ATT_SIGMA rms per axis (sinusoids, seeded)."""

    def __init__(self, seed):
        g = np.random.default_rng(seed)
        self.period = g.uniform(30.0, 120.0, 3)
        self.phase = g.uniform(0.0, 2 * np.pi, 3)

    def __call__(self, t):
        t = np.asarray(t, dtype=np.float64)
        err = np.sqrt(2.0) * ATT_SIGMA * np.sin(2 * np.pi * t[:, None] / self.period + self.phase)
        return compose(quat_from_rotvec(err), compose(Q_AB, q_BI(t)))


def apparent(cat, idx, t):
    r, v = orbit().position_velocity_I(t)
    return apparent_directions_per_star(cat, np.asarray(idx), EPOCH, t, pos_I_m=r, vel_I_m_s=v).u_I


@functools.cache
def scenario(misalign_arcmin=(0.0, 2.0, -2.2), duration_s=6000.0, seed=7):
    """Registrations, the truth and the expected consensus correction δ_V (V axes) for one scan."""
    cat = catalog()
    tilt = np.asarray(misalign_arcmin) * ARCMIN  # rotation of S off nominal, S axes
    q_SB = quat_from_rotvec(tilt)
    geo = TelescopeGeometry(ccd_roll_rad=60.0 * ARCSEC)
    q_VA_true = compose(geo.q_VS, compose(q_SB, conj(Q_AB)))
    delta_V = rotvec_from_quat(compose(q_VA_true, conj(Q_VA_NOM)))
    # candidates: stars near the great circle swept by s1 (the pole is b2 in I)
    s1 = rotate(conj(q_BI(np.array([0.0, 1.0]))), np.array([[1.0, 0.0, 0.0]] * 2))
    pole = rotate(conj(q_BI(np.array([0.0]))), np.array([[0.0, 1.0, 0.0]]))[0]
    x1 = s1[0]
    x2 = np.cross(pole, x1)
    x2 *= np.sign(x2 @ (s1[1] - s1[0]))
    u = cat.u_I
    az = np.arctan2(u @ x2, u @ x1)
    t_guess = az / RATE
    cand = np.flatnonzero(
        (np.abs(u @ pole) < np.sin(0.8 * DEG))
        & (t_guess > -30.0)
        & (t_guess < duration_s + 30.0)
        & (cat.mag <= geo.magnitude_limit + 0.3)
    )
    reg = register_transits(
        geo, q_SB, q_BI, omega_BI_B, lambda i, t: apparent(cat, i, t), cat.mag[cand], cand, t_guess[cand],
        rng=np.random.default_rng(seed), cover_open=[(0.0, duration_s)],
    )  # fmt: skip
    return reg, delta_V


def run(reg, *, cat=None, q_VA_nominal=Q_VA_NOM, order=None, column_px=None, **kw):
    order = np.arange(len(reg)) if order is None else order
    col = reg.column_px if column_px is None else column_px
    return identify_stars(
        reg.t_s[order], reg.chip[order], col[order], reg.magnitude[order],
        geometry=TelescopeGeometry().nominal(), q_AI=ClusterAttitude(3), attitude_sigma=ATT_SIGMA,
        q_VA_nominal=q_VA_nominal, catalog=catalog() if cat is None else cat, epoch=EPOCH, orbit=orbit(),
        **kw,
    )  # fmt: skip


def accounting_ok(res):
    assert set(res.counts) == set(REJECTION_REASONS)
    assert res.n_in == res.n_matched + sum(res.counts.values())
    assert len(res.rejections) == res.n_in - res.n_matched
    for r in res.rejections:
        assert res.status[r.transit] == r.reason != MATCHED
        assert res.counts[r.reason] > 0
    by_reason = {k: sum(r.reason == k for r in res.rejections) for k in REJECTION_REASONS}
    assert by_reason == res.counts


def test_matches_at_3_arcmin(capsys):
    reg, delta_V = scenario()
    res = run(reg)
    accounting_ok(res)
    ok = res.matched
    wrong = ok & (res.catalog_index != reg.star_index)
    assert wrong.sum() == 0
    assert ok.mean() >= 0.99, res.counts
    assert len(reg) > 500
    # the consensus correction is the true misalignment, to a few arcsec (roll: weakly observed)
    err = res.delta_V - delta_V
    assert np.all(np.abs(err[1:]) < 2.0 * ARCSEC), err / ARCSEC
    assert abs(err[0]) < 60.0 * ARCSEC
    # matched residuals are at the noise level, and χ² has ~2 dof
    assert np.median(res.chi2[ok]) < 2.0
    np.testing.assert_allclose(
        np.linalg.norm(res.u_pred_I[ok] - res.u_star_I[ok], axis=1), 0, atol=8 * ARCSEC
    )
    with capsys.disabled():
        print(f"\n[star_id] 3': {len(reg)} transits, matched {ok.sum()}, counts {res.counts},"
              f" δ error {np.round(err / ARCSEC, 2)} arcsec, support {res.consensus_support}")  # fmt: skip


@pytest.mark.parametrize(
    "misalign",
    [(3.0, 5.0, -6.0), (-6.0, -8.0, 0.0), (0.0, 5.7, 5.7), (3.0, 12.7, -12.7)],
    ids=["8'", "8' roll -6'", "8' diagonal", "18' (near the 20' search radius)"],
)
def test_lock_in_from_8_arcmin(misalign):
    """Rotation of S off nominal (roll, tilt2, tilt3) [arcmin]; the a-priori σ is 5' per axis (search 20')."""
    reg, delta_V = scenario(misalign)
    res = run(reg)
    accounting_ok(res)
    assert res.consensus_ok
    assert np.all(res.catalog_index[res.matched] == reg.star_index[res.matched])
    assert res.matched.mean() >= 0.99
    assert np.all(np.abs(res.delta_V - delta_V)[1:] < 3.0 * ARCSEC)


def test_beyond_search_radius_rejects_everything_without_acquisition():
    """A misalignment beyond the 4σ search (22.6' against a 5' σ), acquisition off: nothing matched."""
    reg, _ = scenario((0.0, 16.0, 16.0), duration_s=1500.0)
    with pytest.warns(GeometryWarning, match="no_consensus"):
        res = run(reg, config=StarIdConfig(acquisition=False))
    accounting_ok(res)
    assert not res.consensus_ok
    assert res.acquisition is None
    assert res.n_matched == 0
    assert res.counts["no_consensus"] == len(reg)


def test_beyond_search_radius_is_acquired():
    """The same run with the default config: the acquisition finds the alignment, no wrong star."""
    reg, delta_V = scenario((0.0, 16.0, 16.0), duration_s=1500.0)
    res = run(reg)
    accounting_ok(res)
    assert res.acquisition is not None
    assert res.acquisition.acquired, res.acquisition
    assert res.acquisition.trigger == "no_consensus"
    assert res.consensus_ok
    assert np.all(res.catalog_index[res.matched] == reg.star_index[res.matched])
    assert res.matched.mean() >= 0.98
    # once acquired, the decisions are those of a run whose nominal alignment were the true one
    good = run(reg, q_VA_nominal=compose(quat_from_rotvec(delta_V), Q_VA_NOM))
    assert good.acquisition is None
    np.testing.assert_array_equal(res.status, good.status)
    np.testing.assert_array_equal(res.catalog_index, good.catalog_index)
    # the correction is reported against the configured nominal alignment
    assert np.all(np.abs(res.delta_V - delta_V)[1:] < 3.0 * ARCSEC)
    assert any(w.startswith("acquisition (no consensus)") for w in res.warnings)


def inject(reg, rng, fraction=0.05):
    """Misidentification-prone transits of four kinds; returns the catalog, the columns and the kinds."""
    cat = catalog()
    n = len(reg)
    bad = np.sort(rng.choice(n, size=round(fraction * n), replace=False))
    kind = np.arange(bad.size) % 4
    col = reg.column_px.copy()
    px = TelescopeGeometry().pixel_pitch_m / TelescopeGeometry().focal_length_m  # rad per px
    # 0: the true star missing from the catalog
    # 1: direction off by 20-60" (cross-scan, a bad centroid)
    off = rng.uniform(20.0, 60.0, bad.size) * ARCSEC * rng.choice([-1, 1], bad.size)
    col[bad[kind == 1]] += off[kind == 1] / px
    # 2: a spurious companion within 0.5σ of the true star, similar magnitude (unresolvable: ambiguous)
    # 3: the true star missing and a spurious star of similar magnitude 20-60" away (the trap)
    remove = reg.star_index[bad[(kind == 0) | (kind == 3)]]
    keep = np.ones(len(cat), dtype=bool)
    keep[remove] = False
    rows = np.flatnonzero(keep)
    new_u, new_mag = [], []
    for k, d in ((2, rng.uniform(0.1, 0.5, bad.size) * ARCSEC), (3, np.abs(off))):
        for b, dist in zip(bad[kind == k], d[kind == k], strict=True):
            u = cat.u_I[reg.star_index[b]]
            perp = np.cross(u, rng.normal(size=3))
            perp /= np.linalg.norm(perp)
            new_u.append(np.cos(dist) * u + np.sin(dist) * perp)
            new_mag.append(cat.mag[reg.star_index[b]] + rng.uniform(-0.1, 0.1))
    sub = cat.select(rows)
    m = len(new_u)
    spurious = Catalog(
        u_I=np.array(new_u), mag=np.array(new_mag), pm_ra_cosdec_mas_yr=np.full(m, np.nan),
        pm_dec_mas_yr=np.full(m, np.nan), parallax_mas=np.full(m, np.nan), ids=-1 - np.arange(m),
        epoch_jyear=cat.epoch_jyear, mag_band=cat.mag_band,
    )  # fmt: skip
    merged = Catalog(
        u_I=np.concatenate([sub.u_I, spurious.u_I]), mag=np.concatenate([sub.mag, spurious.mag]),
        pm_ra_cosdec_mas_yr=np.concatenate([sub.pm_ra_cosdec_mas_yr, spurious.pm_ra_cosdec_mas_yr]),
        pm_dec_mas_yr=np.concatenate([sub.pm_dec_mas_yr, spurious.pm_dec_mas_yr]),
        parallax_mas=np.concatenate([sub.parallax_mas, spurious.parallax_mas]),
        ids=np.concatenate([sub.ids, spurious.ids]), epoch_jyear=cat.epoch_jyear, mag_band=cat.mag_band,
    )  # fmt: skip
    # catalog rows of the true stars in the merged catalog (−1 if removed)
    new_row = np.full(len(cat), -1)
    new_row[rows] = np.arange(rows.size)
    return merged, col, bad, kind, new_row


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_injected_misidentifications_rejected(capsys, seed):
    """5 % bad transits (four kinds, see :func:`inject`): all rejected, none matched wrongly."""
    reg, _ = scenario()
    rng = np.random.default_rng(seed)
    cat, col, bad, kind, new_row = inject(reg, rng)
    res = run(reg, cat=cat, column_px=col)
    accounting_ok(res)
    is_bad = np.zeros(len(reg), dtype=bool)
    is_bad[bad] = True
    true_row = new_row[reg.star_index]
    wrong = res.matched & (res.catalog_index != true_row)
    assert wrong.sum() == 0
    detected = ~res.matched[bad]
    assert detected.mean() >= 0.99, [(k, res.status[b]) for b, k in zip(bad, kind, strict=True)]
    # false rejections among the good: against the clean run (whose few rejections are natural doubles)
    clean = run(reg)
    for r in clean.rejections:
        assert r.reason == "ambiguous"
        assert np.isfinite(clean.chi2_second[r.transit])
    raw_false = (~res.matched & ~is_bad).sum() / (~is_bad).sum()
    false_rej = (~res.matched & ~is_bad & clean.matched).sum() / (~is_bad).sum()
    assert false_rej <= 0.002
    # every rejection listed with a reason, and a residual and catalog star where there was a candidate
    for r in res.rejections:
        if r.reason in ("gated_out", "magnitude_mismatch", "ambiguous", "duplicate_claim"):
            assert np.all(np.isfinite(r.residual_V))
            assert np.isfinite(r.chi2)
            assert r.catalog_index >= 0
            assert r.catalog_id == cat.ids[r.catalog_index]
    # the σ level of the injected offsets (kinds 1 and 3) in units of the prediction σ
    sig = np.sqrt(np.median(res.cov_V[res.matched][:, 0, 0]))
    with capsys.disabled():
        reasons = {k: sorted({str(res.status[b]) for b in bad[kind == k]}) for k in range(4)}
        print(f"\n[star_id] injected {bad.size} bad of {len(reg)}: detected {detected.mean():.3f},"
              f" false rejections {false_rej:.4f} (with natural doubles {raw_false:.4f}),"
              f" reasons by kind {reasons},"
              f" offsets ≥ {20 * ARCSEC / sig:.0f}σ (σ_pred ≈ {sig / ARCSEC:.2f}\")")  # fmt: skip


@pytest.mark.parametrize(("k_sigma", "min_detected"), [(6.0, 0.90), (8.0, 0.99), (10.0, 0.999)])
def test_detection_against_offset_in_sigma(k_sigma, min_detected, capsys):
    """10 % of the transits moved by k σ_pred in a random direction: fraction rejected (gate 99.99 %)."""
    reg, _ = scenario()
    clean = run(reg)
    rng = np.random.default_rng(int(k_sigma))
    n = len(reg)
    bad = np.sort(rng.choice(np.flatnonzero(clean.matched), size=n // 10, replace=False))
    phi = rng.uniform(0.0, 2 * np.pi, bad.size)
    sig = np.sqrt(0.5 * np.trace(clean.cov_V[bad], axis1=1, axis2=2))
    px = TelescopeGeometry().pixel_pitch_m / TelescopeGeometry().focal_length_m
    col, t = reg.column_px.copy(), reg.t_s.copy()
    col[bad] += k_sigma * sig * np.cos(phi) / px
    t[bad] += k_sigma * sig * np.sin(phi) / RATE
    res = identify_stars(
        t, reg.chip, col, reg.magnitude, geometry=TelescopeGeometry().nominal(), q_AI=ClusterAttitude(3),
        attitude_sigma=ATT_SIGMA, q_VA_nominal=Q_VA_NOM, catalog=catalog(), epoch=EPOCH, orbit=orbit(),
    )  # fmt: skip
    accounting_ok(res)
    detected = float(np.mean(~res.matched[bad]))
    assert np.all(res.catalog_index[res.matched] == reg.star_index[res.matched])
    with capsys.disabled():
        print(f"\n[star_id] offset {k_sigma:.0f}σ: {detected:.4f} of {bad.size} rejected")
    assert detected >= min_detected


def test_shuffled_input_gives_identical_results():
    reg, _ = scenario(duration_s=1500.0)
    a = run(reg)
    perm = np.random.default_rng(5).permutation(len(reg))
    b = run(reg, order=perm)
    for name in ("status", "catalog_index", "residual_V", "chi2", "cov_V", "u_V", "u_pred_I", "u_star_I"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name)[perm], err_msg=name)
    np.testing.assert_array_equal(a.q_VA_consensus, b.q_VA_consensus)
    np.testing.assert_array_equal(a.cov_delta_V, b.cov_delta_V)
    assert a.counts == b.counts
    assert sorted((perm[r.transit], r.reason) for r in b.rejections) == sorted(
        (r.transit, r.reason) for r in a.rejections
    )


def test_observer_state_once_per_transit_is_identical_to_per_pair(monkeypatch):
    """The candidate search evaluates the observer state once per transit; per (transit, star) pair
    (orbit state, erfa dtdb and epv00 at each pair's time) every number comes out the same."""
    from boresight.calibration import star_candidates

    reg, _ = scenario()
    res = run(reg)
    calls = []

    def per_pair(self, cat, stars, transits):
        calls.append(len(stars))
        r, v = (np.asarray(a)[transits] for a in orbit().position_velocity_I(self.t))
        t = self.t[transits]
        return apparent_directions_per_star(cat, stars, EPOCH, t, pos_I_m=r, vel_I_m_s=v).u_I

    monkeypatch.setattr(star_candidates.TransitObserver, "apparent", per_pair)
    ref = run(reg)
    assert len(calls) == 2  # the candidates and the matched stars
    assert calls[0] > len(reg)  # several candidates per transit: the per-pair route repeats states
    for name in ("status", "catalog_index", "counts", "n_matched", "iterations", "consensus_support"):
        assert np.array_equal(getattr(res, name), getattr(ref, name)), name
    for name in ("residual_V", "chi2", "chi2_second", "cov_V", "u_pred_I", "u_star_I", "q_VA_consensus",
                 "delta_V", "cov_delta_V"):  # fmt: skip
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name), err_msg=name)
    assert res.rejections == ref.rejections


def test_no_attitude_and_no_candidate_are_accounted():
    reg, _ = scenario(duration_s=1500.0)

    class Gappy(ClusterAttitude):
        def __call__(self, t):
            t = np.asarray(t, dtype=np.float64)
            if np.any((t > 600.0) & (t < 700.0)):
                from boresight.errors import DataRangeError

                raise DataRangeError("query inside a gap")
            return super().__call__(t)

    col = reg.column_px.copy()
    col[:3] += 3 * DEG / 2.25e-6  # 3° cross-scan, out of the strip
    strip_only = catalog().select(np.unique(reg.star_index))  # nothing of the catalog off the strip
    res = identify_stars(
        reg.t_s, reg.chip, col, reg.magnitude, geometry=TelescopeGeometry().nominal(), q_AI=Gappy(3),
        attitude_sigma=ATT_SIGMA, q_VA_nominal=Q_VA_NOM, catalog=strip_only, epoch=EPOCH, orbit=orbit(),
    )  # fmt: skip
    true_row = np.searchsorted(np.unique(reg.star_index), reg.star_index)
    assert np.all(res.catalog_index[res.matched] == true_row[res.matched])
    accounting_ok(res)
    gap = (reg.t_s > 600.0) & (reg.t_s < 700.0)
    assert np.all(res.status[gap] == "no_attitude")
    assert res.counts["no_attitude"] == gap.sum() > 0
    assert np.all(res.status[:3] == "no_candidate")
    assert res.matched[~gap].sum() >= 0.99 * (~gap).sum() - 3


def test_config_and_input_errors():
    from boresight.errors import InputError

    with pytest.raises(InputError, match=r"gate_probability must be in \(0, 1\)"):
        StarIdConfig(gate_probability=1.0)
    with pytest.raises(InputError, match="likelihood_ratio_min must be finite and ≥ 1"):
        StarIdConfig(likelihood_ratio_min=0.5)
    reg, _ = scenario(duration_s=1500.0)
    t = reg.t_s.copy()
    t[4] = np.nan
    with pytest.raises(InputError, match="transit 4"):
        identify_stars(
            t, reg.chip, reg.column_px, reg.magnitude, geometry=TelescopeGeometry().nominal(),
            q_AI=ClusterAttitude(3), attitude_sigma=ATT_SIGMA, q_VA_nominal=Q_VA_NOM, catalog=catalog(),
            epoch=EPOCH,
        )  # fmt: skip
    assert StarIdConfig().gate_chi2 == pytest.approx(18.4207, abs=1e-4)


def test_duplicate_claims_rejected():
    """A registration given twice (both claim one star, equally likely): both duplicate_claim."""
    reg, _ = scenario(duration_s=1500.0)
    k = np.r_[np.arange(len(reg)), 10]
    res = identify_stars(
        reg.t_s[k], reg.chip[k], reg.column_px[k], reg.magnitude[k], geometry=TelescopeGeometry().nominal(),
        q_AI=ClusterAttitude(3), attitude_sigma=ATT_SIGMA, q_VA_nominal=Q_VA_NOM, catalog=catalog(),
        epoch=EPOCH, orbit=orbit(),
    )  # fmt: skip
    accounting_ok(res)
    assert res.status[10] == res.status[-1] == "duplicate_claim"
    assert res.catalog_index[10] == res.catalog_index[-1] == reg.star_index[10]
    assert res.counts["duplicate_claim"] == 2
