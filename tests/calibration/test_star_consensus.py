"""The consensus vote of star identification: the residual mode among wrong pairs, one per transit."""

from types import SimpleNamespace

import numpy as np

from boresight.calibration.star_consensus import _vote


def _pairs(rng, n_true, n_wrong, offset, sigma, spread):
    """``n_true`` transits whose true pair sits at ``offset`` ± ``sigma``, each with wrong pairs spread
    uniformly over ``±spread`` (``n_wrong`` in all, on random transits), shuffled."""
    e_true = offset + sigma * rng.standard_normal((n_true, 2))
    e_wrong = rng.uniform(-spread, spread, (n_wrong, 2))
    pi = np.r_[np.arange(n_true), rng.integers(0, n_true, n_wrong)]
    is_true = np.r_[np.ones(n_true, bool), np.zeros(n_wrong, bool)]
    o = rng.permutation(pi.size)
    pairs = SimpleNamespace(pi=pi[o], mag_ok=np.ones(pi.size, bool))
    return np.vstack([e_true, e_wrong])[o], pairs, is_true[o]


def test_the_vote_keeps_the_true_pairs_among_many_wrong_ones():
    rng = np.random.default_rng(20261218)
    e, pairs, is_true = _pairs(rng, 400, 4000, offset=np.array([3e-3, -2e-3]), sigma=2e-5, spread=5e-3)
    sel = _vote(e, pairs, rho=1e-4)
    assert np.unique(pairs.pi[sel]).size == sel.size  # one per transit
    assert is_true[sel].all()
    assert sel.size >= 395  # a wrong pair may sit nearer the mode than its transit's true one: rare


def test_the_vote_keeps_every_pair_of_a_dense_cluster():
    """20 000 true pairs all within the radius of each other (where a neighbour count per point, the
    old vote, visited 4e8 pairs; its time is measured by benchmarks/bench_scaling.py, not here): every
    true pair is kept, no wrong one."""
    rng = np.random.default_rng(7)
    e, pairs, is_true = _pairs(rng, 20_000, 2_000, offset=np.zeros(2), sigma=1e-5, spread=1e-2)
    sel = _vote(e, pairs, rho=1e-3)
    assert sel.size == 20_000
    assert is_true[sel].all()


def test_no_magnitude_consistent_pair_no_vote():
    e = np.zeros((3, 2))
    pairs = SimpleNamespace(pi=np.arange(3), mag_ok=np.zeros(3, bool))
    assert _vote(e, pairs, rho=1e-4).size == 0
