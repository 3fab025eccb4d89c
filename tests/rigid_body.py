"""An independent rigid-body reference for serial revolute chains, built from jaxocp.robots.tables only.

Mass matrix by the Jacobian sum M = sum_i m_i Jv_i^T Jv_i + Jw_i^T (R_i I_i R_i^T) Jw_i + diag(armature) and
gravity G = -sum_i m_i Jv_i^T g (M qdd + h + G = tau). No MuJoCo, no MJCF: used to check the MJX models.
"""

from __future__ import annotations

from jaxocp.robots.tables import RobotTable

import numpy as np


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def mass_matrix_and_gravity(table: RobotTable, q: np.ndarray, load_kg: float = 0.0):
    n = len(table.links)
    R, p = np.eye(3), np.zeros(3)
    origins, axes, frames = [], [], []
    for link, qi in zip(table.links, q, strict=True):
        p = p + R @ np.asarray(link.pos, dtype=np.float64)
        R = R @ np.asarray(link.rot) @ _axis_angle(link.axis, qi)
        origins.append(p)
        axes.append(R @ (np.asarray(link.axis, dtype=np.float64) / np.linalg.norm(link.axis)))
        frames.append(R)
    g = np.asarray(table.gravity, dtype=np.float64)
    M = np.diag([link.armature for link in table.links]).astype(np.float64)
    G = np.zeros(n)

    def point_jacobian(point: np.ndarray, upto: int) -> np.ndarray:
        J = np.zeros((3, n))
        for j in range(upto + 1):
            J[:, j] = np.cross(axes[j], point - origins[j])
        return J

    for i, link in enumerate(table.links):
        c = origins[i] + frames[i] @ np.asarray(link.com, dtype=np.float64)
        Jv = point_jacobian(c, i)
        Jw = np.zeros((3, n))
        for j in range(i + 1):
            Jw[:, j] = axes[j]
        I_world = frames[i] @ link.inertia_matrix() @ frames[i].T
        M += link.mass * Jv.T @ Jv + Jw.T @ I_world @ Jw
        G -= link.mass * Jv.T @ g
    k = table.payload_link
    c = origins[k] + frames[k] @ np.asarray(table.payload_pos, dtype=np.float64)
    Jv = point_jacobian(c, k)
    M += load_kg * Jv.T @ Jv
    G -= load_kg * Jv.T @ g
    return M, G
