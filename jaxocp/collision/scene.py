"""Which geoms of a model can collide, read with C MuJoCo (no JAX): the collision scene of a problem.

The pairs are MuJoCo's own: the model is compiled as the planner loads it (meshes whose files are absent
dropped), every geom's margin is made huge and ``mj_collision`` runs once, so contype/conaffinity, ``<contact>
<exclude>``, explicit ``<pair>`` elements, geoms of one body and of parent and child bodies (``filterparent``) and
static-static pairs are filtered exactly as the simulator filters them. Mesh geoms that could collide but are not
in the compiled model (their files are absent) are reported as skipped, never treated as free space; a capsule
stand-in (radius and end points in the body's frame, m) replaces one. A mesh whose vertices load is replaced by
its bounding capsule (:mod:`jaxocp.collision.capsules`), and reported as fitted.

Distances are in m. A pair is "self" (two moving bodies) or "scene" (a moving body and a static one).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

from jaxocp.collision.capsules import mesh_capsules
from jaxocp.dynamics.mjcf_model import apply_changes, compile_spec, lock_joints, parse, strip_assets
from jaxocp.errors import JaxocpInputError

import mujoco
import numpy as np

MARGIN_M = 0.005
"""Default clearance (m) every kept pair keeps along the exported trajectory."""
BROAD_PHASE_M = 0.15
"""A pair is kept as constraint rows when it comes within this distance (m) of touching along the initial guess
or a solution (the rest are checked densely after every solve and added when they come that near)."""
SWEPT = ("sphere", "capsule")
"""Geom types with a closed-form swept distance: every supported pair has one of them (see
:mod:`jaxocp.collision.distance`)."""
OTHER = ("plane", "box", "cylinder")
_TYPE_NAMES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
    int(mujoco.mjtGeom.mjGEOM_SDF): "sdf",
}


@dataclass(frozen=True)
class Geom:
    """One collision geom: index in the model, name (``body#k`` when unnamed), body, type and MuJoCo size."""

    id: int
    name: str
    body: str
    type: str
    size: tuple[float, float, float]
    moving: bool


@dataclass(frozen=True)
class Pair:
    """Two geoms that MuJoCo would collide. ``a`` is the swept geom (sphere or capsule) when the pair is
    supported; an unsupported pair (e.g. box-box) is still checked densely but gets no constraint rows."""

    a: Geom
    b: Geom
    kind: str
    """"self" (two moving bodies) or "scene" (one static)."""

    @property
    def name(self) -> str:
        return f"{self.a.name}/{self.b.name}"

    @property
    def supported(self) -> bool:
        return self.a.type in SWEPT and self.b.type in SWEPT + OTHER


@dataclass(frozen=True)
class StandIn:
    """A capsule that replaces a mesh geom for collisions: radius (m) and its two end points (m) in the frame of
    the geom's body."""

    radius_m: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]

    @classmethod
    def parse(cls, name: str, value) -> StandIn:
        """From a StandIn, a dict {"radius_m", "start", "end"} or 7 numbers (radius, start xyz, end xyz)."""
        if isinstance(value, StandIn):
            return value
        try:
            if isinstance(value, dict):
                nums = [value["radius_m"], *value["start"], *value["end"]]
            else:
                nums = [float(v) for v in value]
            nums = [float(v) for v in nums]
        except (KeyError, TypeError, ValueError):
            nums = []
        if len(nums) != 7 or not np.all(np.isfinite(nums)) or nums[0] <= 0:
            raise JaxocpInputError(
                f"stand-in for geom {name!r} must be a radius > 0 m and two end points (7 finite numbers: r, x0, "
                f"y0, z0, x1, y1, z1 in the body's frame), got {value!r}"
            )
        return cls(nums[0], tuple(nums[1:4]), tuple(nums[4:7]))


