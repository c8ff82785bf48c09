"""Golden-file tests: the CLI's output for self-describing cases.

Each folder ``fixtures/golden/<case>/`` holds

* ``case.json``: ``{"description": ..., "args": [CLI args after "keybake"],
  "stdin": optional file name fed to standard input}``;
* ``input.json``: the animation the args refer to;
* ``expected.json``: the output, compared NUMERICALLY (``np.allclose``,
  atol 1e-9 per channel) with a readable diff on failure.

Regenerate the expected files (after checking that a change is intended) with::

    python -m pytest tests/test_golden.py --update-golden

A regenerated golden cannot hide a bug: ``test_golden_expected_output_agrees_with_oracle``
checks every expected file against the independent reference in
``tests/helpers.py`` (scipy Slerp, pytransform3d ScLERP, scipy Euler angles,
np.interp), plus unit norm and sign continuity.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from helpers import FIXTURES, assert_track_matches, oracle_evaluate, oracle_keys, oracle_sample_times

GOLDEN = os.path.join(FIXTURES, "golden")
CASES = sorted(d for d in os.listdir(GOLDEN) if os.path.isfile(os.path.join(GOLDEN, d, "case.json")))
ATOL = 1e-9
CHANNELS = ("translation", "rotation", "scale")


def _case(name):
    with open(os.path.join(GOLDEN, name, "case.json")) as f:
        return json.load(f)


def _keybake_exe():
    exe = os.path.join(os.path.dirname(sys.executable), "keybake")
    return exe if os.path.exists(exe) else shutil.which("keybake")


def run_case(name) -> bytes:
    """Run one case's CLI args in its folder; return stdout bytes."""
    case = _case(name)
    folder = os.path.join(GOLDEN, name)
    stdin = None
    if case.get("stdin"):
        with open(os.path.join(folder, case["stdin"]), "rb") as f:
            stdin = f.read()
    if stdin is not None:
        # stdin/stdout through a real process of the installed console script
        proc = subprocess.run([_keybake_exe(), *case["args"]], input=stdin, cwd=folder, capture_output=True, timeout=60)
        assert proc.returncode == 0, proc.stderr.decode()
        return proc.stdout
    from keybake.cli.main import cli

    cwd = os.getcwd()
    os.chdir(folder)
    try:
        result = CliRunner().invoke(cli, case["args"], catch_exceptions=False)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.output
    return result.stdout_bytes


def numeric_diff(expected: dict, got: dict, atol=ATOL) -> list[str]:
    """Readable differences (track, channel, sample index, expected vs got)."""
    out = []
    for key in ("timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode"):
        if not np.isclose(expected.get(key, np.nan), got.get(key, np.nan), atol=atol, rtol=0, equal_nan=True):
            out.append(f"{key}: expected {expected.get(key)!r}, got {got.get(key)!r}")
    names_e = [t["name"] for t in expected["tracks"]]
    names_g = [t["name"] for t in got["tracks"]]
    if names_e != names_g:
        return out + [f"tracks: expected {names_e}, got {names_g}"]
    for te, tg in zip(expected["tracks"], got["tracks"]):
        for ch in ("times",) + CHANNELS:
            e, g = np.asarray(te[ch], float), np.asarray(tg[ch], float)
            if e.shape != g.shape:
                out.append(f"{te['name']} {ch}: expected shape {e.shape}, got {g.shape}")
                continue
            bad = ~np.isclose(g, e, atol=atol, rtol=0)
            rows = np.flatnonzero(bad.reshape(len(e), -1).any(axis=1))
            for i in rows[:5]:
                out.append(f"{te['name']} {ch}[{i}]: expected {e[i].tolist()}, got {g[i].tolist()}")
            if len(rows) > 5:
                out.append(f"{te['name']} {ch}: ... {len(rows) - 5} more samples differ")
    return out


@pytest.mark.parametrize("name", CASES)
def test_golden_case_output_matches_expected(name, update_golden):
    got_bytes = run_case(name)
    path = os.path.join(GOLDEN, name, "expected.json")
    if update_golden:
        with open(path, "wb") as f:
            f.write(got_bytes)
    with open(path) as f:
        expected = json.load(f)
    problems = numeric_diff(expected, json.loads(got_bytes))
    assert not problems, f"{name}: {_case(name)['description']}\n" + "\n".join(problems)


def _arg(args, flag, default):
    return args[args.index(flag) + 1] if flag in args else default


@pytest.mark.parametrize("name", CASES)
def test_golden_expected_output_agrees_with_oracle(name):
    """The stored expectation is right by an independent computation, not by being stored."""
    case = _case(name)
    folder = os.path.join(GOLDEN, name)
    with open(os.path.join(folder, case.get("stdin") or "input.json")) as f:
        doc = json.load(f)
    with open(os.path.join(folder, "expected.json")) as f:
        expected = json.load(f)
    args = case["args"]
    method = _arg(args, "--method", "slerp")
    extrapolate = _arg(args, "--extrapolate", "hold")
    times = oracle_sample_times(doc, args)
    assert [t["name"] for t in expected["tracks"]] == [t["name"] for t in doc["tracks"]]
    for raw, out in zip(doc["tracks"], expected["tracks"]):
        np.testing.assert_allclose(out["times"], times, rtol=0, atol=1e-12)
        rot = np.asarray(out["rotation"])
        np.testing.assert_allclose(np.linalg.norm(rot, axis=1), 1.0, atol=1e-12)
        assert np.all(np.sum(rot[1:] * rot[:-1], axis=1) >= 0), "rotation output not sign-continuous"
        et, er, es = oracle_evaluate(oracle_keys(raw), times, method, extrapolate)
        assert_track_matches(out["translation"], rot, out["scale"], et, er, es, label=f"{name} {raw['name']}")
    assert expected["startTimeCode"] == times[0] and expected["endTimeCode"] == times[-1]


def test_golden_suite_covers_the_required_variety():
    args = [_case(n)["args"] for n in CASES]
    methods = {_arg(a, "--method", "slerp") for a in args}
    assert methods == {"slerp", "nlerp", "screw", "dlb", "euler", "step", "cubic", "squad", "screw-spline"}
    forms = set()
    for n in CASES:
        with open(os.path.join(GOLDEN, n, "input.json")) as f:
            for t in json.load(f)["tracks"]:
                forms |= {k for k in ("rotation", "euler", "axisAngle", "matrix") if k in t}
    assert forms == {"rotation", "euler", "axisAngle", "matrix"}
    assert {_arg(a, "--extrapolate", "hold") for a in args} == {"hold", "loop", "pingpong"}
    flat = [x for a in args for x in a]
    for flag in ("--fps", "--step", "--times", "--keep-keys", "--start", "--end"):
        assert flag in flat
    assert any(_case(n).get("stdin") for n in CASES) and len(CASES) >= 12
