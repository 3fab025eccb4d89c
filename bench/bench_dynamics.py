"""Benchmark the RHS f(x, u, params) and its derivatives over 20 and 100 nodes (CPU or GPU).

Usage: python bench/bench_dynamics.py [--model r3m2|PATH.xml] [--out bench/results/dynamics.json] [--pipeline]
Run once with and once without JAXOCP_NO_XLA_FLAG=1 to see the CPU fusion-flag effect on jaxlib 0.10.
Compile times are measured with the persistent cache off (JAXOCP_CACHE_DIR=off is set here).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("JAXOCP_CACHE_DIR", "off")

import jaxocp  # noqa: E402,I001  (first: sets XLA_FLAGS before jax is imported, unless JAXOCP_NO_XLA_FLAG=1)
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxocp.dynamics import Params, from_mjcf, r3m2_reference  # noqa: E402
from jaxocp.robots import mjcf_path  # noqa: E402


def timed(fn, *args, reps: int = 50) -> tuple[float, float]:
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            out = fn(*args)
        jax.block_until_ready(out)
        best = min(best, (time.perf_counter() - t0) / reps)
    return compile_s, best


def bench_model(dyn, nodes: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    X = jnp.asarray(rng.uniform(-1, 1, (nodes, dyn.nx)))
    U = jnp.asarray(rng.uniform(-1, 1, (nodes, dyn.nu)))
    p = Params(jnp.float64(7.0))

    f = jax.jit(jax.vmap(dyn.rhs, in_axes=(0, 0, None)))
    jac = jax.jit(jax.vmap(jax.jacfwd(dyn.rhs, argnums=(0, 1)), in_axes=(0, 0, None)))

    def lag(x, u, lam):
        return jnp.dot(lam, dyn.rhs(x, u, p))

    hess = jax.jit(jax.vmap(jax.hessian(lag, argnums=(0, 1))))
    lam = jnp.asarray(rng.normal(size=(nodes, dyn.nx)))
    out = {}
    for label, fn, args in (("f", f, (X, U, p)), ("jacobian", jac, (X, U, p)), ("hessian", hess, (X, U, lam))):
        c, s = timed(fn, *args)
        out[label] = {"compile_s": round(c, 3), "call_s": s, "per_node_us": 1e6 * s / nodes}
    return out


def bench_pipelines(path, nodes: int = 20) -> dict:
    """mjx.forward (all stages) vs jaxocp's smooth_forward (the stages qacc needs): same qacc, cost of each."""
    from jaxocp._setup import mjx
    from jaxocp.dynamics.mjcf_model import load_mjmodel
    from jaxocp.dynamics.mjx import smooth_forward

    import mujoco

    m = mjx.put_model(load_mjmodel(path), impl="jax")
    d0 = mjx.make_data(m)
    rng = np.random.default_rng(1)
    q = jnp.asarray(rng.uniform(-1, 1, (nodes, m.nq)))
    qd = jnp.asarray(rng.uniform(-1, 1, (nodes, m.nv)))
    u = jnp.asarray(rng.uniform(-1, 1, (nodes, m.nu)))
    out = {}
    for label, stage in (("mjx.forward", mjx.forward), ("smooth_forward", smooth_forward)):

        def qacc(q, qd, u, stage=stage):
            d = stage(m, d0.replace(qpos=q, qvel=qd, ctrl=u))
            return d.qacc if stage is mjx.forward else d.qacc_smooth  # smooth_forward stops at qacc_smooth

        f = jax.jit(jax.vmap(qacc))
        jac = jax.jit(jax.vmap(jax.jacfwd(qacc, argnums=(0, 1, 2))))
        cf, sf = timed(f, q, qd, u)
        cj, sj = timed(jac, q, qd, u)
        out[label] = {
            "f_compile_s": cf,
            "f_call_s": sf,
            "jac_compile_s": cj,
            "jac_call_s": sj,
            "qacc": np.asarray(f(q, qd, u)),
        }
    diff = float(np.max(np.abs(out["mjx.forward"].pop("qacc") - out["smooth_forward"].pop("qacc"))))
    del mujoco
    return {"nodes": nodes, "max_abs_qacc_difference": diff, **out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="bench/results/dynamics.json")
    args = ap.parse_args()
    models = {"mjx_r3m2": from_mjcf(mjcf_path("manutec_r3m2")), "ref_r3m2": r3m2_reference()}
    results = {
        "device": str(jax.devices()[0]),
        "platform": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "models": {},
    }
    results["pipelines_r3m2"] = bench_pipelines(mjcf_path("manutec_r3m2"))
    results["pipelines_r3m1"] = bench_pipelines(mjcf_path("manutec_r3m1_msl"))
    print("pipelines", json.dumps(results["pipelines_r3m2"]), json.dumps(results["pipelines_r3m1"]))
    models["mjx_r3m1"] = from_mjcf(mjcf_path("manutec_r3m1_msl"))
    for name, dyn in models.items():
        results["models"][name] = {str(n): bench_model(dyn, n) for n in (20, 100)}
        for n, r in results["models"][name].items():
            print(name, n, json.dumps(r))
    out = Path(args.out)
    if "XLA_FLAGS" not in os.environ or "fusion" not in os.environ.get("XLA_FLAGS", ""):
        out = out.with_name(out.stem + "_noflag" + out.suffix)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print("wrote", out, "jaxocp", jaxocp.__version__)


if __name__ == "__main__":
    main()
