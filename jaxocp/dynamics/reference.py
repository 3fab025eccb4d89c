"""Closed-form dynamics of the Manutec r3 model 2 (R3M2), the paper's "REF" model of Table 1.

M(q) qdd + h(q, qd) + G(q) = F with F = (-126 u1, 252 u2, 72 u3) N m for motor voltages u (V) and a point load
ml (kg) at 0.98 m along arm 3. Coefficients from Otter's R3M2SI (DFVLR model 2 of the Manutec r3, 1988; the
C++ translation in PSOPT's ``examples/manutec``); independent of the MJCF, so it checks the MJX model.
"""

from __future__ import annotations

from jaxocp.dynamics.base import Array, Dynamics, Params

import jax.numpy as jnp
import numpy as np

R3M2_LC = np.array([-126.0, 252.0, 72.0])  # N m / V
R3M2_Q_MAX = np.array([2.97, 2.01, 2.86])  # rad
R3M2_QD_MAX = np.array([3.0, 1.5, 5.2])  # rad/s
R3M2_U_MAX = 7.5  # V


class _JaxOps:
    sin, cos = staticmethod(jnp.sin), staticmethod(jnp.cos)
    matrix = staticmethod(jnp.array)
    vector = staticmethod(jnp.array)


def r3m2_terms(q: Array, qd: Array, ml: Array, ops=_JaxOps) -> tuple[Array, Array, Array]:
    """Mass matrix M (3, 3) in kg m^2, velocity terms h (3,) and gravity G (3,) in N m.

    ``ops`` supplies sin, cos, matrix(rows) and vector(items): JAX by default; a symbolic backend (CasADi in
    ``bench/bench_peer_casadi.py``) evaluates the same formula.
    """
    q1, q2, q3 = q[0], q[1], q[2]
    del q1
    qd1, qd2, qd3 = qd[0], qd[1], qd[2]
    s2, c2, s3, c3 = ops.sin(q2), ops.cos(q2), ops.sin(q3), ops.cos(q3)
    s23, c23 = ops.sin(q2 + q3), ops.cos(q2 + q3)
    c2q2, s2q2 = ops.cos(2 * q2), ops.sin(2 * q2)
    c2q2q3, s2q2q3 = ops.cos(2 * q2 + q3), ops.sin(2 * q2 + q3)
    c2q2_2q3, s2q2_2q3 = ops.cos(2 * q2 + 2 * q3), ops.sin(2 * q2 + 2 * q3)

    m11 = (
        31.84621805
        - 9.76970625 * c2q2
        + 6.0903 * c3
        - 6.0903 * c2q2q3
        - 3.8352406 * c2q2_2q3
        + ml * (0.6052 - 0.125 * c2q2 + 0.49 * c3 - 0.49 * c2q2q3 - 0.4802 * c2q2_2q3)
    )
    m12 = -3.29639 * c2 - 0.0110568 * c23
    m13 = -0.0110568 * c23
    m22 = 85.2298937 + 12.1806 * c3 + ml * (1.2104 + 0.98 * c3)
    m23 = 7.9484812 + 6.0903 * c3 + ml * (0.9604 + 0.49 * c3)
    m33 = 12.5504812 + 0.9604 * ml
    M = ops.matrix([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])

    g23 = (119.491686 + 9.6138 * ml) * s23
    G = ops.vector([0.0 * s2, -(409.395825 + 4.905 * ml) * s2 - g23, -g23])

    h1 = (
        qd1
        * qd2
        * ((19.5394125 + 0.25 * ml) * s2q2 + (12.1806 + 0.98 * ml) * s2q2q3 + (7.6704812 + 0.9604 * ml) * s2q2_2q3)
        + qd1
        * qd3
        * (-(6.0903 + 0.49 * ml) * s3 + (6.0903 + 0.49 * ml) * s2q2q3 + (7.6704812 + 0.9604 * ml) * s2q2_2q3)
        + qd2**2 * (3.29639 * s2 + 0.0110568 * s23)
        + 0.0221136 * qd2 * qd3 * s23
        + 0.0110568 * qd3**2 * s23
    )
    h2 = (
        -(qd1**2)
        * ((9.76970625 + 0.125 * ml) * s2q2 + (6.0903 + 0.49 * ml) * s2q2q3 + (3.8352406 + 0.4802 * ml) * s2q2_2q3)
        - (12.1806 + 0.98 * ml) * qd2 * qd3 * s3
        - (6.0903 + 0.49 * ml) * qd3**2 * s3
    )
    h3 = (
        qd1**2 * ((3.04515 + 0.245 * ml) * s3 - (3.04515 + 0.245 * ml) * s2q2q3 - (3.8352406 + 0.4802 * ml) * s2q2_2q3)
        + (6.0903 + 0.49 * ml) * qd2**2 * s3
    )
    return M, ops.vector([h1, h2, h3]), G


def r3m2_rhs(x: Array, u: Array, params: Params) -> Array:
    """xdot = (qd, qdd) of R3M2 for x = (q rad, qd rad/s), u motor voltages (V)."""
    q, qd = x[:3], x[3:]
    M, h, G = r3m2_terms(q, qd, jnp.asarray(params.load_kg, jnp.float64))
    qdd = jnp.linalg.solve(M, jnp.asarray(R3M2_LC) * u - h - G)
    return jnp.concatenate([qd, qdd])


def r3m2_torque(x: Array, u: Array, params: Params) -> Array:
    """Joint torques (N m) of the R3M2 motors for voltages u (V)."""
    del x, params
    return jnp.asarray(R3M2_LC) * u


def r3m2_reference(mjcf_path=None) -> Dynamics:
    """The R3M2 closed form as a :class:`Dynamics` (``mjcf_path`` links the MJCF for MuJoCo open-loop checks)."""
    return Dynamics(
        name="manutec_r3m2_ref",
        nq=3,
        nu=3,
        rhs=r3m2_rhs,
        joint_torque=r3m2_torque,
        joint_names=("q1", "q2", "q3"),
        actuator_names=("u1", "u2", "u3"),
        q_range=np.stack([-R3M2_Q_MAX, R3M2_Q_MAX], axis=1),
        qd_max=R3M2_QD_MAX.copy(),
        ctrl_range=np.tile([-R3M2_U_MAX, R3M2_U_MAX], (3, 1)),
        has_payload=True,
        mjcf_path=mjcf_path,
        kind="reference",
        cache_key="reference-r3m2",  # the closed form is code: jaxocp._cache.keys.code_key covers its changes
    )
