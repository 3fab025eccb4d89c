"""Sharded sweeps: the batch split over several (virtual CPU) devices gives the single-device results, in order."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import jaxocp
from jaxocp.errors import JaxocpInputError
from jaxocp.solvers import batching

import jax
import pytest

# Runs in a fresh process: the device count is fixed when jax starts.
SHARDED_VS_SINGLE = textwrap.dedent(
    """
    import json
    import jaxocp
    from jaxocp.sweep import random_tasks
    import jax

    problems = random_tasks(jaxocp.preset("r3m2", nodes=12, dynamics="ref"), 6, seed=3)  # 6 % 4 != 0: padding
    runs = {
        "single_map": jaxocp.solve_batch(problems, batch_mode="map"),
        "all_map": jaxocp.solve_batch(problems, devices="all"),
        "two_vmap": jaxocp.solve_batch(problems, devices=2, batch_mode="vmap"),
    }
    print(json.dumps({
        "device_count": jax.device_count(),
        "q0": [list(p.q0) for p in problems],
        "runs": {k: {"tf": [s.tf for s in v], "it": [s.iterations for s in v], "status": [s.status for s in v],
                     "q_first": [list(s.q[0]) for s in v], "devices": v[0].timings["devices"],
                     "mode": v[0].timings["batch_mode"]} for k, v in runs.items()},
    }))
    """
)


def test_sharded_sweep_equals_single_device_sweep():
    """Twice: the second process runs the executables the first stored, each on the devices it was compiled for
    (1, 4 and 2 of the 4), with the same results."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4")
    outs = []
    for _ in range(2):
        res = subprocess.run(
            [sys.executable, "-c", SHARDED_VS_SINGLE], capture_output=True, text=True, timeout=600, env=env
        )
        assert res.returncode == 0, res.stderr[-3000:]
        outs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    assert outs[1] == outs[0]
    out = outs[0]
    assert out["device_count"] == 4
    runs = out["runs"]
    assert (runs["single_map"]["devices"], runs["all_map"]["devices"], runs["two_vmap"]["devices"]) == (1, 4, 2)
    assert runs["all_map"]["mode"] == "map" and runs["two_vmap"]["mode"] == "vmap"
    ref = runs["single_map"]
    assert all(s == "converged" for s in ref["status"])
    for name in ("all_map", "two_vmap"):
        run = runs[name]
        assert len(run["tf"]) == 6 and run["status"] == ref["status"]
        # gathered in input order: member i starts at task i's q0 and has task i's t_f
        assert run["q_first"] == out["q0"]
        for a, b in zip(run["tf"], ref["tf"], strict=True):
            assert abs(a - b) <= 1e-9 * b
    assert len(set(round(t, 6) for t in ref["tf"])) == 6  # distinct tasks, so a permutation would show


@pytest.mark.parametrize(
    ("devices", "match"),
    [(0, "between 1 and"), (len(jax.local_devices()) + 1, "between 1 and"), ("some", "'all', a count"), ([], "list")],
)
def test_bad_devices(devices, match):
    with pytest.raises(JaxocpInputError, match=match):
        batching.resolve_devices(devices)


def test_bad_batch_mode():
    p = jaxocp.preset("r3m2", nodes=8, dynamics="ref")
    with pytest.raises(JaxocpInputError, match="batch_mode must be one of"):
        jaxocp.sweep(p, loads=[0.0], batch_mode="pmap")


def test_auto_mode_is_map_on_cpu_and_continuous_on_one_accelerator():
    cpu = jax.local_devices()[0]
    assert batching.resolve_mode("auto", [cpu]) == ("map" if cpu.platform == "cpu" else "continuous")
    assert batching.resolve_mode("vmap", [cpu]) == "vmap"


def test_auto_mode_queues_batches_on_one_accelerator():
    class Accelerator:  # what resolve_mode and default_slots read of a device
        platform = "gpu"

    gpu, cpu = Accelerator(), jax.devices("cpu")[0]
    assert batching.resolve_mode("auto", [gpu]) == "continuous"
    assert batching.resolve_mode("auto", [gpu, gpu]) == "vmap"  # continuous runs on one device
    assert batching.resolve_mode("auto", [cpu]) == "map"
    assert batching.resolve_mode("vmap", [gpu]) == "vmap"  # a mode given is kept
    assert batching.resolve_mode("map", [gpu]) == "map"
    assert (batching.default_slots([gpu]), batching.default_slots([cpu])) == (1024, 64)
