"""The store of traced functions (jaxocp.compile_cache): a warm process traces nothing, a changed model never
reuses a stale executable, cold and warm runs agree bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jaxocp
from jaxocp.robots import mjcf_path

import mujoco
import numpy as np
import pytest

_RUN = """
import json, sys
import jaxocp
from jaxocp.compile_cache import STATS
from jaxocp.dynamics.base import TRACE_COUNTS
p = jaxocp.preset("r3m2", dynamics="ref", nodes=9)
s = jaxocp.solve(p, solver=sys.argv[1], open_loop=False)
print(json.dumps({"tf": repr(s.tf), "z": s.z.tolist(), "status": s.status, "stats": STATS,
                  "traces": TRACE_COUNTS, "timings": s.timings}))
"""


def _fresh_process(cache: str, *args: str, code: str = _RUN) -> dict:
    env = {**os.environ, "JAXOCP_CACHE_DIR": cache}
    res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("solver", ["ipopt", "ipm"])
def test_warm_process_traces_nothing_and_agrees_bit_for_bit(tmp_path, solver):
    cache = str(tmp_path / "xla")
    cold = _fresh_process(cache, solver)
    warm = _fresh_process(cache, solver)
    assert cold["stats"]["exported"] > 0 and cold["traces"]["second_order"] >= 1
    # warm loads what it runs; ipm's warm start also skips the sparsity probe's executables (pattern on disk)
    assert warm["stats"]["exported"] == 0 and 1 <= warm["stats"]["loaded"] <= cold["stats"]["exported"]
    assert warm["traces"]["second_order"] == 0  # the node Hessian pass was not traced again
    assert warm["stats"]["trace_s"] == 0.0
    assert warm["tf"] == cold["tf"] and warm["z"] == cold["z"] and warm["status"] == "converged"
    for key in ("build_s", "solve_s", "verification_s", "traced_s", "compiled_s"):
        assert key in warm["timings"]


def test_model_key_is_stable_and_follows_content(tmp_path):
    code = "import json, sys, jaxocp; print(json.dumps(jaxocp.from_mjcf(sys.argv[1]).cache_key))"
    xml = mjcf_path("manutec_r3m2")
    keys = {_fresh_process(str(tmp_path / "c"), str(xml), code=code) for _ in range(2)}
    assert len(keys) == 1 and next(iter(keys)).startswith("mjx-")
    heavier = tmp_path / "heavier.xml"
    heavier.write_text(xml.read_text().replace('mass="60.3"', 'mass="61.3"'))
    assert jaxocp.from_mjcf(heavier).cache_key != jaxocp.from_mjcf(xml).cache_key


def test_changed_mass_never_reuses_a_stale_executable(tmp_path):
    """Two files of the same shape, different mass, evaluated in one process: each matches C MuJoCo."""
    xml = mjcf_path("manutec_r3m2").read_text()
    paths = []
    for i, mass in enumerate(("60.3", "75.0")):
        paths.append(tmp_path / f"r3m2_{i}.xml")
        paths[-1].write_text(xml.replace('mass="60.3"', f'mass="{mass}"'))
    x = np.array([0.3, -1.0, 0.5, 0.5, -0.4, 1.0])
    u = np.array([1.0, -2.0, 3.0])
    got = []
    for path in paths:
        dyn = jaxocp.from_mjcf(path)
        qdd = dyn.evaluate(x, u)[3:]
        model = dyn.mjmodel()
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:], data.ctrl[:] = x[:3], x[3:], u
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(qdd, data.qacc, rtol=1e-10)
        got.append(qdd)
    assert np.max(np.abs(got[0] - got[1])) > 1e-3
