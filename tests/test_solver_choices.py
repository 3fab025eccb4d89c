"""Solver objects: the same result as their string aliases, capabilities refused in one place, options checked."""

from __future__ import annotations

import jaxocp
from jaxocp import AL, IPM, IPOPT, IPMOptions, IpoptOptions, JaxocpInputError

import numpy as np
import pytest


@pytest.fixture(scope="module")
def small():
    return jaxocp.preset("r3m2", nodes=9, dynamics="ref")


def test_object_and_alias_give_the_same_solution(small):
    by_name = jaxocp.solve(small, solver="ipm", options=IPMOptions(max_iter=200), open_loop=False)
    by_object = jaxocp.solve(small, solver=IPM(IPMOptions(max_iter=200)), open_loop=False)
    assert by_name.converged and by_object.solver == "ipm"
    assert by_object.tf == by_name.tf and np.array_equal(by_object.z, by_name.z)
    assert by_object.options == by_name.options and by_object.options["max_iter"] == 200


def test_capabilities_are_refused_before_any_compile(small):
    limited = small.replace(jerk_max=100.0)
    with pytest.raises(JaxocpInputError, match="jerk_max and udot_max need solver 'ipopt'"):
        jaxocp.solve(limited, solver=IPM())
    meshed = small.replace(mesh=jaxocp.Mesh((5, 5), (0.5, 0.5)))
    with pytest.raises(JaxocpInputError, match="multi-segment mesh needs solver 'ipopt'"):
        jaxocp.solve(meshed, solver=AL())
    assert IPOPT.inequality_rows and not IPM.inequality_rows and IPM.batched and not AL.effort_phase_auto


def test_options_must_match_the_solver(small):
    with pytest.raises(JaxocpInputError, match="options for solver 'ipm' must be IPMOptions, got IpoptOptions"):
        IPM(IpoptOptions())
    with pytest.raises(JaxocpInputError, match="options for solver 'ipopt' must be IpoptOptions"):
        jaxocp.solve(small, solver="ipopt", options=IPMOptions())
    with pytest.raises(JaxocpInputError, match="pass options inside the solver object"):
        jaxocp.solve(small, solver=IPOPT(), options=IpoptOptions())
    with pytest.raises(JaxocpInputError, match="unknown solver 'snopt'"):
        jaxocp.solve(small, solver="snopt")
