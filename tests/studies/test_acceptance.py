"""Seeded acceptance tests of the paper's qualitative results and of the covariance consistency.

Each runs a shipped or inline study of the fast synthetic model (:mod:`boresight.studies.fastsim`)
on 2 local processes; measured wall times on the shared 2-core machine are in the docstrings.
Nothing here is tuned: a bound that fails is reported, not adjusted.
"""

import pathlib
import textwrap

import numpy as np
import pytest

from boresight.studies import load_results, run_study
from boresight.studies.figures import fig3_table, fig5_table, nees_summary

STUDIES = pathlib.Path(__file__).resolve().parents[2] / "studies"


@pytest.mark.slow
def test_paper_fig3_window_error_vs_stars(tmp_path):
    """[SB] Fig. 3 (studies/paper-fig3.toml, 15 n x 20 runs, ~30 s): δφe falls ~1/√n, ~10 stars give
    tenths of an arcsec (here hundredths: 0.3" centroids), δφx a dozen or more times δφe."""
    s = run_study(STUDIES / "paper-fig3.toml", tmp_path / "fig3", workers=2, progress=False)
    assert s.n_failed == 0
    t = fig3_table(load_results(tmp_path / "fig3"))
    n = np.array(t["n"], dtype=float)
    tilt, twist = np.array(t["tilt_qmd"]), np.array(t["twist_qmd"])
    assert list(n) == list(range(3, 32, 2))
    slope = np.polyfit(np.log(n[n >= 5]), np.log(tilt[n >= 5]), 1)[0]
    assert -0.6 < slope < -0.4  # measured -0.52
    assert tilt[n == 11][0] < 0.3  # arcsec, "tenths of an arcsec" with ~10 stars (measured 0.089")
    assert np.all(twist >= 12 * tilt)  # a dozen or more (1.3° field: ~100x, measured 98-122)
    # the Monte Carlo agrees with the reported σ and the bound (1.3° field, centroid noise only)
    np.testing.assert_allclose(tilt[n >= 5], np.array(t["tilt_crlb"])[n >= 5], rtol=0.15)
    np.testing.assert_allclose(twist[n >= 5], np.array(t["twist_crlb"])[n >= 5], rtol=0.15)
    np.testing.assert_allclose(t["tilt_sigma"], t["tilt_crlb"], rtol=0.02)


NEES_STUDY = textwrap.dedent(
    """
    [study]
    name = "nees-q_VA"
    description = "NEES of the direct GLS q_VA over 1000 synthetic runs (paper-acac telescope and cover)"
    seed = 20261000
    runs_per_point = 1000
    model = "synthetic"
    metrics = ["alignment"]

    [base]
    scenario = "paper-acac"

    [set]
    "synthetic.star_density_deg2" = 10.0
    """
)


@pytest.mark.campaign
def test_nees_of_q_VA_over_1000_runs(tmp_path):
    """docs/accuracy.md / docs/reliability.md: mean NEES of q_VA (3 dof) in [2.85, 3.15] (1000 runs, ~60 s).

    The per-run path is the synthetic model: paper-acac telescope, noise and cover schedule, a
    random sky of 10 stars/deg² (≈ 55 transits), fused 4-head cluster noise at 8 Hz, the cluster
    smoother and the direct GLS solve of :func:`boresight.calibration.alignment.solve_alignment`.
    """
    path = tmp_path / "nees.toml"
    path.write_text(NEES_STUDY, encoding="utf-8")
    s = run_study(path, tmp_path / "nees", workers=2, progress=False)
    assert s.n_failed == 0
    nees = nees_summary(load_results(tmp_path / "nees"), "VA")
    assert nees["n"] == 1000
    assert 2.85 <= nees["mean"] <= 3.15, nees["mean"]


@pytest.mark.slow
def test_paper_fig5_twist_vs_measuring_base(tmp_path):
    """[SB] Fig. 5 (studies/paper-fig5.toml, 12 points x 30 runs, ~35 s).

    With the same ~21 transits (3.6 stars/deg², G ≤ 9.5-like) spread over a longer base, the bound of
    the *inertial* attitude (known motion) falls and reaches ≤ 1" at the paper's 15° (the claim holds
    for it), while the body-fixed alignment's δφx does not improve with the base (it is set by the
    1.3° field's lever arm, docs/roll_observability.md) and stays well above 1". The paper's route
    as implemented (window QUEST + SG on the window sequence) does not reach the bound.
    """
    s = run_study(STUDIES / "paper-fig5.toml", tmp_path / "fig5", workers=2, progress=False)
    assert s.n_failed == 0
    tables = fig5_table(load_results(tmp_path / "fig5"), ("synthetic.star_density_deg2",))
    low = tables[(("synthetic.star_density_deg2", 3.6),)]
    b = np.array(low["base_deg"])
    bound = np.array(low["sg_twist_crlb"])
    align = np.array(low["align_twist_qmd"])
    three = b >= 4.0  # three 100-s segments: the same number of transits at every base
    assert np.all(np.diff(bound[three]) < 0)  # the longer the base, the better the inertial bound
    assert bound[b == 15.0][0] <= 1.0  # [SB] Fig. 5 claim, for the inertial attitude (measured 0.48")
    assert bound[b == 22.5][0] < 0.25 * bound[b == 4.5][0]
    assert align[three].max() < 1.6 * align[three].min()  # flat in the base (measured 7.4-10.6")
    assert align[three].min() > 1.0  # the body-fixed alignment does not reach 1" at this density
    assert np.all(np.array(low["sg_twist_qmd"])[three] > 3 * bound[three])
    np.testing.assert_allclose(align[three], np.array(low["align_twist_crlb"])[three], rtol=0.35)
