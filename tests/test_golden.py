"""Results equal, to the last digit, those stored before the package was reorganised (``tests/golden_cases.py``).

Every float of every case (t_f, z, the multipliers, the node trajectories, the defect and bound figures, the
checks between the nodes, the open-loop run, the effort-phase report) is compared exactly; only time
measurements are left out. A difference names the first entry that moved.
"""

from __future__ import annotations

import math

import pytest
from golden_cases import CASES, GOLDEN, record, stored


def _differences(new, old, path="") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = [f"{path}.{k}: missing" for k in old if k not in new]
        out += [f"{path}.{k}: new entry" for k in new if k not in old]
        for k in old:
            if k in new:
                out += _differences(new[k], old[k], f"{path}.{k}")
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{path}: length {len(new)} != {len(old)}"]
        out = []
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            out += _differences(a, b, f"{path}[{i}]")
        return out
    if isinstance(old, float) and isinstance(new, float) and (math.isnan(old) and math.isnan(new)):
        return []
    if type(new) is not type(old) or new != old:
        return [f"{path}: {new!r} != stored {old!r}"]
    return []


SLOW = {"r3m2_100_ipm", "r3m2_100_ipopt"}


@pytest.mark.parametrize(
    "case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c for c in CASES]
)  # fmt: skip
def test_result_equals_the_stored_one(case):
    assert (GOLDEN / f"{case}.json").is_file(), f"no stored result for {case}"
    diff = _differences(record(case), stored(case))
    assert not diff, f"{case}: {len(diff)} entries differ, first: " + "; ".join(diff[:5])


def test_comparison_sees_a_last_digit_change():
    old = stored("r3m2_20_ipopt")
    new = {**old, "tf": math.nextafter(old["tf"], 1.0)}
    assert _differences(new, old) == [f".tf: {new['tf']!r} != stored {old['tf']!r}"]
    assert _differences(old, old) == []
