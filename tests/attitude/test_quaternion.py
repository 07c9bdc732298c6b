"""The quaternion convention of docs/conventions.md, each identity a test, plus docs/reliability.md
§1-2, 4, 6, 22."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from boresight.attitude import (
    canonical,
    compose,
    conj,
    dcm_from_quat,
    identity_quat,
    make_continuous,
    normalize,
    quat_angle,
    quat_from_dcm,
    quat_from_rotvec,
    quat_mul,
    relative_angle,
    rotate,
    rotvec_from_quat,
)
from boresight.constants import ARCSEC, DEG
from boresight.errors import InputError
from tests.attitude.cases import hard_quats, hard_rotvecs, unit_vectors
from tests.conftest import random_quats

EPS = np.finfo(float).eps
ROUND_TRIP_TOL = 1e-13  # rad, docs/reliability.md, "Measured by the tests"


def skew(v):
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


finite = st.floats(-1.0, 1.0, allow_nan=False)
quat_strategy = (
    arrays(np.float64, 4, elements=finite)
    .filter(lambda q: np.linalg.norm(q) > 1e-3)
    .map(lambda q: q / np.linalg.norm(q))
)


def test_dcm_matches_the_stated_formula(rng):
    for q in random_quats(rng, 50):
        q0, v = q[0], q[1:]
        expected = (q0**2 - v @ v) * np.eye(3) + 2 * np.outer(v, v) - 2 * q0 * skew(v)
        np.testing.assert_allclose(dcm_from_quat(q), expected, atol=4 * EPS)


def test_passive_rotation_about_x_turns_the_frame():
    # The frame B is I turned by +30 deg about x: the I y-axis has a negative z component in B.
    C = dcm_from_quat(quat_from_rotvec([30 * DEG, 0, 0]))
    np.testing.assert_allclose(C @ [0, 1, 0], [0, np.cos(30 * DEG), -np.sin(30 * DEG)], atol=4 * EPS)


@given(quat_strategy, quat_strategy)
def test_compose_is_reading_order_dcm_product(a, b):
    np.testing.assert_allclose(
        dcm_from_quat(compose(a, b)), dcm_from_quat(a) @ dcm_from_quat(b), atol=8 * EPS
    )
    np.testing.assert_array_equal(compose(a, b), quat_mul(b, a))


@given(quat_strategy, quat_strategy, quat_strategy)
def test_hamilton_product_is_associative(a, b, c):
    np.testing.assert_allclose(quat_mul(quat_mul(a, b), c), quat_mul(a, quat_mul(b, c)), atol=8 * EPS)


@given(quat_strategy)
def test_conj_is_the_inverse(q):
    np.testing.assert_allclose(compose(q, conj(q)), [1, 0, 0, 0], atol=4 * EPS)
    np.testing.assert_allclose(dcm_from_quat(conj(q)), dcm_from_quat(q).T, atol=4 * EPS)


@given(quat_strategy, arrays(np.float64, 3, elements=st.floats(-10, 10)))
def test_rotate_equals_dcm_product(q, v):
    np.testing.assert_allclose(rotate(q, v), dcm_from_quat(q) @ v, atol=16 * EPS * (1 + np.abs(v).max()))


def test_dcm_is_orthonormal_with_unit_determinant(rng):
    q = hard_quats(rng)
    C = dcm_from_quat(q)
    np.testing.assert_allclose(np.swapaxes(C, -1, -2) @ C, np.broadcast_to(np.eye(3), C.shape), atol=8 * EPS)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=8 * EPS)


def test_round_trips_on_1e5_cases_within_1e_13_rad(rng):
    """docs/reliability.md, "Measured by the tests": ≥ 1e5 seeded cases incl. near 0 and near 180 deg,
    round trip ≤ 1e-13 rad."""
    q = np.vstack([hard_quats(rng, n_random=1000), random_quats(rng, 100_000)])
    assert len(q) >= 100_000
    err_dcm = relative_angle(quat_from_dcm(dcm_from_quat(q)), q)
    err_rotvec = relative_angle(quat_from_rotvec(rotvec_from_quat(q)), q)
    assert err_dcm.max() <= ROUND_TRIP_TOL
    assert err_rotvec.max() <= ROUND_TRIP_TOL


def test_rotvec_round_trip_including_near_pi(rng):
    phi = hard_rotvecs(rng)
    back = rotvec_from_quat(quat_from_rotvec(phi))
    # At exactly pi, phi and -phi are the same rotation: compare rotations, and vectors elsewhere.
    assert relative_angle(quat_from_rotvec(back), quat_from_rotvec(phi)).max() <= ROUND_TRIP_TOL
    inside = np.linalg.norm(phi, axis=-1) < np.pi - 1e-6
    np.testing.assert_allclose(back[inside], phi[inside], atol=ROUND_TRIP_TOL)
    np.testing.assert_allclose(
        np.linalg.norm(back, axis=-1), np.linalg.norm(phi, axis=-1), atol=ROUND_TRIP_TOL
    )


def test_small_angles_keep_full_relative_precision():
    phi = np.array([3e-13, -1e-13, 2e-13])
    np.testing.assert_allclose(rotvec_from_quat(quat_from_rotvec(phi)), phi, rtol=4 * EPS, atol=0)
    assert quat_angle(quat_from_rotvec(phi)) == pytest.approx(np.linalg.norm(phi), rel=4 * EPS)


def test_quat_angle_exact_at_pi():
    q = quat_from_rotvec([0, 0, np.pi])
    assert quat_angle(q) == pytest.approx(np.pi, abs=4 * EPS)


def test_quat_from_dcm_is_canonical_and_handles_180_about_each_axis():
    for axis in np.eye(3):
        C = dcm_from_quat(quat_from_rotvec(np.pi * axis))
        q = quat_from_dcm(C)
        assert q[0] >= 0
        np.testing.assert_allclose(dcm_from_quat(q), C, atol=4 * EPS)


def test_canonical_form(rng):
    q = np.vstack([-random_quats(rng, 10), [[0.0, -1.0, 0.0, 0.0]], [[0.0, 0.0, -0.6, 0.8]]])
    c = canonical(q)
    lead = np.where(c[:, 0] != 0, c[:, 0], np.where(c[:, 1] != 0, c[:, 1], c[:, 2]))
    assert np.all(lead > 0)
    np.testing.assert_allclose(np.abs(c), np.abs(q))


def test_identity_quat_shapes():
    np.testing.assert_array_equal(identity_quat(), [1, 0, 0, 0])
    assert identity_quat((2, 3)).shape == (2, 3, 4)
    assert identity_quat(5).shape == (5, 4)


# --- docs/reliability.md §1-2: NaN/Inf, zero norm, non-unit ----------------------------------------


def test_reliability_1_nan_quaternion_names_row_and_time():
    q = np.tile([1.0, 0, 0, 0], (5, 1))
    q[3, 2] = np.nan
    t = np.arange(5) * 0.125
    with pytest.raises(InputError, match=r"row 3 \(t = 0\.375000 s\)"):
        normalize(q, t=t)
    q[3, 2] = np.inf
    with pytest.raises(InputError, match="non-finite"):
        normalize(q, t=t)
    with pytest.raises(InputError, match="non-finite"):
        dcm_from_quat(q)


def test_reliability_2_zero_norm_is_an_error():
    q = np.array([[1.0, 0, 0, 0], [0, 0, 0, 0]])
    with pytest.raises(InputError, match=r"row 1 has zero norm"):
        normalize(q)


def test_reliability_2_small_deviation_renormalized_and_counted():
    q = np.array([[1.0, 0, 0, 0], [1.0 + 5e-6, 0, 0, 0], [1.0 + 5e-8, 0, 0, 0]])
    out, n = normalize(q, return_count=True)
    assert n == 1  # only the record beyond 1e-6 is counted; all come back unit
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=EPS)


def test_reliability_2_large_deviation_is_a_units_bug():
    with pytest.raises(InputError, match=r"norm 1\.01.*units"):
        normalize([[1.01, 0, 0, 0]])


def test_shape_error_says_expected_and_got():
    with pytest.raises(InputError, match=r"expected q of shape \(\.\.\., 4\), got \(3, 5\)"):
        normalize(np.ones((3, 5)))


# --- docs/reliability.md §4: sign continuity -------------------------------------------------------


def test_reliability_4_make_continuous_undoes_and_counts_flips(rng):
    t = np.arange(200) * 0.125
    q = quat_from_rotvec(np.outer(t, [0, 0.015 * DEG, 0]))
    flipped = q.copy()
    idx = rng.choice(200, size=100, replace=False)
    flipped[idx] *= -1
    out, n = make_continuous(flipped, return_count=True)
    np.testing.assert_allclose(out * np.sign(out[:1, :1]), q, atol=0)
    expected_changes = int(np.count_nonzero(np.diff(np.sign(flipped[:, 0]))))
    assert n == expected_changes


def test_make_continuous_along_a_later_axis():
    q = np.tile([1.0, 0, 0, 0], (3, 4, 1))
    q[:, 2] *= -1
    out = make_continuous(q, axis=1)
    assert np.all(out[..., 0] == 1.0)
    with pytest.raises(InputError, match="time series"):
        make_continuous([1.0, 0, 0, 0])


# --- docs/reliability.md §6: DCM orthogonality ------------------------------------------------------


def test_reliability_6_non_orthogonal_dcm_is_an_error():
    C = np.eye(3)
    C[0, 1] = 1e-4
    with pytest.raises(InputError, match=r"not a rotation matrix.*tolerance 1e-06"):
        quat_from_dcm(C)
    with pytest.raises(InputError, match="det"):
        quat_from_dcm(np.diag([1.0, 1.0, -1.0]))


def test_reliability_6_nearly_orthogonal_dcm_is_projected_and_counted(rng):
    q = random_quats(rng, 20)
    C = dcm_from_quat(q)
    C[5] += 3e-7 * rng.normal(size=(3, 3))
    out, n = quat_from_dcm(C, return_count=True)
    assert n == 1
    # the projection is the nearest rotation: the error stays at the size of the perturbation
    assert relative_angle(out[5], q[5]) < 3e-6
    np.testing.assert_allclose(
        relative_angle(np.delete(out, 5, 0), np.delete(q, 5, 0)), 0, atol=ROUND_TRIP_TOL
    )


# --- docs/reliability.md §22: float32 upcast --------------------------------------------------------


def test_reliability_22_float32_is_upcast(rng):
    q32 = random_quats(rng, 4).astype(np.float32)
    for out in (normalize(q32), dcm_from_quat(q32), quat_from_dcm(dcm_from_quat(q32).astype(np.float32))):
        assert out.dtype == np.float64
    v = unit_vectors(rng, 4).astype(np.float32)
    assert rotate(q32, v).dtype == np.float64
    assert rotvec_from_quat(q32).dtype == np.float64


def test_broadcasting_over_batch_axes(rng):
    a = random_quats(rng, 6).reshape(2, 3, 4)
    b = random_quats(rng, 3)
    out = compose(a, b)
    assert out.shape == (2, 3, 4)
    np.testing.assert_allclose(out[1, 2], compose(a[1, 2], b[2]), atol=0)
    assert relative_angle(a, a).max() < 1e-3 * ARCSEC


def _quat_mul_formula(p, q):
    """The vector formula ``(p0 q0 − p·q, p0 q + q0 p + p × q)``, the oracle of the column kernel."""
    p, q = np.broadcast_arrays(np.asarray(p, float), np.asarray(q, float))
    out = np.empty(p.shape)
    out[..., :1] = p[..., :1] * q[..., :1] - np.sum(p[..., 1:] * q[..., 1:], axis=-1, keepdims=True)
    out[..., 1:] = p[..., :1] * q[..., 1:] + q[..., :1] * p[..., 1:] + np.cross(p[..., 1:], q[..., 1:])
    return out


@pytest.mark.parametrize(
    ("shape_p", "shape_q"),
    [
        ((20_001, 4), (20_001, 4)),
        ((4,), (20_001, 4)),
        ((20_001, 4), (1, 4)),
        ((7, 1, 4), (1, 5, 4)),
        ((4,), (4,)),
    ],
)
def test_quat_mul_is_bitwise_the_vector_formula_in_blocks_and_broadcasts(rng, shape_p, shape_q):
    p, q = rng.normal(size=shape_p), rng.normal(size=shape_q)
    p.reshape(-1)[::7] = 0.0
    p.reshape(-1)[::11] *= -0.0  # signed zeros take the same path
    out = quat_mul(p, q)
    assert out.shape == np.broadcast_shapes(shape_p, shape_q)
    np.testing.assert_array_equal(out.view(np.int64), _quat_mul_formula(p, q).view(np.int64))


def test_quat_mul_names_a_non_finite_record_in_a_large_batch(rng):
    p = random_quats(rng, 30_000)
    q = random_quats(rng, 30_000)
    q[17_000, 2] = np.nan
    with pytest.raises(InputError, match=r"q has non-finite components at row 17000"):
        quat_mul(p, q)
    p[0, 0] = np.inf
    with pytest.raises(InputError, match=r"p has non-finite components at row 0"):
        quat_mul(p, q[0])
    with pytest.raises(InputError, match=r"do not broadcast"):
        quat_mul(p, q[:2])
    assert quat_mul(np.zeros((0, 4)), q[0]).shape == (0, 4)
    assert quat_mul(p[1:3].astype(np.float32), q[1]).dtype == np.float64
