"""Figures: one axis per joint and quantity, bounds and active arcs drawn, several solutions overlaid."""

from __future__ import annotations

import subprocess
import sys

import jaxocp

import pytest


@pytest.fixture(scope="module")
def loads():
    base = jaxocp.preset("r3m2", dynamics="ref", nodes=12)
    return [jaxocp.solve(base.replace(load_kg=m), open_loop=False) for m in (0.0, 15.0)]


def test_figure_axes_bounds_and_active_arcs(loads):
    fig = loads[0].plot(others=loads[1:])
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 9  # 3 joints x (control %, q, qd)
    u_ax = visible[0]
    assert u_ax.get_ylabel().startswith("u1") and "% of limit" in u_ax.get_ylabel()
    assert [t.get_text() for t in u_ax.get_legend().get_texts()][1].startswith("ipopt, 15 kg")
    assert len(u_ax.lines) >= 2 * 2 + 2  # two solutions (line + node markers) and the +-100 % bounds
    assert len(u_ax.patches) >= 1  # the bang-bang arcs of the time-optimal controls are shaded
    assert visible[1].get_ylabel() == "q1\nq (rad)" and visible[2].get_ylabel() == "q1\nqd (rad/s)"


def test_cli_plot_from_saved_solutions(loads, tmp_path):
    paths = [s.save(tmp_path / f"s{i}.json") for i, s in enumerate(loads)]
    out = tmp_path / "fig.png"
    cmd = [sys.executable, "-m", "jaxocp.cli", "plot", *map(str, paths), "--out", str(out), "--labels", "0 kg,15 kg"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert out.stat().st_size > 20_000 and out.read_bytes()[:4] == b"\x89PNG"
    bad = subprocess.run([*cmd[:-2], "--labels", "one"], capture_output=True, text=True, timeout=600)
    assert bad.returncode == 1 and "--labels needs 2 names" in bad.stderr
