"""Shared fixtures: import jaxocp first (it sets XLA flags / float64 before jax is imported)."""

from __future__ import annotations

import jaxocp  # noqa: F401
from jaxocp.robots import mjcf_path, preset

import numpy as np
import pytest

R3M2_TEST_VECTORS = [
    # (q rad, qd rad/s, u V, load kg, qdd rad/s^2) from R3M2SI (Otter 1988, PSOPT's examples/manutec)
    ((0.0, -1.5, 0.0), (0, 0, 0), (0, 0, 0), 0.0, (-0.0197106453, -4.8250555656, -4.0998008729)),
    ((1.0, -1.95, 1.0), (0, 0, 0), (0, 0, 0), 0.0, (0.117001134, -4.7783269025, -3.465334744)),
    ((0.3, -1.0, 0.5), (0.5, -0.4, 1.0), (1, -2, 3), 0.0, (-3.8325649636, -13.2226361142, 26.4570365129)),
    ((0.3, -1.0, 0.5), (0.5, -0.4, 1.0), (1, -2, 3), 15.0, (-2.8462097319, -13.7970956027, 20.5841936696)),
]


@pytest.fixture(scope="session")
def r3m2_mjx():
    return preset("r3m2", dynamics="mjx").dynamics


@pytest.fixture(scope="session")
def r3m2_ref():
    return preset("r3m2", dynamics="ref").dynamics


@pytest.fixture(scope="session")
def r3m2_xml():
    return mjcf_path("manutec_r3m2")


def random_states(rng: np.random.Generator, count: int, x_max: np.ndarray, u_max: np.ndarray):
    x = rng.uniform(-1, 1, (count, x_max.size)) * x_max
    u = rng.uniform(-1, 1, (count, u_max.size)) * u_max
    return x, u
