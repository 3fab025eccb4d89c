"""FMUs built from the tabulated data against the MJX models (and the R3M2 test vectors); bad FMUs are named."""

from __future__ import annotations

import zipfile

from jaxocp import preset
from jaxocp.errors import JaxocpInputError
from jaxocp.fmu import FMUModel, VariableMap, build_fmu, crosscheck
from jaxocp.robots import table_of

import fmpy
import numpy as np
import pytest
from conftest import R3M2_TEST_VECTORS

ROBOTS = ["r3m2", "r3m1", "r3m1-r3", "rocr6"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("fmu")
    return {robot: build_fmu(table_of(robot), root / f"{robot}.fmu") for robot in ROBOTS}


@pytest.mark.parametrize("robot", ROBOTS)
def test_built_fmu_is_valid_model_exchange(fmus, robot):
    md = fmpy.read_model_description(str(fmus[robot]), validate=True)
    assert md.fmiVersion == "2.0" and md.modelExchange is not None and md.coSimulation is None
    assert len(md.derivatives) == 2 * len(table_of(robot).links)
    with zipfile.ZipFile(fmus[robot]) as zf:
        names = zf.namelist()
    assert any(n.startswith("sources/") for n in names) and any(n.startswith("binaries/") for n in names)


def test_r3m2_fmu_reproduces_the_reference_test_vectors(fmus):
    fmu = FMUModel(fmus["r3m2"], 3)
    for q, qd, u, load, qdd in R3M2_TEST_VECTORS:
        xdot = fmu.derivatives(np.r_[q, qd], np.asarray(u, float), load)[0]
        np.testing.assert_allclose(xdot[3:], qdd, rtol=1e-7)
    fmu.close()


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("load", [0.0, 15.0])
def test_fmu_matches_mjx(fmus, robot, load):
    report = crosscheck(preset(robot, load_kg=load), fmus[robot], samples=1000, rel_tol=1e-9)
    assert report["agrees"], report
    assert report["max_rel_error"] <= 1e-9 and report["samples"] == 1000
    assert report["fmu"].endswith(f"{robot}.fmu")


def test_a_one_percent_mass_error_is_detected(tmp_path):
    bad = build_fmu(table_of("r3m1"), tmp_path / "bad.fmu", mass_scale={4: 1.01})  # link 5 mass + 1 %
    report = crosscheck(preset("r3m1"), bad, samples=300)
    assert not report["agrees"]
    assert "q5" in report["disagreeing_joints"] or "q4" in report["disagreeing_joints"]
    assert max(report["max_rel_error_per_joint"]) > 1e-4


def test_not_an_fmu(tmp_path):
    path = tmp_path / "x.fmu"
    path.write_text("hello")
    with pytest.raises(JaxocpInputError, match="not an FMU"):
        FMUModel(path, 3)


def test_co_simulation_only_fmu_is_refused(fmus, tmp_path):
    with zipfile.ZipFile(fmus["r3m2"]) as zf:
        text = zf.read("modelDescription.xml").decode()
    text = text.replace("<ModelExchange ", "<CoSimulation ").replace("</ModelExchange>", "</CoSimulation>")
    path = tmp_path / "cs.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", text)
    with pytest.raises(JaxocpInputError, match="Co-Simulation only"):
        FMUModel(path, 3)


def test_missing_variables_are_named(fmus):
    with pytest.raises(JaxocpInputError, match=r"variables \['axis1.angle'"):
        FMUModel(fmus["r3m2"], 3, VariableMap(q="axis{i}.angle"))
    with pytest.raises(JaxocpInputError, match="continuous states"):
        FMUModel(fmus["r3m1"], 3)  # six-axis FMU used as a three-axis model


def test_fmu_as_rhs_reproduces_table1_fmu_row():
    """The paper's method: the FMU as a black-box RHS (finite differences, quasi-Newton IPOPT)."""
    from jaxocp import solve

    fmu_sol = solve(preset("r3m2", nodes=20, dynamics="fmu"), open_loop=False)
    mjx_sol = solve(preset("r3m2", nodes=20, dynamics="ref"), open_loop=False)
    assert fmu_sol.problem.dynamics.kind == "fmu" and fmu_sol.converged
    assert abs(fmu_sol.tf - mjx_sol.tf) <= 1e-4 * mjx_sol.tf
    assert fmu_sol.max_defect <= 1e-8


def test_trajectory_and_open_loop_report(fmus):
    from jaxocp import solve

    p = preset("r3m2", nodes=20, dynamics="ref")
    sol = solve(p, open_loop=False)
    report = crosscheck(p, fmus["r3m2"], samples=100, solution=sol)
    assert report["agrees"] and report["trajectory"]["samples"] == 20
    assert max(report["open_loop"]["terminal_q_error_rad"]) < 1e-3
