"""Golden-file tests: the CLI's output for self-describing cases.

Each folder ``fixtures/golden/<case>/`` holds

* ``case.json``: ``{"description": ..., "args": [CLI args after "keybake"],
  "stdin": optional file name fed to standard input}``;
* ``input.json``: the animation the args refer to;
* ``expected.json``: the output, compared BYTE FOR BYTE (a readable numeric
  diff is shown on failure).

Regenerate every golden file, JSON and USD (after checking that a change is
intended) with::

    python -m pytest --update-golden

A regenerated golden cannot hide a bug: ``test_golden_expected_output_agrees_with_oracle``
checks every expected file against the independent reference in
``tests/helpers.py`` (scipy Slerp, pytransform3d ScLERP, scipy Euler angles,
np.interp), plus unit norm and sign continuity.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from goldens import JSON_GOLDEN as GOLDEN, json_case as _case, json_cases, platform_differences, run_json_case
from helpers import assert_track_matches, oracle_evaluate, oracle_keys, oracle_sample_times

CASES = json_cases()
ATOL = 1e-9
#: Differences below this are last-digit arithmetic (numpy's CPU-specific float64 code paths), not behaviour.
LAST_DIGITS_ATOL = 1e-12
CHANNELS = ("translation", "rotation", "scale")
run_case = run_json_case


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


def assert_same_bytes(label: str, expected: bytes, got: bytes, numeric_problems: list) -> None:
    """Committed bytes must be reproduced exactly; last-digit arithmetic of another platform is a skip."""
    if got == expected:
        return
    where = platform_differences()
    if where and not numeric_problems:
        pytest.skip(f"{label}: same values within {LAST_DIGITS_ATOL:g} but not the same last digits on this platform "
                    f"({'; '.join(where)}); the goldens were generated elsewhere (fixtures/golden/platform.json)")
    raise AssertionError(f"{label}: output differs from the committed golden bytes "
                         f"(python -m pytest --update-golden regenerates; read the diff):\n"
                         + "\n".join(numeric_problems or ["(only in the last digits or the formatting)"]))


@pytest.mark.parametrize("name", CASES)
def test_golden_case_output_matches_expected(name):
    got_bytes = run_case(name)
    with open(os.path.join(GOLDEN, name, "expected.json"), "rb") as f:
        expected_bytes = f.read()
    problems = numeric_diff(json.loads(expected_bytes), json.loads(got_bytes), atol=LAST_DIGITS_ATOL)
    assert_same_bytes(f"{name}: {_case(name)['description']}", expected_bytes, got_bytes, problems)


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
