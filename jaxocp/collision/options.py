"""The collision part of a problem: the user's settings and what they resolve to for one task.

``Collision(margin_m=0.005, margins={"self": 0.002, "link4_c/box": 0.02}, stand_ins={...})`` is what a user
passes (``TimeOptimalProblem(collision=...)``; True and "auto" mean the defaults). The problem resolves it: the
scene of its model (:mod:`jaxocp.collision.scene`), the pairs kept as constraint rows (the broad phase along the
initial straight-line path) and the start, goal and waypoints checked for contact before anything compiles.
Distances and margins in m.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from jaxocp.collision.scene import BROAD_PHASE_M, MARGIN_M, CollisionScene, Pair, StandIn, collision_scene
from jaxocp.errors import JaxocpInputError

import numpy as np

PATH_POINTS = 41
"""Points per leg of the straight joint-space path on which the broad phase measures the pairs."""


def _distance(name: str, value, allow_zero: bool = True) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise JaxocpInputError(f"{name} must be a distance in m, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise JaxocpInputError(f"{name} must be a finite distance >= 0 m, got {value!r}")
    return v


@dataclass(frozen=True, eq=False)
class Collision:
    """Collision avoidance settings and their resolution for one problem.

    Attributes:
      margin_m: clearance (m, >= 0) every pair keeps along the exported trajectory.
      margins: per pair class ("self", "scene") or pair name ("geom_a/geom_b", either order), m.
      stand_ins: capsules for mesh geoms: ``{geom name: StandIn or (r, x0, y0, z0, x1, y1, z1)}`` (m, body frame).
      broad_phase_m: pairs within this distance (m) of touching along the path get constraint rows.
      required: the user asked for it (True): a model without collision pairs is then reported, not an error.
      scene, kept, extra: resolved by the problem (the pairs of the scene kept as rows, and the extra
        (interval, s) samples the dense check added).
    """

    margin_m: float = MARGIN_M
    margins: dict = field(default_factory=dict)
    stand_ins: dict = field(default_factory=dict)
    broad_phase_m: float = BROAD_PHASE_M
    required: bool = False
    scene: CollisionScene | None = None
    kept: tuple[int, ...] | None = None
    extra: tuple[tuple[int, float], ...] = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "margin_m", _distance("collision margin_m", self.margin_m))
        set_(self, "broad_phase_m", _distance("collision broad_phase_m", self.broad_phase_m))
        if not isinstance(self.margins, dict):
            raise JaxocpInputError(f"collision margins must be a dict of pair class or name -> m, got {self.margins!r}")
        set_(self, "margins", {str(k): _distance(f"collision margins[{k!r}]", v) for k, v in self.margins.items()})
        if not isinstance(self.stand_ins, dict):
            raise JaxocpInputError(
                f"collision stand_ins must be a dict of geom name -> capsule, got {self.stand_ins!r}"
            )

    def margin_of(self, pair: Pair) -> float:
        """The margin (m) of a pair: its own, its class's, or :attr:`margin_m`."""
        for key in (pair.name, f"{pair.b.name}/{pair.a.name}", pair.kind):
            if key in self.margins:
                return self.margins[key]
        return self.margin_m

    @property
    def active(self) -> bool:
        """Whether the problem has constraint rows (kept pairs)."""
        return bool(self.kept)

    def replace(self, **changes) -> Collision:
        return dataclasses.replace(self, **changes)

    def supported(self) -> tuple[int, ...]:
        return tuple(i for i, p in enumerate(self.scene.pairs) if p.supported)

    def near(self, q_path: np.ndarray) -> tuple[int, ...]:
        """The supported pairs within :attr:`broad_phase_m` of touching anywhere on the joint positions
        ``q_path`` (K, nq) rad."""
        idx = self.supported()
        if not idx:
            return ()
        d = self.scene.distances(q_path, idx, distmax=self.broad_phase_m + 1.0)
        return tuple(i for i, dmin in zip(idx, d.min(axis=0), strict=True) if dmin < self.broad_phase_m)

    def settings(self) -> dict:
        """The user's settings, as :func:`resolve` takes them back (a problem record's "collision")."""
        stand = {k: StandIn.parse(k, v) for k, v in self.stand_ins.items()}
        return {
            "margin_m": self.margin_m,
            "margins": dict(self.margins),
            "stand_ins": {k: [v.radius_m, *v.start, *v.end] for k, v in stand.items()},
            "broad_phase_m": self.broad_phase_m,
        }

    def to_dict(self) -> dict:
        scene = self.scene
        return {
            "margin_m": self.margin_m,
            "margins": dict(self.margins),
            "broad_phase_m": self.broad_phase_m,
            "pairs": [] if scene is None else [p.name for p in scene.pairs],
            "kept": [] if scene is None or not self.kept else [scene.pairs[i].name for i in self.kept],
            "skipped": [] if scene is None else list(scene.skipped),
            "fitted": [] if scene is None else list(scene.fitted),
            "stand_ins": sorted(self.stand_ins),
            "extra_samples": len(self.extra),
        }


