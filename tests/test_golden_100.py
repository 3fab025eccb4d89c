"""The 100-node golden cases (Table 1 with IPOPT and the ipm): see ``tests/test_golden.py``."""

from __future__ import annotations

import pytest
from test_golden import LARGE, check


@pytest.mark.slow
@pytest.mark.parametrize("case", LARGE)
def test_result_equals_the_stored_one(case):
    check(case)
