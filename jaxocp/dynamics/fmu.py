"""An FMU as the right-hand side (the paper's own method, as a baseline): xdot = FMU derivatives.

The FMU is a black box evaluated on the host through ``jax.pure_callback``; derivatives are central finite
differences (one pair of FMU calls per tangent direction, via ``jax.custom_jvp``), so ``jacfwd`` works and
IPOPT can use them, with a limited-memory Hessian (no second derivatives). Slower and less accurate than MJX:
use it to reproduce the paper's FMU row and to check an FMU end to end.
"""

from __future__ import annotations

from pathlib import Path

from jaxocp.dynamics.base import Array, Dynamics, Params

import jax
import jax.numpy as jnp
import numpy as np

FD_STEP = 1e-6  # relative central-difference step


def fmu_dynamics(path: str | Path, template: Dynamics, variables=None, fd_step: float = FD_STEP) -> Dynamics:
    """Dynamics backed by an FMU, with names, bounds and joint torques taken from ``template`` (same robot).

    Raises JaxocpInputError (from :class:`~jaxocp.fmu.crosscheck.FMUModel`) for a bad FMU.
    """
    from jaxocp.fmu.crosscheck import FMUModel

    model = FMUModel(Path(path), template.nq, variables)
    nx = template.nx
    out_shape = jax.ShapeDtypeStruct((nx,), jnp.float64)

    def host(x, u, load):
        x, u, load = np.asarray(x), np.asarray(u), np.asarray(load)
        batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1], load.shape)
        xb = np.broadcast_to(x, batch + (nx,)).reshape(-1, nx)
        ub = np.broadcast_to(u, batch + (template.nu,)).reshape(-1, template.nu)
        lb = np.broadcast_to(load, batch).reshape(-1)
        return model.derivatives(xb, ub, lb).reshape(batch + (nx,))

    def call(x, u, load):
        return jax.pure_callback(host, out_shape, x, u, load, vmap_method="broadcast_all")

    @jax.custom_jvp
    def rhs_fd(x: Array, u: Array, load: Array) -> Array:
        return call(x, u, load)

    @rhs_fd.defjvp
    def _jvp(primals, tangents):
        x, u, load = primals
        dx, du, _ = tangents  # the load is a parameter: no derivative
        scale = jnp.maximum(jnp.max(jnp.abs(dx)), jnp.max(jnp.abs(du)))
        h = fd_step * (1.0 + jnp.max(jnp.abs(x))) / jnp.where(scale > 0, scale, 1.0)
        plus = call(x + h * dx, u + h * du, load)
        minus = call(x - h * dx, u - h * du, load)
        return call(x, u, load), jnp.where(scale > 0, (plus - minus) / (2 * h), 0.0)

    def rhs(x: Array, u: Array, params: Params) -> Array:
        return rhs_fd(x, u, jnp.asarray(params.load_kg, jnp.float64))

    # the template's sizes, names, limits and model file; not its node functions' cache key (they are MJX's)
    shared = ("nq", "nu", "joint_torque", "joint_names", "actuator_names", "q_range", "qd_max", "ctrl_range",
              "has_payload", "mjcf_path")  # fmt: skip
    return Dynamics(
        name=f"fmu:{Path(path).name}",
        rhs=rhs,
        kind="fmu",
        exact_hessian=False,
        **{k: getattr(template, k) for k in shared},
    )
