"""Collision avoidance from the model's own geoms: MuJoCo's pair filter, the JAX distances against C MuJoCo's
``mj_geomDistance``, a plan around a box in a cell, one that does not fold the arm into itself, and the errors.

The cell (tests/models/arm7_scene.xml): the 7-joint test arm with capsule collision geoms, a floor, a table, a post
and a box on the table that the straight joint-space motion between the keyframes "left" and "right" hits.
"""

from __future__ import annotations

import os
from pathlib import Path

import jaxocp
from jaxocp.collision.check import TOL_M
from jaxocp.collision.distance import pair_distance_fn
from jaxocp.collision.options import straight_path
from jaxocp.collision.scene import collision_scene
from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.trajectory import sample_states, sample_times

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

SOLVES = pytest.mark.skipif(
    os.environ.get("JAXOCP_COLLISION_SOLVES") != "1",
    reason="full collision solves (a 7-joint compile and several IPOPT rounds, minutes on 2 cores): set "
    "JAXOCP_COLLISION_SOLVES=1",
)
MODELS = Path(__file__).parent / "models"
SCENE = MODELS / "arm7_scene.xml"
ARM = MODELS / "arm7_capsules.xml"
ARM3 = MODELS / "arm3_scene.xml"
"""A 3-joint arm and a post its straight motion hits: small enough for the ipm to compile in CI."""
NODES = 20
SELF_Q0 = [0.0, -0.17, -1.48, -0.33, -1.95, 2.14, 0.8]
SELF_QF = [0.0, 0.05, -1.03, -0.37, 2.6, 2.12, 0.8]
"""A wrist move whose straight joint-space path folds the tool into the forearm (link4) halfway."""


def _dense_clearance(sol) -> tuple[float, str]:
    """The least (distance - margin) in m over every pair of the scene at the 1 kHz export samples, from C MuJoCo,
    and the pair: recomputed here from what a user executes, not read from the solution's report."""
    col = sol.problem.collision
    t = sample_times(sol.tf, 1000.0)
    q = sample_states(sol, t)["q"]
    d = col.scene.distances(q, distmax=1.0)
    margins = np.array([col.margin_of(p) for p in col.scene.pairs])
    excess = (d - margins).min(axis=0)
    i = int(np.argmin(excess))
    return float(excess[i]), col.scene.pairs[i].name


def test_pairs_follow_mujocos_filter():
    scene = collision_scene(jaxocp.from_mjcf(SCENE))
    names = {p.name for p in scene.pairs}
    assert len(scene.pairs) == 30 and not scene.skipped
    assert "link2_c/link4_c" in names and "link4_c/box" in names and "link4_c/post" in names  # self and scene
    # <contact><exclude> (link4-link6, link4-link7), parent and child (link6-link7, link7-tool), static-static
    for gone in ("link4_c/link6_c", "link4_c/link7_c", "link6_c/link7_c", "link7_c/tool_c", "box/table_top"):
        a, b = gone.split("/")
        assert gone not in names and f"{b}/{a}" not in names
    assert all(p.a.type in ("sphere", "capsule") and p.supported for p in scene.pairs)
    assert {p.kind for p in scene.pairs if p.b.name in ("floor", "box", "post", "table_top")} == {"scene"}


def test_jax_distances_equal_mujocos():
    dyn = jaxocp.from_mjcf(SCENE)
    scene = collision_scene(dyn)
    idx = tuple(range(len(scene.pairs)))
    f = jax.jit(pair_distance_fn(scene, idx))
    rng = np.random.default_rng(4)
    Q = rng.uniform(dyn.q_range[:, 0], dyn.q_range[:, 1], (150, dyn.nq))
    d_jax = np.asarray(jax.vmap(f)(jnp.asarray(Q)))
    d_c = scene.distances(Q, distmax=10.0)
    apart = d_c > 1e-4  # MuJoCo's depth inside a contact is not a signed distance; the rows only see d >= margin
    assert apart.mean() > 0.8
    assert np.max(np.abs(d_jax - d_c)[apart]) < 1e-10  # m: 0.1 nm
    assert np.all(np.sign(d_jax) == np.sign(d_c))
    types = {scene.pairs[j].b.type for j in np.nonzero(apart.any(axis=0))[0]}
    assert types == {"plane", "box", "cylinder", "capsule", "sphere"}  # every primitive was measured
    q = jnp.asarray(Q[3])  # first derivatives: exact (central differences agree to their own error)
    J = np.asarray(jax.jacfwd(f)(q))
    e = 1e-6
    fd = np.stack(
        [(np.asarray(f(q + e * np.eye(7)[i])) - np.asarray(f(q - e * np.eye(7)[i]))) / (2 * e) for i in range(7)], 1
    )
    assert np.max(np.abs(J - fd)[apart[3]]) < 1e-8


