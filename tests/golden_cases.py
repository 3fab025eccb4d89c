"""Reference solves whose results are stored in ``tests/data/golden/`` and compared to the last digit.

The stored files were written by this script from the code before the package's structure was reorganised
(``python tests/golden_cases.py --write``); ``tests/test_golden.py`` solves the same cases with today's code and
compares t_f, z, the multipliers, the node trajectories and every verification figure exactly. Only figures
that measure time (wall, compile, per-stage timings) are left out: they are not results.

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


EXACT_IPOPT = jaxocp.IPOPT(jaxocp.IpoptOptions(hessian="exact"))
EXACT_IPM = jaxocp.IPM(jaxocp.IPMOptions(hessian="exact"))
"""The solvers with the forward-over-reverse node Hessian the stored results were solved with (their defaults
take it by differences of exact gradients since: the same solutions, other last digits)."""

CASES = {
    "r3m2_20_ipopt": ("r3m2_20", EXACT_IPOPT),
    "r3m2_20_ipm": ("r3m2_20", EXACT_IPM),
    "r3m2_100_ipopt": ("r3m2_100", EXACT_IPOPT),
    "r3m2_100_ipm": ("r3m2_100", EXACT_IPM),
    "r3m1_7kg_ipopt": ("r3m1_7kg", EXACT_IPOPT),
    "arm7_ipopt": ("arm7", EXACT_IPOPT),
    "r3m2_mesh2_ipopt": ("r3m2_mesh2", EXACT_IPOPT),
}
"""Case name -> (problem, solver): Table 1 at 20 and 100 nodes with IPOPT and the ipm, R3M1 at 7 kg (two
phases), the 7-joint test arm and a 2-segment mesh."""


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


def differences(new, old, path="") -> list[str]:
    """Where ``new`` differs from the stored ``old``, exactly; entries ``old`` lacks are not compared."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = [f"{path}.{k}: missing" for k in old if k not in new]
        for k in old:
            if k in new:
                out += differences(new[k], old[k], f"{path}.{k}")
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{path}: length {len(new)} != {len(old)}"]
        out = []
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            out += differences(a, b, f"{path}[{i}]")
        return out
    if isinstance(old, float) and isinstance(new, float) and (math.isnan(old) and math.isnan(new)):
        return []
    if type(new) is not type(old) or new != old:
        return [f"{path}: {new!r} != stored {old!r}"]
    return []


def stored(case: str) -> dict:
    return json.loads((GOLDEN / f"{case}.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", action="store_true", help="solve and store the cases")
    ap.add_argument("cases", nargs="*", default=list(CASES))
    args = ap.parse_args()
    if not args.write:
        ap.error("nothing to do: pass --write")
    GOLDEN.mkdir(parents=True, exist_ok=True)
    for case in args.cases:
        out = record(case)
        (GOLDEN / f"{case}.json").write_text(json.dumps(out, indent=1) + "\n")
        print(case, out["status"], repr(out["tf"]), out["iterations"], flush=True)


if __name__ == "__main__":
    main()
