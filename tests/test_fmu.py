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
    sol = solve(p)
    report = crosscheck(p, fmus["r3m2"], samples=100, solution=sol)
    assert report["agrees"] and report["trajectory"]["samples"] == 20
    # the FMU runs open loop under the exported controls (inside +-7.5 V), as MuJoCo does: the same terminal
    # error, 2.4e-2 rad, not the 2e-5 rad of the LGL polynomial's controls, which leave the bound by 36 %
    fmu_err = max(report["open_loop"]["terminal_q_error_rad"])
    mujoco_err = sol.open_loop["max_terminal_q_error_rad"]
    assert 1e-2 < fmu_err < 5e-2 and abs(fmu_err - mujoco_err) <= 0.05 * mujoco_err, (fmu_err, mujoco_err)


MODELICA_NAMES = VariableMap(q="axis[{i}].phi", qd="axis[{i}].w", u="drive[{i}].v_ref", load="payload.m")


@pytest.fixture(scope="module")
def modelica_fmus(tmp_path_factory):
    """The project's R3M2 FMU written with another tool's names: der(phi) an alias of w, and without aliases."""
    root = tmp_path_factory.mktemp("fmu_names")
    table = table_of("r3m2")
    return {
        "alias": build_fmu(table, root / "alias.fmu", names=MODELICA_NAMES, alias_derivatives=True),
        "plain": build_fmu(
            table, root / "plain.fmu", names=VariableMap(q="j{i}.angle", qd="j{i}.speed", u="cmd{i}", load=None)
        ),
    }


def test_mapping_is_inferred_from_the_model_structure(modelica_fmus):
    report = crosscheck(preset("r3m2", load_kg=7.0), modelica_fmus["alias"], samples=300)
    m = report["mapping"]
    assert m["how"] == "inferred"
    assert m["q"] == [f"axis[{i}].phi" for i in (1, 2, 3)] and m["qd"] == [f"axis[{i}].w" for i in (1, 2, 3)]
    assert m["u"] == [f"drive[{i}].v_ref" for i in (1, 2, 3)] and m["load"] == "payload.m"
    assert "aliases" in m["notes"][0]
    assert report["agrees"] and report["max_rel_error"] <= 1e-9  # the load reached the FMU: 7 kg agrees

    plain = crosscheck(preset("r3m2"), modelica_fmus["plain"], samples=300)
    assert plain["mapping"]["q"] == [f"j{i}.angle" for i in (1, 2, 3)] and plain["mapping"]["load"] is None
    assert "no derivative aliases" in plain["mapping"]["notes"][0] and plain["agrees"]
    with pytest.raises(JaxocpInputError, match="no payload parameter"):
        crosscheck(preset("r3m2", load_kg=7.0), modelica_fmus["plain"], samples=10)


def test_map_overrides_and_bad_maps_are_named(modelica_fmus):
    vm = VariableMap.parse("q=axis[{i}].phi, qd=axis[{i}].w, u=drive[{i}].v_ref, load=none")
    assert vm == VariableMap("axis[{i}].phi", "axis[{i}].w", "drive[{i}].v_ref", None)
    report = crosscheck(preset("r3m2"), modelica_fmus["alias"], samples=100, variables=vm)
    assert report["mapping"]["how"] == "--map" and report["mapping"]["load"] is None and report["agrees"]
    # positions given as velocities: the declared units give it away before any comparison
    swapped = VariableMap(q="axis[{i}].w", qd="axis[{i}].phi", u="drive[{i}].v_ref", load="payload.m")
    with pytest.raises(JaxocpInputError, match=r"position variable 'axis\[1\].w' is in 'rad/s'"):
        crosscheck(preset("r3m2"), modelica_fmus["alias"], samples=100, variables=swapped)
    for text, match in (("q=axis.phi", "must contain"), ("speed=x{i}", "KEY=TEMPLATE"), ("q", "KEY=TEMPLATE")):
        with pytest.raises(JaxocpInputError, match=match):
            VariableMap.parse(text)


def _rewritten(src, tmp_path, *edits):
    with zipfile.ZipFile(src) as zf:
        text = zf.read("modelDescription.xml").decode()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "edited.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", text)
    return path


def test_units_and_sizes_that_cannot_match_are_refused(modelica_fmus, tmp_path):
    deg = _rewritten(
        modelica_fmus["alias"],
        tmp_path,
        ('unit="rad"/>', 'unit="deg"/>'),
        (
            "<UnitDefinitions>",
            '<UnitDefinitions><Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>',
        ),
    )
    with pytest.raises(JaxocpInputError, match=r"'axis\[1\].phi' is in 'deg'"):
        FMUModel(deg, 3)
    amps = _rewritten(
        modelica_fmus["alias"], tmp_path, ('unit="V"/>', 'unit="A"/>'), ('<Unit name="V">', '<Unit name="A">')
    )
    with pytest.raises(JaxocpInputError, match="input variable .* is in 'A'"):
        FMUModel(amps, 3, control_unit="V")
    with pytest.raises(JaxocpInputError, match="exactly 12"):
        FMUModel(modelica_fmus["alias"], 6)  # a three-axis FMU for a six-axis model
    one_input = _rewritten(
        modelica_fmus["plain"],
        tmp_path,
        (
            'name="cmd3" valueReference="14" causality="input" variability="continuous"',
            'name="cmd3" valueReference="14" causality="parameter" variability="tunable" initial="exact"',
        ),
    )
    with pytest.raises(JaxocpInputError, match="2 Real inputs"):
        FMUModel(one_input, 3)


def test_cli_crosscheck_of_another_tools_fmu(modelica_fmus):
    import json
    import subprocess
    import sys

    from jaxocp.robots import mjcf_dir

    def cli(*args):
        cmd = [sys.executable, "-m", "jaxocp.cli", "crosscheck", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600)

    fmu = str(modelica_fmus["alias"])
    res = cli("r3m2", "--fmu", fmu, "--load", "7", "--samples", "200", "--json")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["agrees"] and report["mapping"]["how"] == "inferred" and report["load"] == 7.0
    assert "FMU variables (inferred): q = axis[1].phi, axis[2].phi, axis[3].phi" in res.stderr
    res = cli("--mjcf", str(mjcf_dir() / "manutec_r3m2.xml"), "--fmu", fmu, "--samples", "200", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["agrees"]
    for args, message in (
        (("r3m2", "--fmu", fmu, "--map", "q=axis.phi"), "must contain {i}"),
        (("r3m2", "--fmu", fmu, "--map", "q=j{i}"), "not found in the FMU"),
        (("--mjcf", str(mjcf_dir() / "manutec_r3m2.xml")), "--mjcf needs --fmu"),
    ):
        res = cli(*args)
        assert res.returncode == 1 and message in res.stderr and "Traceback" not in res.stderr, res.stderr
