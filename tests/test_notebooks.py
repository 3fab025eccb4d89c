"""Every notebook runs top to bottom in a kernel of this environment, and its last cell asserts its key numbers.

The cell tagged ``parameters`` is where a test may change a notebook's inputs (here only paths and sample
counts; node counts stay as documented, so the notebooks share compiled solves with the other tests).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
OVERRIDES = {
    "03_fmu_crosscheck.ipynb": {"SAMPLES": 300},
    "04_your_own_arm.ipynb": {"MJCF": str(ROOT / "tests" / "models" / "arm7_menagerie_style.xml")},
}
SLOW = {"02_payload_sweep.ipynb"}  # the six-axis batched interior point compiles for minutes when cold


def _parametrised(path: Path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "store notebooks without outputs"
    params = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1, "one cell tagged 'parameters'"
    for name, value in OVERRIDES.get(path.name, {}).items():
        assert f"{name} = " in params[0].source, name
        params[0].source += f"\n{name} = {value!r}"
    return nb


@pytest.mark.parametrize(
    "path", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW else p for p in NOTEBOOKS], ids=lambda p: p.name
)
def test_notebook_runs_and_its_numbers_hold(path, tmp_path):
    from nbclient import NotebookClient

    nb = _parametrised(path)
    NotebookClient(nb, timeout=1200, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    last = nb.cells[-1]
    assert last.cell_type == "code" and "assert" in last.source  # the key-numbers cell ran without an error
    assert all(o.get("output_type") != "error" for c in nb.cells if c.cell_type == "code" for o in c.outputs)


def test_the_notebooks_are_there():
    assert [p.name for p in NOTEBOOKS] == [
        "01_quickstart.ipynb",
        "02_payload_sweep.ipynb",
        "03_fmu_crosscheck.ipynb",
        "04_your_own_arm.ipynb",
        "05_sensitivities.ipynb",
        "06_cycle.ipynb",
    ]
