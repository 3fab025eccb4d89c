"""Figures in the style of the paper's Figures 4 and 5: controls, joint positions and joint velocities."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from jaxocp.solution import Solution

import numpy as np


def plot_solutions(
    solutions: Sequence[Solution], labels: Sequence[str], path: str | Path, title: str = "", dense: int = 300
) -> Path:
    """Overlay solutions (one column each of u, q, qd per joint) and save a PNG; returns the path.

    Node values are marked; lines are the Lagrange interpolants on ``dense`` points; dashed lines are the bounds
    of the first solution's problem.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nq = solutions[0].q.shape[1]
    fig, axes = plt.subplots(nq, 3, figsize=(12, 2.4 * nq), sharex="col", squeeze=False)
    for sol, label in zip(solutions, labels, strict=True):
        t = np.linspace(0.0, sol.tf, dense)
        curves = sol.interpolate(t)
        for j in range(nq):
            for col, key in enumerate(("u", "q", "qd")):
                ax = axes[j, col]
                if j < curves[key].shape[1]:
                    (line,) = ax.plot(t, curves[key][:, j], lw=1.2, label=label if j == 0 else None)
                    ax.plot(sol.t, getattr(sol, key)[:, j], "v", ms=3, color=line.get_color())
    units = {"u": "u", "q": "q (rad)", "qd": "qd (rad/s)"}
    prob = solutions[0].problem
    bounds = {"u": prob.u_bounds, "q": prob.q_bounds, "qd": prob.qd_bounds}
    for j in range(nq):
        for col, key in enumerate(("u", "q", "qd")):
            if j < bounds[key].shape[0]:  # the bound intervals, dashed
                for v in bounds[key][j]:
                    axes[j, col].axhline(v, color="0.5", lw=0.8, ls="--")
            axes[j, col].set_ylabel(f"{units[key]} {j + 1}")
            axes[j, col].grid(alpha=0.3)
    for col in range(3):
        axes[-1, col].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
