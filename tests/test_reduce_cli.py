"""``keybake reduce`` and ``resample --reduce`` end to end: files, report, sparse JSON, errors.

The outputs are read back with the ``json`` module and measured by the
oracle of test_reduce_properties (scipy evaluation, 4×4 composition).
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import keybake
from test_reduce_properties import oracle_errors

KEYBAKE = [sys.executable, "-m", "keybake"]


def run(*args, input=None):
    return subprocess.run([*KEYBAKE, *args], capture_output=True, text=True, input=input)


def _bake(path, n=121):
    """A root turning slowly carrying an arm, and a static prop: centimetre scene (metersPerUnit 0.01)."""
    times = np.arange(float(n))
    turn = Rotation.from_rotvec(np.outer(0.6 * np.sin(times / 20.0), [0, 1, 0])).as_quat()[:, [3, 0, 1, 2]]
    bend = Rotation.from_rotvec(np.outer(0.9 * np.sin(times / 13.0), [0, 0, 1])).as_quat()[:, [3, 0, 1, 2]]
    anim = keybake.Animation(tracks=[
        keybake.Track(name="/root", times=times, translation=np.outer(times, [0.5, 0, 0]), rotation=turn),
        keybake.Track(name="/root/arm", times=times, translation=[30.0, 0, 0], rotation=bend, parent="/root"),
        keybake.Track(name="/prop", times=times, translation=[1.0, 2.0, 3.0]),
    ], metadata={"metersPerUnit": 0.01})
    keybake.save(anim, str(path))
    return anim


def test_reduce_writes_a_smaller_file_within_the_tolerance_and_reports_the_figures(tmp_path):
    src, out, rep = tmp_path / "in.json", tmp_path / "out.json", tmp_path / "rep.json"
    anim = _bake(src)
    r = run("reduce", str(src), "-o", str(out), "--tolerance", "0.05", "--report", str(rep))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    report = json.loads(rep.read_text())
    reduced = keybake.load(str(out))
    errors = oracle_errors(anim, reduced, 3.0, "slerp")  # default shell: 3 cm at 0.01 m per unit
    assert max(errors.values()) <= 0.05
    by_label = {t["label"]: t for t in report["reducedTracks"]}
    for tr in doc["tracks"]:
        row = by_label[tr["name"]]
        assert row["keysOut"] == len(tr["times"]) < row["keysIn"] == 121
        assert row["maxError"] == pytest.approx(errors[tr["name"]], rel=1e-6, abs=1e-12)
    assert report["tolerance"] == 0.05 and report["shell"] == pytest.approx(3.0) and report["space"] == "world"
    assert report["keysOut"] == sum(len(t["times"]) for t in doc["tracks"])
    # sparse by default: the prop keeps one key, the arm's constant translation and every scale are one row
    prop = next(t for t in doc["tracks"] if t["name"] == "/prop")
    arm = next(t for t in doc["tracks"] if t["name"] == "/root/arm")
    assert len(prop["times"]) == 1
    assert len(arm["translation"]) == 1 and len(arm["scale"]) == 1 and len(arm["rotation"]) == len(arm["times"])


def test_report_to_stdout_and_dense_output_on_request(tmp_path):
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    _bake(src)
    r = run("reduce", str(src), "-o", str(out), "--tolerance", "0.05", "--report", "-", "--dense")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["inputs"] == [str(src)] and report["outputs"] == [str(out)] and report["keysIn"] == 363
    arm = next(t for t in json.loads(out.read_text())["tracks"] if t["name"] == "/root/arm")
    assert len(arm["translation"]) == len(arm["times"])  # dense: one row per key


def test_local_space_keeps_fewer_keys_but_misses_the_world_bound(tmp_path):
    src = tmp_path / "in.json"
    anim = _bake(src)
    counts, worst = {}, {}
    for space in ("world", "local"):
        out = tmp_path / f"{space}.json"
        r = run("reduce", str(src), "-o", str(out), "--tolerance", "0.02", "--space", space)
        assert r.returncode == 0, r.stderr
        reduced = keybake.load(str(out))
        counts[space] = sum(t.key_count for t in reduced.tracks)
        worst[space] = oracle_errors(anim, reduced, 3.0, "slerp")["/root/arm"]
    assert worst["world"] <= 0.02 < worst["local"]
    assert counts["local"] < counts["world"]


def test_resample_then_reduce(tmp_path):
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    _bake(src, n=31)
    r = run("resample", str(src), "-o", str(out), "--fps", "96", "--reduce", "0.05")
    assert r.returncode == 0, r.stderr
    baked = keybake.resample(keybake.load(str(src)), fps=96)
    reduced = keybake.load(str(out))
    assert sum(t.key_count for t in reduced.tracks) < sum(t.key_count for t in baked.tracks)
    assert max(oracle_errors(baked, reduced, 3.0, "slerp").values()) <= 0.05


@pytest.mark.parametrize("args, where", [
    (["--tolerance", "-1"], "--tolerance"), (["--shell", "0"], "--shell"), (["--space", "planet"], "--space"),
])
def test_bad_values_are_one_line_errors_naming_the_flag(tmp_path, args, where):
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    _bake(src, n=5)
    r = run("reduce", str(src), "-o", str(out), *args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and where in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_resample_reduce_names_its_own_flag(tmp_path):
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    _bake(src, n=5)
    r = run("resample", str(src), "-o", str(out), "--reduce", "-1")
    assert r.returncode == 2 and "--reduce" in r.stderr and not out.exists()


def test_report_and_output_cannot_both_be_stdout(tmp_path):
    src = tmp_path / "in.json"
    _bake(src, n=5)
    r = run("reduce", str(src), "-o", "-", "--report", "-")
    assert r.returncode == 2 and "stdout" in r.stderr
