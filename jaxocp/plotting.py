"""Figures in the style of the paper's Figures 4 and 5: per joint, the control effort in % of its limit, the
position and the velocity over time, with the bounds drawn and the arcs where a bound is active marked; several
solutions (a payload sweep) overlaid with a legend."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from jaxocp.errors import JaxocpInputError

import numpy as np

if TYPE_CHECKING:  # plotting reads a solution's attributes; the solution module calls into this one
    from jaxocp.solution import Solution

ACTIVE_TOL = 1e-3
"""A node value within this fraction of its range's half-width of a bound counts as on the bound."""


def _percent(values: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Values as % of their limit: 100 at the upper bound, -100 at the lower one (through the range's centre)."""
    centre, half = bounds.mean(axis=1), 0.5 * (bounds[:, 1] - bounds[:, 0])
    return 100.0 * (values - centre) / half


def _active_spans(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """Time spans (s) of consecutive nodes that are on a bound."""
    spans, start = [], None
    for k, flag in enumerate(on):
        if flag and start is None:
            start = k
        if start is not None and (not flag or k == len(on) - 1):
            end = k if flag else k - 1
            if end > start:
                spans.append((t[start], t[end]))
            start = None
    return spans


def plot_solutions(
    solutions: Sequence[Solution],
    labels: Sequence[str] | None = None,
    path: str | Path | None = None,
    title: str = "",
    dense: int = 400,
    interp: str = "auto",
):
    """Overlay solutions (rows: joints; columns: control in % of its limit, q, qd) and save a PNG if ``path``.

    Lines are the exported trajectory (``interp="lgl"``: the collocation polynomial), markers the nodes, dashed
    lines the bounds (of the first solution's problem), shaded spans the arcs where a bound is active.
    Returns the path (or the matplotlib figure when ``path`` is None).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not solutions:
        raise JaxocpInputError("plot needs at least one solution")
    labels = labels or [f"{s.solver}, {s.problem.load_kg:g} kg: t_f = {s.tf:.5f} s" for s in solutions]
    prob = solutions[0].problem
    dyn = prob.dynamics
    nq, nu = dyn.nq, dyn.nu
    rows = max(nq, nu)
    fig, axes = plt.subplots(rows, 3, figsize=(13, 2.3 * rows + 0.8), sharex=True, squeeze=False)
    bounds = {"q": prob.q_bounds, "qd": prob.qd_bounds}
    for sol, label in zip(solutions, labels, strict=True):
        t = np.linspace(0.0, sol.tf, dense)
        curve = sol.sample(t, interp=interp)
        u_pct, u_nodes = _percent(curve["u"], sol.problem.u_bounds), _percent(sol.u, sol.problem.u_bounds)
        color = None
        for j in range(rows):
            if j < nu:
                (line,) = axes[j, 0].plot(t, u_pct[:, j], lw=1.2, label=label if j == 0 else None, color=color)
                color = line.get_color()
                axes[j, 0].plot(sol.t, u_nodes[:, j], "v", ms=3, color=color)
                _shade(axes[j, 0], sol.t, np.abs(u_nodes[:, j]) >= 100 * (1 - ACTIVE_TOL), color)
            for col, key in ((1, "q"), (2, "qd")):
                if j >= nq:
                    continue
                ax = axes[j, col]
                (line,) = ax.plot(t, curve[key][:, j], lw=1.2, color=color)
                color = line.get_color()
                nodes = getattr(sol, key)[:, j]
                ax.plot(sol.t, nodes, "v", ms=3, color=color)
                b = sol.problem.q_bounds if key == "q" else sol.problem.qd_bounds
                half = 0.5 * (b[j, 1] - b[j, 0])
                on = (nodes >= b[j, 1] - ACTIVE_TOL * half) | (nodes <= b[j, 0] + ACTIVE_TOL * half)
                _shade(ax, sol.t, on, color)
    first = solutions[0]
    if first.problem.via and first.legs:  # legs shaded alternately, waypoints marked at their times
        knots, _ = first.problem.knots()
        for j in range(rows):
            for col in range(3):
                for k, g in enumerate(first.legs):
                    if k % 2:
                        axes[j, col].axvspan(g["start_s"], g["end_s"], color="0.85", alpha=0.35, lw=0)
            if j < nq:
                ends = [g["end_s"] for g in first.legs[:-1]]
                axes[j, 1].plot(
                    ends, knots[1:-1, j], "o", ms=6, mfc="none", color="k", label="waypoints" if j == 0 else None
                )
        axes[0, 1].legend(fontsize=8, loc="best")
    units = {"q": "rad", "qd": "rad/s"}
    for j in range(rows):
        if j < nu:
            axes[j, 0].axhline(100, color="0.5", lw=0.8, ls="--")
            axes[j, 0].axhline(-100, color="0.5", lw=0.8, ls="--")
            axes[j, 0].set_ylabel(f"{dyn.actuator_names[j]}\n% of limit")
        else:
            axes[j, 0].set_visible(False)
        for col, key in ((1, "q"), (2, "qd")):
            ax = axes[j, col]
            if j >= nq:
                ax.set_visible(False)
                continue
            for v in bounds[key][j]:
                ax.axhline(v, color="0.5", lw=0.8, ls="--")
            ax.set_ylabel(f"{dyn.joint_names[j]}\n{key} ({units[key]})")
        for col in range(3):
            axes[j, col].grid(alpha=0.3)
    for col, name in enumerate(("control effort", "position", "velocity")):
        axes[0, col].set_title(name)
        axes[-1, col].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=8, loc="best")
    legs = f", {len(prob.via) + 1} legs (grey: every second leg; circles: waypoints)" if prob.via else ""
    fig.suptitle(title or f"{prob.name}: {prob.nodes} nodes{legs} (shaded: a bound is active; dashed: the bounds)")
    fig.tight_layout()
    if path is None:
        return fig
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _shade(ax, t: np.ndarray, on: np.ndarray, color) -> None:
    for a, b in _active_spans(t, on):
        ax.axvspan(a, b, color=color, alpha=0.12, lw=0)


def plot_sweep(rows: list[dict], out: str | Path, title: str = "") -> Path:
    """t_f (s) of a sweep's converged tasks over what the sweep varied: the load (kg) when it varies, else a 2-D
    map over the two goal joints that vary most (colour t_f); the other tasks marked by status. ``rows`` as in a
    sweep table (:mod:`jaxocp.distributed`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        raise JaxocpInputError("the sweep table has no rows to plot")
    ok = [r for r in rows if r["status"] == "converged"]
    load = np.array([float(r["load_kg"]) for r in rows])
    qf = np.array([[float(v) for v in r["qf"].split()] for r in rows])
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    good = np.array([r["status"] == "converged" for r in rows])
    tf = np.array([float(r["tf_s"]) if r["status"] == "converged" else np.nan for r in rows])
    if np.ptp(load) > 0:
        ax.plot(load[good], tf[good], "o", ms=4, label=f"converged ({len(ok)})")
        ax.set_xlabel("load (kg)")
        ax.set_ylabel("t_f (s)")
        for x in load[~good]:
            ax.axvline(x, color="r", lw=0.6, alpha=0.5)
    else:
        i, j = np.argsort(-np.ptp(qf, axis=0))[:2]
        sc = ax.scatter(qf[good, i], qf[good, j], c=tf[good], s=18, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="t_f (s)")
        ax.plot(qf[~good, i], qf[~good, j], "rx", ms=5, label="not converged")
        ax.set_xlabel(f"goal joint {i + 1} (rad)")
        ax.set_ylabel(f"goal joint {j + 1} (rad)")
    ax.set_title(title or f"sweep: {len(ok)}/{len(rows)} converged")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