@pytest.fixture(scope="module")
def cell():  # noqa: D103
    """The plan around the box and the same task without collision avoidance (20 nodes, IPOPT)."""
    problem = TimeOptimalProblem.from_mjcf(SCENE, "key:left", "key:right", nodes=NODES)
    free = jaxocp.solve(problem.replace(collision=False), open_loop=False)
    return problem, jaxocp.solve(problem, open_loop=False), free


@pytest.mark.slow
@SOLVES
def test_the_plan_goes_around_the_box(cell):
    problem, sol, free = cell
    assert problem.collision.active and np.min(problem.collision.scene.distances(straight_path(problem))) < -0.01
    assert sol.status == "converged" and sol.converged
    report = sol.between_nodes["collision"]
    assert report["within"] and report["samples"] >= 1000 * sol.tf
    excess, pair = _dense_clearance(sol)
    assert excess >= -TOL_M, (excess, pair)
    # without the rows the plan runs through the box
    col = problem.collision
    q_free = sample_states(free, sample_times(free.tf, 1000.0))["q"]
    box = [i for i, p in enumerate(col.scene.pairs) if p.b.name == "box"]
    assert free.converged and col.scene.distances(q_free, tuple(box)).min() < 0.0
    assert sol.tf > free.tf
    assert report["starts"][0]["path_clearance_over_margin_m"] >= 0.0  # it started from a clear path


@pytest.mark.slow
@SOLVES
def test_a_fold_into_itself_is_avoided():
    # effort weight 1e-3 s (t_f at most that much above the minimum): this long wrist move has singular arcs
    problem = TimeOptimalProblem.from_mjcf(SCENE, SELF_Q0, SELF_QF, nodes=NODES, effort_weight=1e-3)
    col = problem.collision
    d = col.scene.distances(straight_path(problem))
    i = np.unravel_index(np.argmin(d), d.shape)[1]
    assert d.min() < -0.02 and col.scene.pairs[i].kind == "self"  # the straight path folds the tool into link4
    sol = jaxocp.solve(problem, open_loop=False, effort_phase="off")
    assert sol.converged and sol.between_nodes["collision"]["within"]
    excess, pair = _dense_clearance(sol)
    assert excess >= -TOL_M, (excess, pair)


def test_models_without_collision_geoms_are_untouched():
    r3m2 = jaxocp.robots.preset("r3m2", nodes=NODES)
    assert r3m2.collision is None and r3m2.replace(collision=True).collision is None
    arm = TimeOptimalProblem.from_mjcf(MODELS / "arm7_menagerie_style.xml", "key:home", "key:ready", nodes=NODES)
    col = arm.collision  # collision meshes without files: reported, never free space, no rows
    assert not col.active and len(col.scene.skipped) == 2 and "stand-in" in col.scene.skipped[0]
    capsules = {"link2#1": [0.05, 0, 0, 0, 0, 0, 0.32], "link4#1": [0.045, 0, 0, 0, -0.08, 0, 0.3]}
    stand = collision_scene(arm.dynamics, capsules)
    assert stand.skipped == () and [p.name for p in stand.pairs] == ["link2#1/link4#1"]