@dataclass(frozen=True, eq=False)
class CollisionScene:
    """The collision geometry of one model: the C model (geometry only), its candidate pairs and what was
    skipped (a line per geom or pair, with the reason)."""

    model: mujoco.MjModel = field(repr=False)
    geoms: tuple[Geom, ...]
    pairs: tuple[Pair, ...]
    skipped: tuple[str, ...]
    label: str
    fitted: tuple[str, ...] = ()
    """A line per mesh geom replaced by its bounding capsule."""

    @functools.cached_property
    def _data(self) -> mujoco.MjData:
        return mujoco.MjData(self.model)

    def distances(self, q: np.ndarray, pairs: tuple[int, ...] | None = None, distmax: float = 1.0) -> np.ndarray:
        """Signed distances (m) of the pairs (default all) at joint positions q (nq,), from C MuJoCo's
        ``mj_geomDistance`` (capped at ``distmax``); (len(q), P) for q (K, nq)."""
        q = np.asarray(q, dtype=np.float64)
        idx = range(len(self.pairs)) if pairs is None else pairs
        ids = [(self.pairs[i].a.id, self.pairs[i].b.id) for i in idx]
        rows = np.atleast_2d(q)
        out = np.empty((rows.shape[0], len(ids)))
        m, d = self.model, self._data
        for k, qk in enumerate(rows):
            d.qpos[:] = qk
            mujoco.mj_kinematics(m, d)
            for j, (a, b) in enumerate(ids):
                out[k, j] = mujoco.mj_geomDistance(m, d, a, b, distmax, None)
        return out if q.ndim == 2 else out[0]

    def to_dict(self) -> dict:
        return {
            "pairs": [{"name": p.name, "kind": p.kind, "supported": p.supported} for p in self.pairs],
            "skipped": list(self.skipped),
            "fitted": list(self.fitted),
        }


def _geom_name(model: mujoco.MjModel, i: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i)
    if name:
        return name
    body = int(model.geom_bodyid[i])
    same = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) == body]
    return f"{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or 'world'}#{same.index(i)}"


def _collides(spec_geom) -> bool:
    return bool(spec_geom.contype or spec_geom.conaffinity)


