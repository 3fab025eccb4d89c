"""The MJCF writer's rotation-to-quaternion conversion against MuJoCo's own (``mju_mat2Quat``)."""

from __future__ import annotations

from jaxocp.robots.mjcf_writer import _quat

import mujoco
import numpy as np
import pytest


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    q = np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis / np.linalg.norm(axis)]
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


def _matrix(q: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=np.float64))
    return m.reshape(3, 3)


HALF_TURNS = [np.array(a, dtype=float) for a in ([1, -1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [0, -2, 1])]


@pytest.mark.parametrize("axis", HALF_TURNS, ids=lambda a: ",".join(f"{v:g}" for v in a))
def test_half_turns_about_any_axis(axis):
    rot = _rotation(axis, np.pi)
    q = _quat(rot)
    assert np.abs(_matrix(q) - rot).max() <= 1e-14
    assert abs(np.linalg.norm(q) - 1.0) <= 1e-15 and q[0] >= 0.0


def test_random_rotations_match_mujoco():
    rng = np.random.default_rng(7)
    angles = np.r_[rng.uniform(0, np.pi, 200), np.full(20, np.pi), np.full(20, np.pi - 1e-9), np.zeros(5)]
    for angle in angles:
        rot = _rotation(rng.normal(size=3), angle)
        q = _quat(rot)
        ref = np.zeros(4)
        mujoco.mju_mat2Quat(ref, rot.ravel())
        assert abs(abs(q @ ref) - 1.0) <= 1e-12, (angle, q, ref)  # the same rotation (q and -q are one)
        assert np.abs(_matrix(q) - rot).max() <= 1e-13
