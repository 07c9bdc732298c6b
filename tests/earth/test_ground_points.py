"""Ground reference points: apparent directions (light time, aberration), TDI registration."""

import numpy as np
import pytest

from boresight.constants import ARCSEC, SPEED_OF_LIGHT_M_S
from boresight.errors import InputError
from boresight.simulation.ground_points import (
    GROUND_LOSS_REASONS,
    ReferencePoints,
    _ground_state,
    register_ground_points,
)
from boresight.sky.ground_direction import ground_line_of_sight_I

from ._pass import EPOCH, polygon_pass


def _register(seed, **kw):
    orbit, geometry, _scan, _program, points, truth, t_guess = polygon_pass()
    reg = register_ground_points(
        geometry,
        truth.q_SI,
        truth.omega_SI_S,
        orbit,
        EPOCH,
        points,
        t_guess,
        rng=np.random.default_rng(seed),
        **kw,
    )
    return reg, (orbit, geometry, points, truth)


def test_duplicate_ids_refused():
    with pytest.raises(InputError, match="ids must be unique"):
        ReferencePoints(id=[1, 1], lat=[0.1, 0.2], lon=[0.0, 0.0], height=[0.0, 0.0])


def test_crossing_times_solved_to_a_microsecond():
    reg, (orbit, geometry, _points, truth) = _register(11, cloud_fraction=0.0)
    assert len(reg) > 40
    X_E = reg.truth.X_E
    state = _ground_state(geometry, truth.q_SI, truth.omega_SI_S, orbit, EPOCH, X_E, {})
    idx = np.arange(len(reg))
    x, xd = state(idx, reg.truth.t_s)
    dt = (x[:, 1] - geometry.readout_line_m) / xd[:, 1]
    assert np.max(np.abs(dt)) < 1e-6  # measured < 1e-9 s
    x_e, _ = state(idx, reg.truth.t_enter_s)
    dt_e = (x_e[:, 1] - (geometry.readout_line_m - geometry.tdi_length_m)) / xd[:, 1]
    assert np.max(np.abs(dt_e)) < 1e-6
    # the accumulation lasts N line periods: the image is matched to the charge transfer
    assert np.allclose(reg.truth.t_s - reg.truth.t_enter_s, geometry.tdi_stages * 0.25e-3, rtol=2e-3)


def test_drift_is_the_ccd_roll_plus_residual_motion():
    reg, (_, geometry, _, _) = _register(12)
    roll_px = geometry.tdi_stages * np.tan(geometry.ccd_roll_rad)  # 0.037 px for 60"
    # the programmed scan's own cross-column residual is ≤ 1.3e-3 px/stage (test_image_motion)
    assert np.all(np.abs(reg.truth.drift_px - roll_px) < 0.2)
    assert abs(np.median(reg.truth.drift_px) - roll_px) < 0.05


def test_losses_accounted_and_cloud_fraction():
    reg, (_, _, points, _) = _register(13, cloud_fraction=0.3)
    assert reg.n_candidates == len(points) == len(reg) + sum(reg.lost.values())
    assert set(reg.lost) == set(GROUND_LOSS_REASONS)
    n = len(points)
    assert abs(reg.lost["cloud"] - 0.3 * n) < 4 * np.sqrt(0.3 * 0.7 * n)
    all_cloud, _ = _register(13, cloud_fraction=1.0)
    assert len(all_cloud) == 0
    assert all_cloud.lost["cloud"] == n


def test_noise_sizes():
    clean, _ = _register(14, sigma_arcsec=0.0, drift_sigma_px=0.0)
    noisy, (_, geometry, _, _) = _register(14, sigma_arcsec=0.3)
    assert np.array_equal(clean.point_index, clean.point_index)
    assert np.allclose(clean.t_s, clean.truth.t_s, rtol=0, atol=0)
    col = noisy.column_px - noisy.truth.column_px
    sigma_px = 0.3 * ARCSEC * geometry.focal_length_m / geometry.pixel_pitch_m
    assert 0.6 < np.std(col) / sigma_px < 1.4
    img_rate = geometry.pixel_pitch_m / 0.25e-3 / geometry.focal_length_m  # rad/s along columns
    assert 0.6 < np.std((noisy.t_s - noisy.truth.t_s) * img_rate) / (0.3 * ARCSEC) < 1.4


def test_light_time_and_aberration_sizes():
    orbit, _, scan, _program, points, _, _ = polygon_pass()
    t = np.full(len(points), scan.t_start_s + 10.0)
    r_I, v_I = orbit.position_velocity_I(t)
    X_E = points.r_E()
    full, ud, D = ground_line_of_sight_I(EPOCH, t, X_E, r_I, v_I)
    no_lt, _, _ = ground_line_of_sight_I(EPOCH, t, X_E, r_I, v_I, light_time=False)
    no_ab, _, _ = ground_line_of_sight_I(EPOCH, t, X_E, r_I, v_I, aberration=False)
    ab = np.linalg.norm(np.cross(full, no_ab), axis=-1)
    expect_ab = np.linalg.norm(np.cross(no_ab, v_I), axis=-1) / SPEED_OF_LIGHT_M_S
    assert np.allclose(ab, expect_ab, rtol=1e-3)
    assert np.all((ab > 4.5 * ARCSEC) & (ab < 5.5 * ARCSEC))
    assert np.all((ab * D > 10.0) & (ab * D < 13.0))  # metres on the ground at 475-490 km
    lt = np.linalg.norm(np.cross(no_lt, full), axis=-1)
    # the point moves with the Earth (|ω⊕ × X| ≈ 250 m/s at 57°N) during τ = D/c ≈ 1.6 ms: ~0.4 m
    omega_r = 7.292115e-5 * np.linalg.norm(X_E[:, :2], axis=-1)
    assert np.all(lt * D < 1.05 * omega_r * D / SPEED_OF_LIGHT_M_S)
    assert np.all(lt * D > 0.1)
    # u̇ is ⟂ the geometric direction, which is one aberration (2.5e-5 rad) from the apparent one
    assert np.all(np.abs(np.sum(ud * full, axis=-1)) < 3e-5 * np.linalg.norm(ud, axis=-1))


def test_registration_input_errors():
    orbit, geometry, _, _, points, truth, t_guess = polygon_pass()
    with pytest.raises(InputError, match=r"rng must be a seeded numpy\.random\.Generator"):
        register_ground_points(geometry, truth.q_SI, truth.omega_SI_S, orbit, EPOCH, points, t_guess, rng=1)
    with pytest.raises(InputError, match=r"expected t_guess of shape \(60,\)"):
        register_ground_points(
            geometry,
            truth.q_SI,
            truth.omega_SI_S,
            orbit,
            EPOCH,
            points,
            t_guess[:3],
            rng=np.random.default_rng(0),
        )