def _apply_stand_ins(
    spec: mujoco.MjSpec, stand_ins: dict[str, StandIn], label: str, path: str
) -> tuple[list[str], list[str]]:
    """Replace the collidable mesh geoms by capsules: the user's stand-ins, else bounding capsules of the meshes
    whose vertices can be loaded (:mod:`jaxocp.collision.capsules`). Returns the skipped lines of the mesh geoms
    left (their files are absent) and a line per fitted capsule."""
    by_name, where = {}, {}
    for body in spec.bodies:
        for k, g in enumerate(body.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_MESH and _collides(g):
                name = g.name or f"{body.name or 'world'}#{k}"
                by_name[name], where[name] = g, (body.name or "world", k)
    unknown = sorted(set(stand_ins) - set(by_name))
    if unknown:
        raise JaxocpInputError(
            f"{label}: stand-ins name geoms that are not collidable mesh geoms: {unknown}; those are "
            f"{sorted(by_name) or 'none'}"
        )
    todo = {n: w for n, w in where.items() if n not in stand_ins}
    fits = mesh_capsules(path, todo) if todo else {}
    skipped, fitted = [], []
    for name, g in by_name.items():
        if name not in stand_ins and name not in fits:
            skipped.append(
                f"geom {name} (mesh {g.meshname!r}) is not checked: its file is absent and jaxocp computes no "
                "mesh distances; give it a capsule stand-in (CLI --stand-in NAME=r,x0,y0,z0,x1,y1,z1)"
            )
            continue
        if name in stand_ins:
            s = stand_ins[name]
        else:
            r, a, b, count = fits[name]
            s = StandIn(r, tuple(float(v) for v in a), tuple(float(v) for v in b))
            fitted.append(
                f"geom {name} (mesh {g.meshname!r}): a bounding capsule of its {count} vertices, radius {r:.4g} m, "
                f"{float(np.linalg.norm(b - a)):.4g} m long (distances to it are lower bounds of the mesh's)"
            )
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.meshname = ""
        g.size = [s.radius_m, 0.0, 0.0]
        g.fromto = [*s.start, *s.end]
        g.mass, g.density = 0.0, 0.0
        if not g.name:
            g.name = name
    return skipped, fitted


@functools.lru_cache(maxsize=32)
def _scene(path: str, lock: tuple[str, ...], changes: tuple, stand_ins: tuple) -> CollisionScene:
    label = path
    spec = parse(path)
    skipped, fitted = _apply_stand_ins(spec, dict(stand_ins), label, path)
    strip_assets(spec, Path(path).parent, label)
    model = compile_spec(spec, label)
    if lock:
        lock_joints(spec, lock, label, model)
        model = compile_spec(spec, label)
    if changes:
        apply_changes(model, dict(changes))
    weld = np.asarray(model.body_weldid)
    geoms = []
    for i in range(model.ngeom):
        body = int(model.geom_bodyid[i])
        geoms.append(
            Geom(
                i,
                _geom_name(model, i),
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or "world",
                _TYPE_NAMES.get(int(model.geom_type[i]), "other"),
                tuple(float(v) for v in model.geom_size[i]),
                bool(weld[body] != 0),
            )
        )
    pairs = []
    for a, b in _mujoco_pairs(model):
        ga, gb = geoms[a], geoms[b]
        if gb.type in SWEPT and ga.type not in SWEPT:  # the swept geom first
            ga, gb = gb, ga
        elif ga.type in SWEPT and gb.type in SWEPT and not ga.moving:
            ga, gb = gb, ga
        pair = Pair(ga, gb, "self" if ga.moving and gb.moving else "scene")
        pairs.append(pair)
        if not pair.supported:
            skipped.append(
                f"pair {pair.name} ({ga.type}-{gb.type}) gets no constraint rows (one geom must be a sphere or "
                "capsule); it is still checked densely"
            )
    return CollisionScene(model, tuple(geoms), tuple(pairs), tuple(skipped), label, tuple(fitted))


def _mujoco_pairs(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """The geom pairs MuJoCo's collision filter lets through: for each pair of geoms, ``mj_collision`` with only
    those two geoms switched on (their own contype and conaffinity) and huge margins, so that every filter rule
    applies as in the simulator and no contact buffer can overflow."""
    if model.ngeom < 2:
        return []
    m = model.__copy__()
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.geom_margin[:] = 1e3
    m.body_margin[:] = 1e3  # the broad phase reads the bodies' margins, set from their geoms' at compile time
    if m.npair:
        m.pair_margin[:] = 1e3
    contype, conaffinity = np.array(model.geom_contype), np.array(model.geom_conaffinity)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    weld = np.asarray(model.body_weldid)[np.asarray(model.geom_bodyid)]
    found = []
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            if weld[a] == 0 and weld[b] == 0:  # two static geoms never collide
                continue
            m.geom_contype[:], m.geom_conaffinity[:] = 0, 0
            m.geom_contype[[a, b]], m.geom_conaffinity[[a, b]] = contype[[a, b]], conaffinity[[a, b]]
            mujoco.mj_collision(m, d)
            geoms = np.asarray(d.contact.geom[: d.ncon])
            if d.ncon and ((geoms.min(axis=1) == a) & (geoms.max(axis=1) == b)).any():
                found.append((a, b))
    return found


def collision_scene(dyn, stand_ins: dict | None = None) -> CollisionScene | None:
    """The collision scene of an MJCF model's dynamics (None for a model without an MJCF file)."""
    if dyn.mjcf_path is None:
        return None
    stand = tuple(sorted((str(k), StandIn.parse(k, v)) for k, v in (stand_ins or {}).items()))
    given = dyn.source.get("changes") or {}
    changes = tuple(
        sorted((str(k), np.asarray(v).item() if np.ndim(v) == 0 else tuple(np.ravel(v))) for k, v in given.items())
    )
    scene = _scene(str(dyn.mjcf_path), tuple(dyn.lock), changes, stand)
    if scene.model.nq != dyn.nq:
        raise JaxocpInputError(
            f"{dyn.mjcf_path}: the collision model has {scene.model.nq} joint positions, the dynamics {dyn.nq}"
        )
    return scene
