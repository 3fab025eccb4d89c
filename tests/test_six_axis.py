"""Six-axis models (R3M1 both geometries, ROCR6) against an independent rigid-body implementation of the tables,
and their paper results: Table 2 (R3M1 loads) and the ROCR6 minimum time."""

from __future__ import annotations

from jaxocp import preset, solve
from jaxocp.dynamics import Params, from_mjcf
from jaxocp.robots import mjcf_path
from jaxocp.robots.mjcf_writer import to_mjcf
from jaxocp.robots.tables import ROCR6, TABLES, nearest_consistent_inertia, printed_to_matrix

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from rigid_body import mass_matrix_and_gravity


def mjx_mass_and_gravity(dyn, table, q, load):
    """M and G from the MJX right-hand side alone: dqdd/du = M^-1 B, and G = -M qdd at qd = 0, u = 0."""
    x = jnp.concatenate([jnp.asarray(q), jnp.zeros(6)])
    u = jnp.zeros(6)
    p = Params(jnp.float64(load))
    dqdd_du = jax.jacfwd(dyn.rhs, argnums=1)(x, u, p)[6:]
    M = np.diag(table.lc) @ np.linalg.inv(np.asarray(dqdd_du))
    G = -M @ np.asarray(dyn.rhs(x, u, p))[6:]
    return M, G


@pytest.mark.parametrize("name", sorted(TABLES))
def test_mjx_mass_matrix_and_gravity_match_independent_model(name):
    table = TABLES[name]
    dyn = from_mjcf(mjcf_path(name))
    rng = np.random.default_rng(5)
    for trial in range(6):
        q = rng.uniform(-1, 1, 6) * np.asarray(table.q_max)
        load = 0.0 if trial % 2 == 0 else 15.0
        M_mjx, G_mjx = mjx_mass_and_gravity(dyn, table, q, load)
        M_ref, G_ref = mass_matrix_and_gravity(table, q, load)
        scale_m, scale_g = np.abs(M_ref).max(), max(np.abs(G_ref).max(), 1e-12)
        assert np.abs(M_mjx - M_ref).max() <= 1e-10 * scale_m, (name, q)
        assert np.abs(G_mjx - G_ref).max() <= 1e-10 * scale_g, (name, q)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_shipped_mjcf_is_the_generated_one(name):
    assert mjcf_path(name).read_text() == to_mjcf(TABLES[name]), "run python -m jaxocp.robots.mjcf_writer"


def test_rocr6_inertia_policy_is_explicit():
    # Table A3 as printed: link 2 has negative principal moments; link 1 is consistent and is kept.
    printed2 = printed_to_matrix((-0.1045, 0.0001, 0.1125, -0.1732, 0.0, -0.0544))
    assert np.linalg.eigvalsh(printed2).min() < 0
    for row, link in zip(
        [(0.0053, 0, 0, 0.0051, 0, 0.0018), (-0.1045, 0.0001, 0.1125, -0.1732, 0, -0.0544)],
        ROCR6.links[:2],
        strict=True,
    ):
        fixed = nearest_consistent_inertia(printed_to_matrix(row))
        vals = np.linalg.eigvalsh(fixed)
        assert vals.min() > 0 and vals.max() <= vals.sum() - vals.max() + 1e-15
        np.testing.assert_allclose(link.inertia_matrix(), fixed, atol=1e-15)
    np.testing.assert_allclose(ROCR6.links[0].inertia_matrix(), printed_to_matrix((0.0053, 0, 0, 0.0051, 0, 0.0018)))
    assert any("link 2" in note for note in ROCR6.notes)  # the change is stated (and written into the MJCF)
    assert "link 2: principal moments" in mjcf_path("rocr6").read_text()


@pytest.fixture(scope="module")
def r3m1_sweep():
    # IPOPT here (its per-node derivative functions compile ~3x faster than the whole-solve ipm jit on a
    # 2-core CPU); the vmapped sweep's equality with separate solves is tested in test_sweep.py.
    sols, prev = [], None
    for load in (0.0, 7.0, 15.0):
        prev = solve(preset("r3m1", nodes=20, load_kg=load), warm_start=prev, open_loop=False)
        sols.append(prev)
    return sols


def test_table2_r3m1_loads(r3m1_sweep):
    paper = [0.476, 0.497, 0.522]  # Table 2, 20 nodes, printed to 3 decimals
    measured = [0.475542, 0.496610, 0.521549]
    # this repository's ipm sweep (README), MSL geometry, 20 nodes; IPOPT warm-started load to load lands within
    # 1.3e-5 s of it (local optima of the flat non-critical controls differ in the last digits)
    tfs = [s.tf for s in r3m1_sweep]
    for sol, ref, ours in zip(r3m1_sweep, paper, measured, strict=True):
        assert sol.converged, sol.status
        assert sol.max_defect <= 1e-8 and sol.max_bound_violation <= 1e-9
        assert abs(sol.tf - ref) <= 6e-4  # the paper's rounding (5e-4) plus 1e-4
        assert abs(sol.tf - ours) <= 3e-5
    assert tfs[0] < tfs[1] < tfs[2]


def test_rocr6_minimum_time():
    sol = solve(preset("rocr6", nodes=20))
    assert sol.converged, sol.status
    assert 0.9023 <= sol.tf <= 0.915
    # velocity-limited: t_f is the discrete speed bound 1.57 / 1.74 / (1 - 2 / (N (N + 1))), N = 19
    assert sol.tf == pytest.approx(1.57 / 1.74 / (1 - 2 / (19 * 20)), rel=1e-6)
    assert np.max(np.abs(sol.u)) <= 0.21 + 1e-9