def resolve(value, problem) -> Collision | None:
    """The problem's :class:`Collision` from the user's value (None/False: off; True, "auto", a dict or a
    Collision: on), with its scene, the start/goal/waypoint check and the kept pairs; None when the model has
    nothing to check."""
    if value is None or value is False or value == "off":
        return None
    if value is True or value == "on":
        col = Collision(required=True)
    elif value == "auto":
        col = Collision()
    elif isinstance(value, dict):
        unknown = set(value) - {"margin_m", "margins", "stand_ins", "broad_phase_m"}
        if unknown:
            raise JaxocpInputError(
                f"collision has no settings {sorted(unknown)}; allowed: margin_m, margins, stand_ins, broad_phase_m"
            )
        col = Collision(required=True, **value)
    elif isinstance(value, Collision):
        col = value
    else:
        raise JaxocpInputError(f"collision must be True, False, 'auto', a dict or a jaxocp.Collision, got {value!r}")
    scene = col.scene or collision_scene(problem.dynamics, col.stand_ins)
    if scene is None:
        if col.required:
            raise JaxocpInputError(
                f"collision avoidance needs an MJCF model's geoms; model {problem.dynamics.name} "
                f"({problem.dynamics.kind}) has no MJCF file"
            )
        return None
    if not scene.pairs and not scene.skipped:
        return None
    col = col.replace(scene=scene)
    _check_points(col, problem)
    if col.kept is None:
        col = col.replace(kept=col.near(straight_path(problem)))
    return col


def straight_path(problem, points: int = PATH_POINTS) -> np.ndarray:
    """Joint positions (K, nq) rad along the straight joint-space path through the task's fixed points."""
    q, _ = problem.knots()
    s = np.linspace(0.0, 1.0, points)[:, None]
    return np.concatenate([q[k][None] + s * (q[k + 1] - q[k])[None] for k in range(len(q) - 1)])


def _check_points(col: Collision, problem) -> None:
    """A start, goal or waypoint closer than its margin to a pair's contact is an input error."""
    if not col.scene.pairs:
        return
    points = [("q0", problem.q0)] + [(f"via[{j}].q", w.q) for j, w in enumerate(problem.via)] + [("qf", problem.qf)]
    for label, q in points:
        d = col.scene.distances(q, distmax=1.0)
        margins = np.array([col.margin_of(p) for p in col.scene.pairs])
        bad = np.nonzero(d < margins - 1e-9)[0]
        if bad.size:
            i = int(bad[np.argmin(d[bad] - margins[bad])])
            pair = col.scene.pairs[i]
            what = "in collision" if d[i] < 0 else "closer than the margin"
            raise JaxocpInputError(
                f"{label} is {what}: geoms {pair.a.name} and {pair.b.name} are {d[i]:.6g} m apart (margin "
                f"{margins[i]:g} m); move the point or lower the margin (collision margins[{pair.name!r}])"
            )
