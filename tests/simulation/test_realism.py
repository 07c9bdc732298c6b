"""The realistic world: appended seed roles, tracker slow errors and time tags per head, true star motion."""

import math

import numpy as np
import pytest

from boresight.instruments import FieldOfViewError, PeriodicError, SlowErrorSum
from boresight.simulation import parse_scenario
from boresight.simulation.world import _ROLES, _generators, build_world
from tests._scenarios import SMALL

TRACKERS = """
[noise]
tracker_thermal_amplitude_arcsec = 1.5
tracker_fov_error_arcsec = 1.0
[star_trackers]
time_tag_sigma_ms = 0.2
time_tag_common_sigma_ms = 1.0
"""

_OLD_ROLES = (
    "mounts",
    "residual",
    "trackers",
    "telescope",
    "faint",
    "faults",
    "catalog_faults",
    "pass_points",
    "pass_trackers",
    "pass_telescope",
)


def _add(text, extra):
    """SMALL with the ``[section]`` tables of ``extra`` (a section may already be in SMALL)."""
    return text + "\n" + extra


def test_new_roles_are_appended_so_every_earlier_stream_is_unchanged():
    assert _ROLES[: len(_OLD_ROLES)] == _OLD_ROLES
    assert _ROLES[len(_OLD_ROLES) :] == ("true_motion", "slow_errors", "time_tags")
    for seed in (0, 7, 20260320):
        old = np.random.SeedSequence(seed).spawn(len(_OLD_ROLES))
        new = _generators(seed)
        for role, child in zip(_OLD_ROLES, old, strict=True):
            want = np.random.Generator(np.random.PCG64(child)).standard_normal(8)
            np.testing.assert_array_equal(new[role].standard_normal(8), want, err_msg=role)


def test_keys_off_leave_the_heads_as_before():
    w = build_world(parse_scenario(SMALL))
    for h in w.cluster.heads:
        assert h.slow_error is None
        assert h.time_tag_offset_s == 0.0
    gm = build_world(parse_scenario(SMALL + '[noise]\ntracker_slow_error = "gauss-markov"\n'))
    assert {type(h.slow_error).__name__ for h in gm.cluster.heads} == {"GaussMarkovError"}


def test_thermal_fov_and_time_tags_per_head():
    sc = parse_scenario(_add(SMALL, TRACKERS))
    w = build_world(sc)
    phases, fields = set(), []
    for h in w.cluster.heads:
        assert isinstance(h.slow_error, SlowErrorSum)
        thermal, fov = h.slow_error.terms
        assert isinstance(thermal, PeriodicError)
        assert isinstance(fov, FieldOfViewError)
        assert thermal.amplitude_arcsec == (1.5, 1.5, 1.5)
        assert thermal.period_s == pytest.approx(w.orbit.period_s)  # default: the orbit's period
        assert fov.sigma_arcsec == (1.0, 1.0, 1.0)
        assert fov.correlation_deg == 10.0
        phases.add(thermal.phase_deg)
        fields.append(fov.phases)
    assert len(phases) == 4  # drawn per head
    assert not np.array_equal(fields[0], fields[1])
    off = np.array([h.time_tag_offset_s for h in w.cluster.heads])
    # one common draw and one per head, from the time_tags role (module docstring of tracker_realism)
    g = _generators(7)["time_tags"]
    common = g.standard_normal() * 1.0
    own = g.standard_normal(4) * 0.2
    np.testing.assert_allclose(off, (common + own) * 1e-3, rtol=0, atol=1e-18)
    # explicit fault offsets are added to the drawn ones
    faults = _add(SMALL, TRACKERS + "[faults]\ntime_tag_offset_ms = [0.0, 10.0, -5.0, 2.0]\n")
    w2 = build_world(parse_scenario(faults))
    off2 = np.array([h.time_tag_offset_s for h in w2.cluster.heads])
    np.testing.assert_allclose(off2 - off, [0.0, 0.010, -0.005, 0.002], atol=1e-15)
    # the mounts and the residual motion do not move when the new terms are switched on
    w0 = build_world(parse_scenario(SMALL))
    np.testing.assert_array_equal(w.mount_errors_T, w0.mount_errors_T)
    np.testing.assert_array_equal(w.motion.q_BI(np.array([0.0, 50.0])), w0.motion.q_BI(np.array([0.0, 50.0])))