def test_a_mesh_geom_gets_its_bounding_capsule(tmp_path):
    """A collision mesh whose vertices load (inline here) is replaced by a capsule around every vertex, so its
    distances are lower bounds of the mesh's own (C MuJoCo's mesh distance at random poses)."""
    rng = np.random.default_rng(1)
    box = np.array([[x, y, z] for x in (0.04, 0.30) for y in (-0.03, 0.03) for z in (-0.025, 0.025)])
    verts = np.concatenate([box, rng.uniform(box.min(axis=0), box.max(axis=0), (20, 3))])
    xml = ARM3.read_text().replace(
        '<geom name="forearm" fromto="0.04 0 0 0.3 0 0" size="0.03"/>', '<geom name="forearm" type="mesh" mesh="m"/>'
    )
    text = " ".join(f"{v:.6f}" for v in verts.ravel())
    path = tmp_path / "arm3_mesh.xml"
    path.write_text(xml.replace("<worldbody>", f'<asset><mesh name="m" vertex="{text}"/></asset><worldbody>', 1))
    scene = collision_scene(jaxocp.from_mjcf(path))
    assert scene.skipped == () and len(scene.fitted) == 1 and "bounding capsule of its 28 vertices" in scene.fitted[0]
    forearm = next(g for g in scene.geoms if g.name == "forearm")
    assert forearm.type == "capsule"
    # the capsule holds every vertex (the forearm body's frame), one of them on its surface
    m = scene.model
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, m.geom_quat[forearm.id])
    axis, centre, half = R.reshape(3, 3)[:, 2], m.geom_pos[forearm.id], m.geom_size[forearm.id, 1]
    t = np.clip((verts - centre) @ axis, -half, half)
    gap = np.linalg.norm(verts - centre - t[:, None] * axis, axis=1) - forearm.size[0]
    assert gap.max() <= 1e-9 and gap.max() > -1e-6
    # lower bounds of the mesh's distances, at random poses, pair by pair (forearm/post and forearm/floor)
    full = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(full)
    pairs = tuple(i for i, p in enumerate(scene.pairs) if p.name in ("forearm/post", "forearm/floor"))
    others = [scene.pairs[i].b.name for i in pairs]
    ids = [mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("forearm", *others)]
    Q = rng.uniform([-1.0, -0.6, -1.5], [1.0, 1.2, 2.0], (200, 3))
    d_capsule = scene.distances(Q, pairs, distmax=10.0)
    d_mesh = np.empty_like(d_capsule)
    for k, q in enumerate(Q):
        data.qpos[:] = q
        mujoco.mj_kinematics(full, data)
        d_mesh[k] = [mujoco.mj_geomDistance(full, data, ids[0], g, 10.0, None) for g in ids[1:]]
    apart = d_mesh > 1e-4
    assert apart.mean() > 0.5 and np.all(d_capsule[apart] <= d_mesh[apart] + 1e-9)
    assert np.median((d_mesh - d_capsule)[apart]) < 0.03  # and not far below them: within 3 cm


@pytest.mark.parametrize(
    "change, message",
    [
        ({"collision": {"margin_m": -0.001}}, "collision margin_m must be a finite distance >= 0 m"),
        (
            {"q0": SELF_Q0, "qf": [0.0, -0.89, -1.065, -0.595, 0.0, 2.435, 0.8]},
            "qf is in collision: geoms link4_c and tool_c",
        ),
        ({"collision": {"stand_ins": {"nope": [0.1] * 7}}}, "stand-ins name geoms that are not collidable mesh geoms"),
        ({"collision": {"margin": 0.01}}, "collision has no settings ['margin']"),
    ],
)
def test_bad_collision_input_is_one_clear_line(change, message):
    base = TimeOptimalProblem.from_mjcf(ARM, SELF_Q0, SELF_QF, nodes=NODES)
    with pytest.raises(JaxocpInputError) as err:
        base.replace(**change)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_al_refuses_clearance_rows():
    problem = TimeOptimalProblem.from_mjcf(SCENE, "key:left", "key:right", nodes=NODES)
    with pytest.raises(JaxocpInputError, match="collision avoidance .* needs solver 'ipopt' or 'ipm', got 'al'"):
        jaxocp.solve(problem, solver="al")


def test_a_scene_without_its_arm_is_one_clear_line(tmp_path):
    scene = tmp_path / "scene.xml"
    scene.write_text(
        '<mujoco><include file="missing_arm.xml"/><worldbody><geom type="plane" size="1 1 1"/></worldbody></mujoco>'
    )
    with pytest.raises(JaxocpInputError) as err:
        jaxocp.from_mjcf(scene)
    assert "missing_arm.xml" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--margin", "-0.01"], "--margin must be a finite distance >= 0 m, got -0.01"),
        (["--no-collision", "--margin", "0.01"], "--margin and --stand-in set up collision avoidance"),
        (["--stand-in", "link2_c=0.05,0,0"], "--stand-in must be 'NAME=r,x0,y0,z0,x1,y1,z1' items"),
        (["--solver", "al"], "needs solver 'ipopt' or 'ipm'"),
    ],
)
def test_cli_collision_errors_are_one_line(args, message, capsys):
    from jaxocp.cli import main

    code = main(["solve", "--mjcf", str(SCENE), "--q0", "key:left", "--qf", "key:right", *args])
    last = capsys.readouterr().err.strip().splitlines()[-1]  # (after the loading notes)
    assert code == 1 and last.startswith("jaxocp: error: ") and message in last


def test_inspect_lists_the_pairs(capsys):
    import json

    from jaxocp.cli import main

    assert main(["inspect", "--mjcf", str(SCENE), "--json"]) == 0
    col = json.loads(capsys.readouterr().out)["collision"]
    assert len(col["pairs"]) == 30 and col["skipped"] == [] and col["at"] == "keyframe home"
    d = {p["name"]: p["distance_m"] for p in col["pairs"]}
    assert d["link2_c/floor"] == pytest.approx(0.25, abs=1e-12)  # link2's lower end: 0.3 m up, radius 0.05 m
