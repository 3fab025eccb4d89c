"""Start-up cost of the CLI: cold (empty compile cache) and warm (the same command again) wall time of a
``jaxocp solve`` process, split into import, model load, build (transcription and sparsity probe), tracing,
compiling, solve, verification and open-loop check (from the result's ``timings``), beside the wall time of
``python -c "import jaxocp"``. ``warm_no_prefetch`` is a third run with ``JAXOCP_PREFETCH=0`` (the stored
executables load when first called instead of in the background during the import). Warm wall times are
medians of ``--warm-runs`` runs.

Usage: python bench/bench_startup.py [--cases r3m2 r3m2-ipm ...] [--out bench/results/startup_cpu.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ARM7 = str(ROOT / "tests" / "models" / "arm7_menagerie_style.xml")
CASES = {
    "r3m2": ["r3m2"],
    "r3m2-ipm": ["r3m2", "--solver", "ipm"],
    "r3m2-100": ["r3m2", "--nodes", "100"],
    "r3m2-ipm-100": ["r3m2", "--solver", "ipm", "--nodes", "100"],
    "r3m1": ["r3m1"],
    "arm7-mjcf": ["--mjcf", ARM7, "--q0", "key:home", "--qf", "key:ready", "--payload-body", "tool", "--nodes", "15"],
}
SPLIT = ("import_s", "model_load_s", "build_s", "traced_s", "export_loaded_s", "compiled_s", "solve_s",
         "verification_s", "open_loop_s", "total_s", "executables_loaded", "prefetched_used",
         "prefetch_wait_s")  # fmt: skip


def _wall(cmd: list[str], env: dict) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    return time.perf_counter() - t0, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", default="bench/results/startup_cpu.json")
    ap.add_argument("--warm-runs", type=int, default=3, help="warm runs per case (their median is reported)")
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "JAXOCP_CACHE_DIR": str(Path(tmp) / "xla")}
        imports = [_wall([sys.executable, "-c", "import jaxocp"], env)[0] for _ in range(3)]
        result["import_jaxocp_s"] = min(imports)
        result["import_jaxocp_runs_s"] = imports
        print("import jaxocp:", imports, flush=True)
        for name in args.cases:
            env = {**os.environ, "JAXOCP_CACHE_DIR": str(Path(tmp) / name / "xla")}  # cold: an empty cache
            cmd = [sys.executable, "-m", "jaxocp.cli", "solve", *CASES[name], "--json"]
            row = {"command": " ".join(["jaxocp", "solve", *CASES[name]]).replace(str(ROOT) + "/", "")}
            records = {}
            for phase in ("cold", "warm", "warm_no_prefetch"):
                walls = []
                for _ in range(1 if phase == "cold" else args.warm_runs):  # the split is the last run's
                    wall, res = _wall(cmd, {**env, "JAXOCP_PREFETCH": "0" if phase == "warm_no_prefetch" else "1"})
                    walls.append(wall)
                    rec = records[phase] = json.loads(res.stdout) if res.stdout.strip() else {}
                row[phase] = {
                    "wall_s": float(np.median(walls)),
                    "wall_runs_s": walls,
                    "status": rec.get("status"),
                    "tf": rec.get("tf"),
                    **{k: rec.get("timings", {}).get(k) for k in SPLIT},
                }
            row["warm_over_import"] = row["warm"]["wall_s"] / result["import_jaxocp_s"]
            row["bit_identical"] = all(
                records[p].get(k) == records["cold"].get(k) for p in records for k in ("tf", "q", "qd", "u")
            )
            result["cases"][name] = row
            print(name, json.dumps(row), flush=True)
            out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
