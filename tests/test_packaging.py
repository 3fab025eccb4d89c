"""A non-editable install ships the robot models as package data (read through importlib.resources)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_non_editable_install_finds_the_shipped_models(tmp_path):
    target = tmp_path / "site"
    source = tmp_path / "source"  # a clean copy: a stale build/ folder in the tree cannot mask a missing package
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns("build", "wheels", ".git", "*.egg-info", "__pycache__"))
    build = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(target),
         str(source)],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr
    code = (
        "import jaxocp, jaxocp.robots as r; print(jaxocp.__file__); print(r.mjcf_path('manutec_r3m2')); "
        "print(sorted(p.stem for p in r.mjcf_dir().glob('*.xml')))"
    )
    env = {k: v for k, v in os.environ.items() if k != "JAXOCP_MJCF_DIR"}
    env["PYTHONPATH"] = str(target)
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env
    )
    assert run.returncode == 0, run.stderr
    package, model, names = run.stdout.strip().splitlines()
    assert package.startswith(str(target)) and model.startswith(str(target))
    assert names == str(["manutec_r3m1_msl", "manutec_r3m1_r3", "manutec_r3m2", "rocr6"])

    # every subpackage of the source tree is installed (pyproject.toml lists them one by one)
    def subpackages(root: Path) -> set[str]:
        return {str(p.parent.relative_to(root)) for p in root.rglob("__init__.py")}

    assert subpackages(ROOT / "jaxocp") <= subpackages(target / "jaxocp")
