"""Synthetic faint stars: counts and magnitudes follow the star-count law; labelled synthetic."""

import numpy as np
import pytest

from boresight.simulation import parse_scenario, simulate
from boresight.simulation.faint_stars import (
    COUNTS_PER_DEG2,
    SYNTHETIC_ID_BASE,
    cumulative_counts_per_deg2,
    galactic_latitude,
    is_synthetic,
    local_density_factor,
    synthetic_faint_stars,
)


def _cap(rng, n, half=0.08726646259971647):  # 5° [rad]
    """Uniform directions in a polar cap of half-angle ``half`` about +z."""
    z = rng.uniform(np.cos(half), 1.0, size=n)
    phi = rng.uniform(0.0, 2 * np.pi, size=n)
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


def test_law_matches_its_table():
    assert cumulative_counts_per_deg2(10.0) == pytest.approx(COUNTS_PER_DEG2[4])
    slope = np.log10(cumulative_counts_per_deg2(12.0) / cumulative_counts_per_deg2(10.0)) / 2.0
    assert 0.4 < slope < 0.5  # the "0.4-ish" slope of [BS1980]-type models


def test_counts_and_magnitudes_follow_the_law():
    area = 2 * np.pi * (1 - np.cos(np.deg2rad(5.0)))
    factor = 1.7
    counts, mags = [], []
    for seed in range(20):
        cat, expected = synthetic_faint_stars(
            np.random.default_rng(seed), _cap, area, factor, mag_min=10.0, mag_max=12.0
        )
        counts.append(len(cat))
        mags.append(cat.mag)
    law = (
        factor
        * (cumulative_counts_per_deg2(12.0) - cumulative_counts_per_deg2(10.0))
        * area
        * (180 / np.pi) ** 2
    )
    assert expected == pytest.approx(law)
    assert abs(np.mean(counts) - law) < 4 * np.sqrt(law / len(counts))
    m = np.concatenate(mags)
    frac_11 = np.mean(m <= 11.0)
    want = (cumulative_counts_per_deg2(11.0) - cumulative_counts_per_deg2(10.0)) / (
        cumulative_counts_per_deg2(12.0) - cumulative_counts_per_deg2(10.0)
    )
    assert frac_11 == pytest.approx(want, abs=4 * np.sqrt(want * (1 - want) / m.size))
    assert np.all((m > 10.0) & (m <= 12.0))
    assert np.all(is_synthetic(cat.ids))
    assert cat.ids[0] == SYNTHETIC_ID_BASE
    assert "synthetic" in cat.name
    assert cat.n_pm_unknown == len(cat)


def test_density_factor_and_latitude():
    assert local_density_factor(59, 10.0) == pytest.approx(59 / (5.9035 * 10.0), rel=1e-3)
    assert local_density_factor(0, 10.0) > 0
    b = galactic_latitude(np.array([[0.0, 0.0, 1.0]]))  # the north celestial pole is at b = 27.13°
    assert np.rad2deg(b[0]) == pytest.approx(27.128, abs=0.01)


def test_simulation_with_faint_extension_writes_and_sees_synthetic_stars(tmp_path):
    sc = parse_scenario(
        "[scan]\nduration_s = 200.0\nreference_time_s = 100.0\n[cover]\nopen_s = [[0.0, 200.0]]\n"
        "[telescope]\nmag_limit = 11.5\n[catalog]\nfaint_extension = true\nfaint_mag_limit = 11.5\n"
    )
    r = simulate(sc)
    synth = is_synthetic(r.sky.ids)
    assert r.info["n_synthetic"] == synth.sum() > 0
    assert abs(r.info["n_synthetic"] - r.info["synthetic_expected"]) < 5 * np.sqrt(
        r.info["synthetic_expected"]
    )
    assert np.any(synth[r.registrations.star_index])  # the telescope registered synthetic stars
    assert "synthetic" in r.catalog.name
