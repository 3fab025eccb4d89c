"""Notebooks are valid, their code compiles, and the jaxocp names they use exist."""

from __future__ import annotations

import re
from pathlib import Path

import jaxocp

import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            compile(cell.source, f"{path.name}", "exec")
            for name in re.findall(r"jaxocp\.(\w+)", cell.source):
                assert hasattr(jaxocp, name) or name in ("plotting",), name


def test_there_is_a_notebook():
    assert NOTEBOOKS
