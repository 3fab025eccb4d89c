"""Bounding capsules of mesh geoms: what stands in for a collision mesh whose vertices can be read.

jaxocp measures distances of spheres and capsules only (:mod:`jaxocp.collision.distance`). A collidable mesh geom
whose vertices MuJoCo can load (its file is present, or its vertices are inline in the MJCF) is replaced by a
capsule that encloses every vertex, so a clearance of the capsule is a lower bound on the mesh's: plans stay
conservative, never optimistic. The capsule's axis is the vertices' principal axis; its radius is their largest
distance from that axis; its segment is the shortest one along the axis that keeps every vertex within the
radius. A user's stand-in for the geom (:class:`~jaxocp.collision.scene.StandIn`) takes precedence. Lengths in m,
in the frame of the geom's body.
"""

from __future__ import annotations

from pathlib import Path

from jaxocp.dynamics.mjcf_model import parse

import mujoco
import numpy as np

TEMP_PREFIX = "__jaxocp_fit_"


def bounding_capsule(points: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(radius, start, end) of a capsule around ``points`` (N, 3): axis by principal components, radius the
    largest distance from the axis, the segment as short as that radius allows (a sphere when it has no length)."""
    p = np.asarray(points, dtype=np.float64)
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    axis = vt[0]
    t = (p - c) @ axis
    radial = np.linalg.norm((p - c) - t[:, None] * axis[None], axis=1)
    r = float(radial.max())
    reach = np.sqrt(np.maximum(r * r - radial * radial, 0.0))
    hi, lo = float(np.max(t - reach)), float(np.min(t + reach))
    if hi < lo:  # the radius around the axis already covers the length: shorten to what it must cover
        mid = 0.5 * (hi + lo)
        hi = lo = mid
        r = float(np.max(np.linalg.norm(p - (c + mid * axis), axis=1)))
    # widen by round-off so that every vertex is inside, also after MuJoCo re-derives the capsule's frame
    return r * (1 + 1e-12) + 1e-12, c + lo * axis, c + hi * axis


def _mesh_file(spec: mujoco.MjSpec, folder: Path, name: str) -> Path | None:
    """The file of mesh ``name`` (None for inline vertices)."""
    for m in spec.meshes:
        if m.name == name:
            if not m.file:
                return None
            return folder / (spec.compiler.meshdir or spec.meshdir or "") / m.file
    return None


def mesh_capsules(path: str | Path, names: dict) -> dict[str, tuple[float, np.ndarray, np.ndarray, int]]:
    """Bounding capsules of the collidable mesh geoms of the MJCF at ``path`` whose vertices can be loaded:
    {geom key: (radius, start, end, vertex count)} in the body's frame. ``names`` maps each candidate's key (its
    name, or ``body#k``) to (body name, index k among the body's geoms)."""
    path = Path(path)
    spec = parse(path)
    keep = {}
    for body in spec.bodies:
        for k, g in enumerate(body.geoms):
            key = next((n for n, (b, i) in names.items() if b == (body.name or "world") and i == k), None)
            if g.type == mujoco.mjtGeom.mjGEOM_MESH and key is not None:
                f = _mesh_file(spec, path.parent, g.meshname)
                if f is None or f.is_file():
                    g.name = f"{TEMP_PREFIX}{len(keep)}"
                    keep[g.name] = key
                    continue
            if g.type in (mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_HFIELD):  # its file may be absent
                g.type, g.meshname, g.hfieldname, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, "", "", [1e-3, 0, 0]
    if not keep:
        return {}
    used = {g.meshname for b in spec.bodies for g in b.geoms}
    for asset in [m for m in spec.meshes if m.name not in used] + list(spec.hfields) + list(spec.skins):
        spec.delete(asset)
    for tex in list(spec.textures):
        spec.delete(tex)
    for mat in spec.materials:
        mat.textures = [""] * len(mat.textures)
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.boundmass, spec.compiler.boundinertia = 1e-6, 1e-9  # geometry only: no mass needed
    try:
        model = spec.compile()
    except ValueError:  # a mesh MuJoCo cannot read: those geoms stay skipped
        return {}
    out = {}
    for temp, key in keep.items():
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, temp)
        mid = int(model.geom_dataid[gid])
        adr, num = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[gid])
        v = model.geom_pos[gid] + model.mesh_vert[adr : adr + num] @ R.reshape(3, 3).T
        r, a, b = bounding_capsule(v)
        out[key] = (r, a, b, num)
    return out
