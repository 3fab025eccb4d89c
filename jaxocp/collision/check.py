"""The dense collision check of a plan: what the exported trajectory does between the nodes, in C MuJoCo.

Every pair of the scene (kept as rows or not, supported or not) is measured with ``mj_geomDistance`` on the
exported trajectory at :data:`RATE_HZ` and at every node time. A plan is collision-free when every pair stays at
least its margin minus :data:`TOL_M` apart. :func:`dips` tells the collision rounds where to add samples and
which pairs to keep. Distances in m, times in s.
"""

from __future__ import annotations

from jaxocp.trajectory import export_times, sample_states

import numpy as np

RATE_HZ = 1000.0
TOL_M = 1e-6
"""How far (m) below its margin a pair may come on the dense samples and still verify."""
REPORT_CLOSEST = 5


def dense_distances(traj, rate_hz: float = RATE_HZ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times (K,) s, joint positions (K, nq) rad and distances (K, P) m of every pair of the scene."""
    t = np.union1d(export_times(traj, rate_hz), traj.t)
    q = sample_states(traj, t)["q"]
    col = traj.problem.collision
    return t, q, col.scene.distances(q, distmax=max(1.0, col.broad_phase_m + 1.0))


def clearance_check(traj, rate_hz: float = RATE_HZ) -> dict:
    """The closest approach of every pair along the exported trajectory, against its margin: the closest pair,
    its distance (m) and time (s), the least clearance over the margin, the pairs kept and skipped, and whether
    the plan is collision-free (``within``)."""
    col = traj.problem.collision
    scene = col.scene
    report = {
        "rate_hz": rate_hz,
        "margin_m": col.margin_m,
        "pairs": len(scene.pairs),
        "kept": [scene.pairs[i].name for i in (col.kept or ())],
        "skipped": list(scene.skipped),
        "fitted": list(scene.fitted),
        "extra_samples": len(col.extra),
    }
    if not scene.pairs:
        return {**report, "samples": 0, "within": True}
    t, _, d = dense_distances(traj, rate_hz)
    margins = np.array([col.margin_of(p) for p in scene.pairs])
    excess = d - margins[None]
    k, i = np.unravel_index(np.argmin(excess), excess.shape)
    order = np.argsort(excess.min(axis=0))[:REPORT_CLOSEST]
    report.update(
        samples=int(t.size),
        closest_pair=scene.pairs[i].name,
        closest_distance_m=float(d[k, i]),
        closest_t_s=float(t[k]),
        min_clearance_over_margin_m=float(excess[k, i]),
        closest=[{"pair": scene.pairs[j].name, "distance_m": float(d[:, j].min()),
                  "t_s": float(t[np.argmin(d[:, j])]), "margin_m": float(margins[j])} for j in order],
        within=bool(excess[k, i] >= -TOL_M),
    )  # fmt: skip
    return report


def dips(
    traj, intervals: np.ndarray, rate_hz: float = RATE_HZ
) -> tuple[tuple[int, ...], tuple[tuple[int, float], ...]]:
    """Where the rows miss: the supported pairs not kept that come within the broad-phase distance, and (interval,
    s) at every local minimum of a kept pair below its margin (refined on a fine grid around the dense sample).
    ``intervals`` as :func:`jaxocp.transcription.clearance.node_intervals`."""
    col = traj.problem.collision
    scene = col.scene
    t, _, d = dense_distances(traj, rate_hz)
    kept = set(col.kept or ())
    near = tuple(
        i for i, p in enumerate(scene.pairs)
        if p.supported and i not in kept and d[:, i].min() < col.broad_phase_m
    )  # fmt: skip
    a, b = intervals[:, 0].astype(int), intervals[:, 1].astype(int)
    ta, tb = traj.t[a], traj.t[b]
    found = set()
    for i in sorted(kept):
        margin = col.margin_of(scene.pairs[i])
        below = d[:, i] < margin
        if not below.any():
            continue
        for run in np.split(np.nonzero(below)[0], np.nonzero(np.diff(np.nonzero(below)[0]) > 1)[0] + 1):
            j = run[np.argmin(d[run, i])]
            lo, hi = t[max(j - 1, 0)], t[min(j + 1, t.size - 1)]
            fine = np.linspace(lo, hi, 41)
            q = sample_states(traj, fine)["q"]
            tm = fine[np.argmin(scene.distances(q, (i,))[:, 0])]
            k = int(np.nonzero((ta <= tm) & (tm <= tb) & (tb > ta))[0][0])
            found.add((k, float((tm - ta[k]) / (tb[k] - ta[k]))))
    return near, tuple(sorted(found))
