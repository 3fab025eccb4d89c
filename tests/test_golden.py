"""Results equal, to the last digit, those stored before the package was reorganised (``tests/golden_cases.py``).

Every float of every case (t_f, z, the multipliers, the node trajectories, the defect and bound figures, the
checks between the nodes, the open-loop run, the effort-phase report) is compared exactly; only time
measurements are left out, and entries that later features add to a result are not compared. A difference names
the first entry that moved.
"""

from __future__ import annotations

import math

import pytest
from golden_cases import CASES, GOLDEN, differences, record, stored

LARGE = ("r3m2_100_ipopt", "r3m2_100_ipm")
"""The 100-node cases: in ``tests/test_golden_100.py``, so that two test workers share the work."""


@pytest.mark.parametrize("case", [c for c in CASES if c not in LARGE])
def test_result_equals_the_stored_one(case):
    check(case)


def check(case: str) -> None:
    assert (GOLDEN / f"{case}.json").is_file(), f"no stored result for {case}"
    diff = differences(record(case), stored(case))
    assert not diff, f"{case}: {len(diff)} entries differ, first: " + "; ".join(diff[:5])


def test_comparison_sees_a_last_digit_change():
    old = stored("r3m2_20_ipopt")
    new = {**old, "tf": math.nextafter(old["tf"], 1.0)}
    assert differences(new, old) == [f".tf: {new['tf']!r} != stored {old['tf']!r}"]
    assert differences(old, old) == []
    assert differences({**old, "legs": []}, old) == []  # entries a later feature adds are not compared
