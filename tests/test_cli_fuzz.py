"""Fuzzing the command line: every malformed input ends with one "jaxocp: error:" line and a non-zero exit,
never a traceback, and before anything is compiled."""

from __future__ import annotations

import random
import string
from pathlib import Path

from jaxocp.cli import main

import pytest

ARM7 = str(Path(__file__).parent / "models" / "arm7_menagerie_style.xml")
CASES = 200


def _bad_values(rng: random.Random, tmp: Path) -> list[tuple[str, list[str]]]:
    """(where, arguments) pairs, each with exactly one invalid element."""
    junk = "".join(rng.choice(string.ascii_letters + string.punctuation + " ") for _ in range(rng.randint(1, 12)))
    broken = tmp / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='a'><joint type='hinge'/></worldbody>")
    tasks = tmp / "tasks.csv"
    tasks.write_text("q0,qf,load\n0 -1 0,0.5 -1.2 zz,1\n")
    vec = [["1,2"], ["nan,0,0"], ["inf,-1,0"], ["a,b,c"], [""], ["1e400,0,0"], ["9,9,9"], ["0,-1,0,0"]]
    return [
        ("solve", ["--q0", *rng.choice(vec)]),
        ("solve", ["--qf", *rng.choice(vec)]),
        ("solve", ["--nodes", rng.choice(["2", "0", "-5", "1e9", "100000", "abc", "3.5", "401"])]),
        ("solve", ["--load", rng.choice(["nan", "inf", "-1", "abc", "-inf"])]),
        ("solve", ["--qd-max", rng.choice(["0", "-1", "nan", "1,2", "", "inf"])]),
        ("solve", ["--u-max", rng.choice(["0", "-3", "nan", "1,2,3,4", "x"])]),
        ("solve", ["--rate", rng.choice(["0", "-1", "nan", "abc", "inf"])]),
        ("solve", ["--effort-weight", rng.choice(["nan", "-1", "2", "x"])]),
        ("solve", ["--solver", rng.choice(["foo", junk or "x"])]),
        ("solve", ["--warm-start", str(tmp / "missing.json")]),
        ("solve", ["--tasks", rng.choice([str(tmp / "missing.csv"), str(tasks)])]),
        ("solve", ["--" + "".join(rng.choice(string.ascii_lowercase) for _ in range(6)), "1"]),
        ("solve", ["--effort-phase", rng.choice(["yes", "maybe"])]),
        ("robot", [rng.choice(["r3m9", "panda", junk or "x", "R3M2 "])]),
        ("mjcf", ["--mjcf", rng.choice([str(tmp / "none.xml"), str(broken), str(tmp)])]),
        ("mjcf", ["--mjcf", ARM7, "--lock", rng.choice(["nope", "joint1,nope"])]),
        ("mjcf", ["--mjcf", ARM7, "--q0", "key:" + rng.choice(["nope", "HOME"]), "--qf", "key:ready"]),
        ("mjcf", ["--mjcf", ARM7, "--q0", "key:home", "--qf", "key:ready", "--payload-body", "nobody"]),
        ("sweep", ["--loads", rng.choice(["a,b", "nan", "-1,2", ""])]),
        ("plot", [str(tmp / "missing.json")]),
        ("crosscheck", ["--fmu", str(tmp / "missing.fmu")]),
        ("crosscheck", ["--map", rng.choice(["q=x", "foo=1", "q"])]),
    ]


def _argv(where: str, bad: list[str]) -> list[str]:
    base = ["solve", "r3m2", "--dynamics", "ref", "--nodes", "5"]
    if where == "robot":
        return ["solve", *bad, "--nodes", "5"]
    if where == "mjcf":
        return ["solve", *bad]
    if where == "sweep":
        return ["sweep", "r3m2", "--dynamics", "ref", "--nodes", "5", *bad]
    if where == "plot":
        return ["plot", *bad]
    if where == "crosscheck":
        return ["crosscheck", "r3m2", "--samples", "5", *bad]
    return base + bad


def test_malformed_cli_input_gives_one_line_errors(tmp_path, capsys):
    rng = random.Random(0)
    tried = 0
    for _ in range(CASES):
        where, bad = rng.choice(_bad_values(rng, tmp_path))
        argv = _argv(where, bad)
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if line.strip()]
        assert rc not in (0, None), argv
        assert "Traceback" not in err, (argv, err)
        assert lines and lines[-1].startswith("jaxocp: error: "), (argv, err)
        assert rc in (1, 2), (argv, rc, err)  # bad input or bad arguments, not an unexpected error (4)
        tried += 1
    assert tried == CASES


def test_huge_node_counts_come_with_a_memory_estimate(capsys):
    assert main(["solve", "r3m1", "--nodes", "100000"]) == 1
    err = capsys.readouterr().err
    assert "nodes must be in [3, 400], got 100000" in err and "GiB" in err


@pytest.mark.parametrize("flag", [[], ["--debug"]])
def test_debug_shows_the_traceback(flag):
    if flag:
        with pytest.raises(Exception, match="unknown robot"):
            main([*flag, "solve", "r3m9"])
    else:
        assert main(["solve", "r3m9"]) == 1
