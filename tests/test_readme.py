"""The README's quick start runs as written: its commands and its Python block are read from README.md."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARK = "<!-- quick start:"


def quick_start_blocks() -> list[tuple[str, str]]:
    """(language, code) of the fenced blocks between the quick-start mark and the next section heading."""
    text = (ROOT / "README.md").read_text()
    assert MARK in text, "README.md lost its quick-start mark"
    section = text.split(MARK, 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```(\w+)\n(.*?)```", section, flags=re.S)


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "tests").symlink_to(ROOT / "tests")  # the quick start names tests/models/...
    return tmp_path


def test_the_quick_start_has_commands_and_python():
    kinds = [lang for lang, _ in quick_start_blocks()]
    assert kinds == ["bash", "python"]


def test_readme_quick_start_commands_run(workdir):
    (bash,) = [code for lang, code in quick_start_blocks() if lang == "bash"]
    commands = [line.split("  #")[0].strip() for line in bash.splitlines() if line.strip()]
    assert all(c.startswith("jaxocp ") for c in commands), commands
    assert shutil.which("jaxocp"), "the jaxocp command is not installed (pip install -e .)"
    for command in commands:
        res = subprocess.run(command, shell=True, cwd=workdir, capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, f"{command}\n{res.stderr[-3000:]}"
        assert "Traceback" not in res.stderr
    assert (workdir / "out" / "solution.json").is_file() and (workdir / "out" / "trajectory.csv").is_file()
    assert (workdir / "figure4.png").stat().st_size > 10_000


def test_readme_python_quick_start_runs(workdir):
    (code,) = [code for lang, code in quick_start_blocks() if lang == "python"]
    res = subprocess.run([sys.executable, "-c", code], cwd=workdir, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    status, tf = res.stdout.split()[:2]
    assert status == "converged" and 0.49 < float(tf) < 0.6  # 7 kg: slower than Table 1's 0.498 s
    assert (workdir / "trajectory.csv").is_file() and (workdir / "solution.json").is_file()
