"""Reference solves whose results are stored in ``tests/data/golden/`` and compared to the last digit.

``python tests/golden_cases.py --write`` solves the cases with the default solvers and stores every result with
the environment it was solved in (``environment.json``: library versions and the CPU, which XLA compiles for);
``tests/test_golden.py`` solves them again and compares t_f, z, the multipliers, the node trajectories and every
verification figure. In the stored environment the comparison is exact; on another CPU or library version, whose
executables round differently, floats must agree to :data:`RTOL` relative plus :data:`ATOL`, and every count,
status and name still exactly, unless the solve took another number of iterations (another path to the optimum,
see :func:`compare`). Only figures that measure time (wall, compile, per-stage timings) are left out.

``tests/data/exact_hessian/`` keeps two results solved with the forward-over-reverse node Hessian, before the
package was reorganised: the optimum the default Hessian (differences of exact gradients) must reach.

Usage: python tests/golden_cases.py --write [CASE ...]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import jaxocp

import numpy as np

ROOT = Path(__file__).resolve().parent
GOLDEN = ROOT / "data" / "golden"
EXACT_HESSIAN = ROOT / "data" / "exact_hessian"
RTOL, ATOL = 1e-8, 1e-9
"""Float tolerance away from the stored environment: the solutions here moved by at most 6e-11 relative between
CPUs (the noise-level figures such as a max defect of 1e-13 by more, hence the absolute part)."""
LIBRARIES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy", "cyipopt-wheels")
ARM7 = ROOT / "models" / "arm7_menagerie_style.xml"

TIME_KEYS = frozenset({"timings", "wall_s", "compile_s", "solve_s_phase2", "options"})
"""Entries that measure time or echo settings, not results (the options are compared by the cases' own use)."""


def _problem(name: str) -> jaxocp.TimeOptimalProblem:
    # the presets with collision avoidance switched on: their models have no geoms that can meet, so the
    # results must stay those stored before the feature existed
    if name == "r3m2_20":
        return jaxocp.preset("r3m2", nodes=20, collision=True)
    if name == "r3m2_100":
        return jaxocp.preset("r3m2", nodes=100)
    if name == "r3m1_7kg":
        return jaxocp.preset("r3m1", nodes=20, load_kg=7.0, collision=True)
    if name == "arm7":
        return jaxocp.TimeOptimalProblem.from_mjcf(
            ARM7, q0="key:home", qf="key:ready", payload_body="tool", load_kg=2.0, nodes=15
        )
    if name == "r3m2_mesh2":
        return jaxocp.preset("r3m2", nodes=20).replace(mesh=jaxocp.Mesh((10, 10), (0.5, 0.5)))
    raise KeyError(name)


FORWARD_IPOPT = jaxocp.IPOPT(jaxocp.IpoptOptions(jacobian="forward"))
"""IPOPT's defaults but for the node Jacobians, pinned to forward mode: "auto" takes reverse-mode rows for a
model's first solve in a process with nothing compiled (other last digits, other iterations), so the result
would depend on what ran before."""

CASES = {
    "r3m2_20_ipopt": ("r3m2_20", FORWARD_IPOPT),
    "r3m2_20_ipm": ("r3m2_20", "ipm"),
    "r3m2_100_ipopt": ("r3m2_100", FORWARD_IPOPT),
    "r3m2_100_ipm": ("r3m2_100", "ipm"),
    "r3m1_7kg_ipopt": ("r3m1_7kg", FORWARD_IPOPT),
    "arm7_ipopt": ("arm7", FORWARD_IPOPT),
    "r3m2_mesh2_ipopt": ("r3m2_mesh2", FORWARD_IPOPT),
}
"""Case name -> (problem, solver): Table 1 at 20 and 100 nodes with IPOPT and the ipm, R3M1 at 7 kg (two phases),
the 7-joint test arm and a 2-segment mesh. The default derivative options compile the executables the rest of the
suite uses, so the cases cost little more than their solves."""


def _plain(value):
    """JSON-ready copy of a result dict without the time entries (floats kept exactly: JSON writes repr)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if k not in TIME_KEYS}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.floating | np.integer | np.bool_):
        return value.item()
    return value


def record(case: str) -> dict:
    """Solve ``case`` and return everything its solution reports, less time, with z and the multipliers."""
    problem, solver = CASES[case]
    sol = jaxocp.solve(_problem(problem), solver=solver)
    out = _plain(sol.to_dict(arrays=True))
    out["z"] = np.asarray(sol.z).tolist()
    out["multipliers"] = None if sol.multipliers is None else np.asarray(sol.multipliers).tolist()
    out["verification"] = _plain(vars(sol.verification))
    return out


def environment() -> dict:
    """What the last digits depend on: the numerical libraries' versions, the machine and the CPU's model and
    vector extensions (XLA compiles for the host CPU)."""
    import platform
    from importlib.metadata import version

    cpu, flags = platform.processor(), set()
    info = Path("/proc/cpuinfo")
    if info.is_file():
        lines = info.read_text().splitlines()
        cpu = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")), cpu)
        flags = set(next((ln.split(":", 1)[1].split() for ln in lines if ln.startswith("flags")), []))
    vector = sorted(f for f in flags if f.startswith(("avx", "fma", "sse4", "amx")))
    return {
        "libraries": {name: version(name) for name in LIBRARIES},
        "machine": platform.machine(),
        "cpu": cpu,
        "vector_extensions": vector,
    }


def same_environment() -> bool:
    """Whether this process runs where the stored results were solved (then they must match to the last digit)."""
    path = GOLDEN / "environment.json"
    return path.is_file() and json.loads(path.read_text()) == environment()


def differences(new, old, path="", exact: bool = True) -> list[str]:
    """Where ``new`` differs from the stored ``old``: exactly, or (``exact=False``) floats beyond RTOL relative plus
    ATOL; entries ``old`` lacks are not compared."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = [f"{path}.{k}: missing" for k in old if k not in new]
        for k in old:
            if k in new:
                out += differences(new[k], old[k], f"{path}.{k}", exact)
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{path}: length {len(new)} != {len(old)}"]
        out = []
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            out += differences(a, b, f"{path}[{i}]", exact)
        return out
    if isinstance(old, float) and isinstance(new, float):
        if (math.isnan(old) and math.isnan(new)) or new == old:
            return []
        if not exact and abs(new - old) <= RTOL * abs(old) + ATOL:
            return []
        return [f"{path}: {new!r} != stored {old!r}"]
    if type(new) is not type(old) or new != old:
        return [f"{path}: {new!r} != stored {old!r}"]
    return []


TF_RTOL = 1e-7
"""Where another environment's solve takes another number of iterations it reaches the optimum by another path
(controls on singular arcs need not be unique): then t_f must agree to this, relative, as the exact and the
differences Hessians' optima do on R3M1 (``tests/test_hessian_options.py``)."""


def compare(new: dict, old: dict, exact: bool) -> list[str]:
    """Where a recorded case differs from the stored one: :func:`differences`, unless away from the stored
    environment the iterations differ; then status, convergence and t_f (TF_RTOL) are compared, and the result
    must pass its own verification."""
    if exact or new["iterations"] == old["iterations"]:
        return differences(new, old, exact=exact)
    out = [f".{k}: {new[k]!r} != stored {old[k]!r}" for k in ("status", "converged") if new[k] != old[k]]
    if not abs(new["tf"] - old["tf"]) <= TF_RTOL * old["tf"]:
        out.append(f".tf: {new['tf']!r} != stored {old['tf']!r} (another path: {new['iterations']} iterations)")
    if not (new["max_defect"] <= 1e-8 and new["max_bound_violation"] <= 1e-9):
        out.append(f".max_defect {new['max_defect']!r}, .max_bound_violation {new['max_bound_violation']!r}")
    return out


def stored(case: str, folder: Path = GOLDEN) -> dict:
    return json.loads((folder / f"{case}.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", action="store_true", help="solve and store the cases")
    ap.add_argument("cases", nargs="*", default=list(CASES))
    args = ap.parse_args()
    if not args.write:
        ap.error("nothing to do: pass --write")
    GOLDEN.mkdir(parents=True, exist_ok=True)
    (GOLDEN / "environment.json").write_text(json.dumps(environment(), indent=1) + "\n")
    for case in args.cases:
        out = record(case)
        (GOLDEN / f"{case}.json").write_text(json.dumps(out, indent=1) + "\n")
        print(case, out["status"], repr(out["tf"]), out["iterations"], flush=True)


if __name__ == "__main__":
    main()
