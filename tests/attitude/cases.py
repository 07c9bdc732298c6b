"""Seeded grids of hard rotation cases shared by the attitude tests (near 0° and near 180°, both signs)."""

import numpy as np

from boresight.attitude import quat_from_rotvec

__all__ = ["hard_quats", "hard_rotvecs", "unit_vectors"]


def unit_vectors(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def hard_rotvecs(rng, n_random=2000):
    """Rotation vectors: zero, tiny, exact and near π (π − θ down to 1e-12), coordinate axes, random."""
    axes = np.vstack([np.eye(3), -np.eye(3), unit_vectors(rng, 20)])
    angles = np.concatenate(
        [
            [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 0.5, 1.0, np.pi / 2, 2.0, 3.0],
            np.pi - np.logspace(-12, -1, 12),
            [np.pi],
        ]
    )
    grid = (axes[:, None, :] * angles[None, :, None]).reshape(-1, 3)
    random = unit_vectors(rng, n_random) * rng.uniform(0, np.pi, size=(n_random, 1))
    return np.vstack([grid, random])


def hard_quats(rng, n_random=2000):
    """Quaternions of :func:`hard_rotvecs`, each also with its negative (q0 < 0), and |σ| ≈ 1 cases."""
    q = quat_from_rotvec(hard_rotvecs(rng, n_random))
    return np.vstack([q, -q])
