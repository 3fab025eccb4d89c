"""Signed distances of geom pairs as differentiable JAX functions of the joint positions q (rad, m).

The geoms' poses come from MJX's own forward kinematics (``mjx.kinematics`` on the collision model of
:mod:`jaxocp.collision.scene`). Every supported pair has a swept geom A, the segment a0 + s (a1 - a0), s in
[0, 1], of a capsule (a point for a sphere) with radius r_A, and a convex geom B with an exact signed distance
function sdf_B (plane: the half space below it, sphere, capsule, capped cylinder, box). Then

    d = min_s sdf_B(a(s)) - r_A,

and since sdf_B of a convex set is convex, the minimum over s is found by golden-section search, run on
values without derivatives. The derivatives of d are those of sdf_B(a(s*)) - r_A at the minimiser s*
(the envelope theorem): exact first derivatives; the second omit the motion of s* with q (exact where s* sits at
an end of the segment, a Hessian approximation elsewhere). Distances in m. Positive outside, negative inside.
"""

from __future__ import annotations

import functools

import jaxocp._setup  # noqa: F401  (x64, XLA flags, quiet MJX import)
from jaxocp.collision.scene import CollisionScene

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

mjx = jaxocp._setup.mjx
GOLDEN_ITERATIONS = 60
"""Golden-section steps: the bracket of s* shrinks to 0.618^60 = 3e-13 of the segment."""
_TYPES = {"plane": 0, "sphere": 1, "capsule": 2, "cylinder": 3, "box": 4}


def _norm(v):
    """|v| along the last axis, with a finite derivative at 0."""
    n2 = jnp.sum(v * v, axis=-1)
    ok = n2 > 1e-30
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, n2, 1.0)), 0.0)


def sdf(kind: int, p, size):
    """Signed distance (m) of points p (..., 3), in a geom's frame, to a geom of type ``kind`` with MuJoCo
    sizes ``size`` (..., 3)."""
    if kind == _TYPES["plane"]:
        return p[..., 2]
    if kind == _TYPES["sphere"]:
        return _norm(p) - size[..., 0]
    if kind == _TYPES["capsule"]:
        axis = jnp.clip(p[..., 2], -size[..., 1], size[..., 1])
        return _norm(p - jnp.stack([jnp.zeros_like(axis), jnp.zeros_like(axis), axis], -1)) - size[..., 0]
    if kind == _TYPES["cylinder"]:
        d = jnp.stack([_norm(p[..., :2]) - size[..., 0], jnp.abs(p[..., 2]) - size[..., 1]], -1)
        return jnp.minimum(jnp.max(d, -1), 0.0) + _norm(jnp.maximum(d, 0.0))
    if kind == _TYPES["box"]:
        d = jnp.abs(p) - size
        return jnp.minimum(jnp.max(d, -1), 0.0) + _norm(jnp.maximum(d, 0.0))
    raise ValueError(f"no signed distance for geom type {kind}")


def _on_segment(kind: int, s, a0, a1, c, R, size):
    """sdf_B at a0 + s (a1 - a0) for pairs stacked along axis 0 (B at c with rotation R, sizes ``size``)."""
    p = a0 + s[:, None] * (a1 - a0)
    return sdf(kind, jnp.einsum("pji,pj->pi", R, p - c), size)


def _segment_argmin(kind: int, a0, a1, c, R, size):
    """The minimiser s* in [0, 1] of sdf_B along each segment (golden section, then the ends compared: a minimum
    at an end is then exact), without derivatives."""
    a0, a1, c, R = (jax.lax.stop_gradient(v) for v in (a0, a1, c, R))
    g = 0.5 * (np.sqrt(5.0) - 1.0)

    def step(_, bracket):
        lo, hi = bracket
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        left = _on_segment(kind, x1, a0, a1, c, R, size) < _on_segment(kind, x2, a0, a1, c, R, size)
        return jnp.where(left, lo, x1), jnp.where(left, x2, hi)

    ones = jnp.ones(a0.shape[0])
    lo, hi = jax.lax.fori_loop(0, GOLDEN_ITERATIONS, step, (0.0 * ones, ones))
    cand = jnp.stack([0.5 * (lo + hi), 0.0 * ones, ones])
    vals = jnp.stack([_on_segment(kind, s, a0, a1, c, R, size) for s in cand])
    return jnp.take_along_axis(cand, jnp.argmin(vals, axis=0)[None], axis=0)[0]