def test_explicit_thermal_period_and_fov_correlation():
    text = _add(
        SMALL,
        "[noise]\ntracker_thermal_amplitude_arcsec = 2.0\ntracker_thermal_period_s = 3000.0\n"
        "tracker_fov_error_arcsec = 0.5\ntracker_fov_correlation_deg = 15.0\n",
    )
    w = build_world(parse_scenario(text))
    thermal, fov = w.cluster.heads[0].slow_error.terms
    assert thermal.period_s == 3000.0
    assert fov.correlation_deg == 15.0
    assert math.isclose(fov.sigma_arcsec[0], 0.5)


def test_new_keys_are_validated():
    from boresight.errors import ParseError

    with pytest.raises(ParseError, match="did you mean time_tag_sigma_ms"):
        parse_scenario("[star_trackers]\ntime_tag_sigma = 1.0\n")
    with pytest.raises(ParseError, match="out of range"):
        parse_scenario("[noise]\ntracker_fov_error_arcsec = -1.0\n")
    with pytest.raises(ParseError, match="expected one of"):
        parse_scenario('[catalog]\ntrue_motion = "gaia"\n')


def test_without_reference_world_switches_the_built_in_scenarios_back():
    from boresight.simulation import load_scenario
    from boresight.simulation.scenario_schema import REFERENCE_WORLD_KEYS, without_reference_world

    default = parse_scenario("")
    for name in ("paper-acac", "paper-earth-polygon"):
        on = load_scenario(name)
        off = parse_scenario(without_reference_world(on.text))
        for path in REFERENCE_WORLD_KEYS:
            section, key = path.split(".")
            assert getattr(getattr(on, section), key) != getattr(getattr(default, section), key), path
            assert getattr(getattr(off, section), key) == getattr(getattr(default, section), key), path
        # nothing else changes: the same sections once those keys are set back
        for section in ("orbit", "scan", "cover", "telescope", "truth", "faults", "polygon"):
            assert getattr(off, section) == getattr(on, section), section
        assert len(off.text.splitlines()) == len(on.text.splitlines())
    assert without_reference_world(SMALL) == SMALL


def test_independent_bound_models_the_field_of_view_term_as_its_gaussian_field():
    """fisher_measurements.slow_error_blocks: the whitened Nyström columns reproduce the field's
    covariance σ² exp(−|a − a'|² / (2 L²)) over a head's boresight path; a sum gives its terms' columns."""
    from boresight.constants import ARCSEC, DEG
    from boresight.simulation.fisher_measurements import TrackerJacobian, slow_error_blocks

    n = 200
    ang = np.linspace(0.0, 15.0 * DEG, n)  # a boresight sweeping 15° (1.5 correlation lengths)
    a_I = np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1)
    t = np.linspace(0.0, 1000.0, n)
    fov = FieldOfViewError.draw(np.random.default_rng(0), (0.0, 1.0, 2.0), 10.0)

    def blocks(err):
        trk = TrackerJacobian(
            H_beta=None, H_mount=None, H_dt=None, sigma=np.ones(3 * n), head=np.zeros(n, dtype=int),
            t_s=t, slow=((0, np.arange(3 * n), t, err, a_I),),
        )  # fmt: skip
        return slow_error_blocks(trk)

    _, (H, P) = blocks(fov)
    assert np.all(P == 1.0)
    H = H.toarray()
    d2 = np.sum((a_I[:, None] - a_I[None]) ** 2, axis=-1)
    for axis, sigma in ((1, 1.0), (2, 2.0)):
        Ha = H[axis::3]
        cov = (sigma * ARCSEC) ** 2 * np.exp(-0.5 * d2 / (10.0 * DEG) ** 2)
        assert np.max(np.abs(Ha @ Ha.T - cov)) < 1e-6 * (sigma * ARCSEC) ** 2
    assert not np.any(H[0::3])  # σ = 0 on a_p: no column touches it
    thermal = PeriodicError(1.5, 5640.0)
    _, (Hs, _) = blocks(SlowErrorSum((thermal, fov)))
    assert Hs.shape[1] == H.shape[1] + 6  # cos/sin per axis of the thermal term, then the field
