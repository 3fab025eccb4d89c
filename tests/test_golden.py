"""Results equal the stored ones (``tests/golden_cases.py``): to the last digit in the environment they were solved
in, to RTOL/ATOL on another CPU or library version.

Every float of every case (t_f, z, the multipliers, the node trajectories, the defect and bound figures, the
checks between the nodes, the open-loop run, the effort-phase report) is compared; only time measurements are
left out, and entries that later features add to a result are not compared. A difference names the first entry
that moved.
"""

from __future__ import annotations

import math

import pytest
from golden_cases import ATOL, CASES, GOLDEN, RTOL, TF_RTOL, compare, differences, record, same_environment, stored

LARGE = ("r3m2_100_ipopt", "r3m2_100_ipm")
"""The 100-node cases: in ``tests/test_golden_100.py``, so that two test workers share the work."""


@pytest.mark.parametrize("case", [c for c in CASES if c not in LARGE])
def test_result_equals_the_stored_one(case):
    check(case)


def check(case: str) -> None:
    assert (GOLDEN / f"{case}.json").is_file(), f"no stored result for {case}"
    diff = compare(record(case), stored(case), exact=same_environment())
    assert not diff, f"{case}: {len(diff)} entries differ, first: " + "; ".join(diff[:5])


def test_comparison_sees_a_last_digit_change():
    old = stored("r3m2_20_ipopt")
    new = {**old, "tf": math.nextafter(old["tf"], 1.0)}
    assert differences(new, old) == [f".tf: {new['tf']!r} != stored {old['tf']!r}"]
    assert differences(old, old) == []
    assert differences({**old, "legs": []}, old) == []  # entries a later feature adds are not compared


def test_elsewhere_floats_agree_to_the_tolerance_and_counts_exactly():
    old = stored("r3m2_20_ipopt")
    near = {**old, "tf": old["tf"] * (1 + 0.5 * RTOL)}
    far = {**old, "tf": old["tf"] * (1 + 2 * RTOL) + ATOL}
    assert differences(near, old, exact=False) == [] and len(differences(near, old)) == 1
    assert differences(far, old, exact=False) == [f".tf: {far['tf']!r} != stored {old['tf']!r}"]
    assert differences({**old, "iterations": old["iterations"] + 1}, old, exact=False) != []
    assert differences({**old, "status": "acceptable"}, old, exact=False) != []


def test_another_path_elsewhere_is_held_to_the_optimum():
    old = stored("r3m2_20_ipopt")
    other = {**old, "iterations": old["iterations"] + 3, "z": [], "tf": old["tf"] * (1 + 0.5 * TF_RTOL)}
    assert compare(other, old, exact=False) == [] and compare(other, old, exact=True) != []
    assert compare({**other, "tf": old["tf"] * (1 + 2 * TF_RTOL)}, old, exact=False) != []
    assert compare({**other, "status": "acceptable"}, old, exact=False) != []
    assert compare({**other, "max_defect": 1e-6}, old, exact=False) != []
    assert compare({**old, "z": []}, old, exact=False) != []  # the same path: every entry compared