@functools.lru_cache(maxsize=64)
def pair_distance_fn(scene: CollisionScene, pairs: tuple[int, ...]):
    """``f(q) -> (P,)``: the signed distances (m) of ``scene.pairs[i]`` for i in ``pairs`` (all supported) at joint
    positions q (nq,) in rad, differentiable twice in q. ``f.closest(q)`` gives the minimisers s* (no
    derivatives) and ``f.at(q, s)`` the closed form at fixed s, which derivatives are best taken through (no
    loop in their graphs)."""
    chosen = [scene.pairs[i] for i in pairs]
    if not all(p.supported for p in chosen):
        raise ValueError("pair_distance_fn takes supported pairs only")
    model = scene.model.__copy__()
    model.opt.disableflags |= int(mujoco_contact_flags())
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER  # MJX lacks "implicit"; nothing is integrated here
    model.opt.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE  # as the dynamics (mjcf_model.load_arm)
    mx = mjx.put_model(model, impl="jax")
    d0 = mjx.make_data(mx)
    groups: dict[int, list[int]] = {}
    for j, p in enumerate(chosen):
        groups.setdefault(_TYPES[p.b.type], []).append(j)
    a_ids = np.array([p.a.id for p in chosen], dtype=int)
    b_ids = np.array([p.b.id for p in chosen], dtype=int)
    half = np.array([p.a.size[1] if p.a.type == "capsule" else 0.0 for p in chosen])
    radius = np.array([p.a.size[0] for p in chosen])
    b_size = np.array([p.b.size for p in chosen])

    def segments(q):
        d = mjx.kinematics(mx, d0.replace(qpos=q))
        xpos, xmat = d.geom_xpos, d.geom_xmat
        ca, Ra = xpos[a_ids], xmat[a_ids]
        return ca - half[:, None] * Ra[:, :, 2], ca + half[:, None] * Ra[:, :, 2], xpos[b_ids], xmat[b_ids]

    def closest(q):
        """s* (P,) of every pair at q (no derivatives)."""
        a0, a1, cb, Rb = segments(q)
        out = jnp.zeros(len(chosen))
        for kind, members in groups.items():
            m = np.asarray(members)
            out = out.at[m].set(_segment_argmin(kind, a0[m], a1[m], cb[m], Rb[m], jnp.asarray(b_size[m])))
        return jax.lax.stop_gradient(out)

    def at(q, s):
        """The distances (P,) at q with the minimisers s held: a closed form, what derivatives go through."""
        a0, a1, cb, Rb = segments(q)
        out = jnp.zeros(len(chosen))
        for kind, members in groups.items():
            m = np.asarray(members)
            vals = _on_segment(kind, s[m], a0[m], a1[m], cb[m], Rb[m], jnp.asarray(b_size[m]))
            out = out.at[m].set(vals - radius[m])
        return out

    def refined(q):
        """s* moved by one Newton step of d f / d s = 0 whose derivatives follow q (the implicit function): at
        an interior minimum the second derivatives of ``at(q, refined(q))`` are then exact; at an end of the
        segment, or where f is flat along it, s* stays."""
        s0 = closest(q)
        ones = jnp.ones_like(s0)

        def fs(s):
            return jax.jvp(lambda t: at(q, t), (s,), (ones,))[1]

        f_s, f_ss = jax.jvp(fs, (s0,), (ones,))
        inside = (s0 > 1e-9) & (s0 < 1.0 - 1e-9) & (f_ss > 1e-9)
        return jnp.where(inside, s0 - f_s / jnp.where(inside, f_ss, 1.0), s0)

    def distances(q):
        return at(q, closest(q))

    distances.closest, distances.at, distances.refined = closest, at, refined
    return distances


def mujoco_contact_flags() -> int:
    """The disable flags that keep MJX from setting up any contact (the collision model is geometry only)."""
    return int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
