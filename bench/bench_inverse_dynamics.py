"""What inverse-dynamics defects would cost per evaluation, beside today's forward-dynamics node functions.

The inverse-dynamics residual r(q, qd, qdd, u) = M(q) qdd + bias(q, qd) - passive(q, qd) - actuator(q, qd, u)
(N m) runs through MJX's own stages (``kinematics``, ``com_pos``, ``tendon``, ``crb``, ``tendon_armature``,
``transmission``, ``com_vel``, ``passive``, ``fwd_actuation``, ``rne``, ``mul_m``); it must vanish at the forward
dynamics' qdd (checked). At n nodes, after compile, on this machine (XLA:CPU), best of 20 evaluations:

* forward: f, IPOPT's node Jacobians (``jacfwd`` over x, u) and the "differences" node Hessian along the states
  (the lanes executable), as the solvers run them;
* inverse: r, its Jacobian over (q, qd, qdd, u) by ``jacfwd`` and over (q, qd) only (qdd enters through M(q),
  u through the actuators: both known in closed form), and the "differences" Hessian of nu . r along (q, qd)
  (qdd enters linearly, so no other direction is needed), in the same node chunks as the forward pass.

An inverse form adds n nq variables (qdd) and n nq rows, so it pays only if its derivatives are well below the
forward ones. Usage: python bench/bench_inverse_dynamics.py [--robots r3m1 r3m2] [--nodes 20 100]
[--out bench/results/inverse_dynamics_cpu.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp._setup import mjx
from jaxocp.dynamics import lanes as lanes_of
from jaxocp.dynamics.base import over_nodes
from jaxocp.dynamics.mjcf_model import load_arm, payload_id

import jax
import jax.numpy as jnp
import numpy as np

STEP = lanes_of.DIFFERENCE_STEP


def inverse_residual(dyn):
    """r(w, load) with w = (q, qd, qdd, u): MJX's inverse dynamics less the actuator forces (N m)."""
    model = load_arm(dyn.mjcf_path, dyn.lock).model
    mx = mjx.put_model(model, impl="jax")
    d0 = mjx.make_data(mx)
    pid = payload_id(model, dyn.payload_body, str(dyn.mjcf_path))
    nq = dyn.nq

    def r(w, load):
        m = mx if pid < 0 else mx.replace(body_mass=mx.body_mass.at[pid].add(load))
        q, qd, qdd, u = w[:nq], w[nq : 2 * nq], w[2 * nq : 3 * nq], w[3 * nq :]
        d = d0.replace(qpos=q, qvel=qd, qacc=qdd, ctrl=u)
        stages = (mjx.kinematics, mjx.com_pos, mjx.tendon, mjx.crb, mjx.tendon_armature, mjx.transmission, mjx.com_vel)
        for stage in (*stages, mjx.passive):
            d = stage(m, d)
        d = mjx.rne(m, mjx.fwd_actuation(m, d))
        return mjx.mul_m(m, d, qdd) + d.qfrc_bias - d.qfrc_passive - d.qfrc_actuator

    return r


def best_ms(fn, *args, repeats: int = 20) -> float:
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def measure(robot: str, n: int) -> dict:
    load = 7.0 if robot == "r3m1" else 0.0
    dyn = jaxocp.preset(robot, nodes=n, load_kg=load).dynamics
    nq, nu, nx = dyn.nq, dyn.nu, dyn.nx
    rng = np.random.default_rng(0)
    X, U = jnp.asarray(rng.uniform(-1, 1, (n, nx))), jnp.asarray(rng.uniform(-1, 1, (n, nu)))
    mu, nu_r = jnp.asarray(rng.normal(size=(n, nx))), jnp.asarray(rng.normal(size=(n, nq)))
    load = jnp.float64(load)
    cover = tuple(range(nx))
    r = inverse_residual(dyn)
    W = jnp.concatenate([X, dyn.node_rhs(X, U, load)[:, nq:], U], axis=1)  # qdd from the forward dynamics
    check = float(jnp.abs(jax.vmap(r, (0, None))(W, load)).max())

    def jac_all(w, load):
        return r(w, load), jax.jacfwd(r)(w, load)

    def jac_states(w, load):  # (q, qd) only
        return r(w, load), jax.jacfwd(lambda s: r(jnp.concatenate([s, w[2 * nq :]]), load))(w[: 2 * nq])

    def hess_states(w, c, load):  # rows of the Hessian of c . r along (q, qd), by differences of exact gradients
        s = np.arange(2 * nq)
        h = STEP * jnp.maximum(1.0, jnp.abs(w[s]))
        points = jnp.concatenate([w[None], w[None] + jnp.asarray(np.eye(w.size)[s]) * h[:, None]])
        grads = jax.vmap(lambda p: jax.vjp(lambda v: r(v, load), p)[1](c)[0])(points)
        return (grads[1:] - grads[0]) / h[:, None]

    forward = {
        "f_ms": best_ms(dyn.node_rhs, X, U, load),
        "jacobian_ms": best_ms(dyn.node_jacobians, X, U, load),
        "hessian_ms": best_ms(lambda *a: dyn.node_hessians(*a, cover, "differences"), X, U, mu, load),
    }
    inverse = {
        "r_ms": best_ms(jax.jit(jax.vmap(r, (0, None))), W, load),
        "jacobian_all_ms": best_ms(jax.jit(over_nodes(jac_all, (3 * nq + nu) * nq)), W, load),
        "jacobian_states_ms": best_ms(jax.jit(over_nodes(jac_states, 2 * nq * nq)), W, load),
        "hessian_ms": best_ms(jax.jit(over_nodes(hess_states, 2 * nq * nq)), W, nu_r, load),
    }
    row = {"robot": robot, "nodes": n, "residual_at_forward_qdd": check, "forward": forward, "inverse": inverse}
    row["derivatives_ratio"] = (inverse["jacobian_states_ms"] + inverse["hessian_ms"]) / (
        forward["jacobian_ms"] + forward["hessian_ms"]
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robots", nargs="+", default=["r3m2", "r3m1"])
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--out", default="bench/results/inverse_dynamics_cpu.json")
    args = ap.parse_args()
    result = {"machine": platform.processor() or platform.machine(), "jax": jax.__version__, "rows": []}
    for robot in args.robots:
        for n in args.nodes:
            row = measure(robot, n)
            result["rows"].append(row)
            print(json.dumps(row), flush=True)
    Path(args.out).write_text(json.dumps(result, indent=1))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
