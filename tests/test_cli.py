"""The command line: inspect, convert, diff (incl. --shell/--mesh), batch resample, determinism."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from scipy.spatial.transform import Rotation

import keybake
from helpers import ARM, R, doc_from_arrays
from keybake.cli.main import cli


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def _write(path, doc):
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture
def two_tracks(tmp_path):
    q = Rotation.from_euler("xyz", [[0, 0, 0], [0, 90, 0], [0, 180, 0]], degrees=True).as_quat(scalar_first=True)
    q[2] *= -1  # a sign flip for inspect to report
    doc = doc_from_arrays(
        dict(name="/A", times=np.array([0.0, 5.0, 12.0]), rotation=q, translation=np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]])),
        dict(name="/B", times=np.array([2.0, 4.0]), euler={"order": "ZYX", "degrees": [[0, 0, 0], [0, 0, 45]]},
             scale=np.array([[1.0, -1.0, 1.0]])),
    )
    return _write(tmp_path / "two.json", doc)


def test_inspect_text_lists_tracks_key_counts_ranges_and_warnings(two_tracks):
    r = run("inspect", two_tracks)
    assert r.exit_code == 0, r.output
    assert "/A: 3 keys 0..12" in r.output and "/B: 2 keys 2..4" in r.output
    assert "sign flip" in r.output and "negative scale" in r.output
    assert "max step 90.000 deg" in r.output


def test_inspect_json_reports_the_documented_fields(two_tracks):
    r = run("inspect", two_tracks, "--json")
    assert r.exit_code == 0
    rep = json.loads(r.output)
    assert rep["trackCount"] == 2 and rep["keyRange"] == [0.0, 12.0]
    a, b = rep["tracks"]
    assert (a["name"], a["keys"], a["start"], a["end"], a["source"]) == ("/A", 3, 0.0, 12.0, "quaternion")
    assert a["maxAngularStepDeg"] == pytest.approx(90.0, abs=1e-9)
    assert any("sign flip" in w for w in a["warnings"])
    assert b["eulerOrder"] == "ZYX" and b["source"].startswith("euler")
    assert b["maxAngularStepDeg"] == pytest.approx(45.0, abs=1e-9)
    assert any("negative scale" in w for w in b["warnings"])


def test_convert_json_to_json_keeps_keys_exactly(two_tracks, tmp_path):
    out = tmp_path / "conv.json"
    r = run("convert", two_tracks, "-o", out)
    assert r.exit_code == 0, r.output
    src, dst = keybake.load(str(two_tracks)), keybake.load(str(out))
    for a, b in zip(src.tracks, dst.tracks):
        np.testing.assert_array_equal(a.times, b.times)
        np.testing.assert_array_equal(a.translation, b.translation)
        np.testing.assert_array_equal(a.scale, b.scale)
        # same rotation; output is made sign-continuous, so compare up to sign per key
        np.testing.assert_array_equal(np.abs(a.rotation), np.abs(b.rotation))
    raw = json.loads(out.read_text())
    rot = np.array(raw["tracks"][0]["rotation"])
    assert np.all(np.sum(rot[1:] * rot[:-1], axis=1) >= 0)


def test_diff_of_a_file_with_itself_exits_0(two_tracks):
    r = run("diff", two_tracks, two_tracks)
    assert r.exit_code == 0, r.output
    assert "same within tolerance" in r.output


def _rotated_copy(tmp_path, degrees, offset=(0.0, 0.0, 0.0)):
    """arm.json with every key rotated by `degrees` about Z afterwards and shifted by offset."""
    doc = json.load(open(ARM))
    t = doc["tracks"][0]
    extra = Rotation.from_euler("z", degrees, degrees=True)
    t["rotation"] = (extra * R(t["rotation"])).as_quat(scalar_first=True).tolist()
    t["translation"] = (np.array(t["translation"]) + offset).tolist()
    return _write(tmp_path / f"rot{degrees}.json", doc)


def test_diff_exit_code_follows_rotation_and_position_tolerances(tmp_path):
    b = _rotated_copy(tmp_path, 0.01, offset=(0.0, 0.002, 0.0))
    r = run("diff", ARM, b, "--json")
    assert r.exit_code == 1
    rep = json.loads(r.output)
    assert rep["different"] is True
    assert rep["tracks"][0]["rotDeg"] == pytest.approx(0.01, rel=1e-6)
    assert rep["tracks"][0]["pos"] == pytest.approx(0.002, rel=1e-6)
    assert run("diff", ARM, b, "--rot-tol", "0.02", "--pos-tol", "0.003").exit_code == 0
    assert run("diff", ARM, b, "--rot-tol", "0.02", "--pos-tol", "0.001").exit_code == 1
    assert run("diff", ARM, b, "--rot-tol", "0.005", "--pos-tol", "0.003").exit_code == 1


def _brute_force_displacement(a_path, b_path, points):
    """max over samples of A's times and over ALL points of |M_A p - M_B p| (B slerped at A's times)."""
    a, b = keybake.load(str(a_path)), keybake.load(str(b_path))
    worst = 0.0
    for ta in a.tracks:
        tb = next(t for t in b.tracks if t.name == ta.name)
        for k, time in enumerate(ta.times):
            ma = R(ta.rotation[k]).as_matrix() * ta.scale[k]
            # B at A's time by scipy Slerp + np.interp, not keybake's evaluation
            from scipy.spatial.transform import Slerp
            rb = Slerp(tb.times, R(tb.rotation))([np.clip(time, tb.times[0], tb.times[-1])])
            trb = np.array([np.interp(time, tb.times, tb.translation[:, c]) for c in range(3)])
            sb = np.array([np.interp(time, tb.times, tb.scale[:, c]) for c in range(3)])
            mb = rb.as_matrix()[0] * sb
            pa = points @ ma.T + ta.translation[k]
            pb = points @ mb.T + trb
            worst = max(worst, np.linalg.norm(pa - pb, axis=1).max())
    return worst


def test_diff_shell_reports_the_worst_virtual_vertex_displacement(tmp_path):
    b = _rotated_copy(tmp_path, 1.0)
    r = run("diff", ARM, b, "--shell", "2.5", "--json", "--rot-tol", "10", "--pos-tol", "1")
    rep = json.loads(r.output)
    shell = np.concatenate([np.eye(3), -np.eye(3)]) * 2.5
    assert rep["tracks"][0]["shell"] == pytest.approx(_brute_force_displacement(ARM, b, shell), rel=1e-9)
    assert r.exit_code == 1  # default --dist-tol 1e-5
    assert run("diff", ARM, b, "--shell", "2.5", "--rot-tol", "10", "--dist-tol", "1").exit_code == 0


@pytest.mark.parametrize("ext", ["obj", "ply"])
def test_diff_mesh_displacement_equals_brute_force_over_all_vertices(tmp_path, ext):
    rng = np.random.default_rng(3)
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    mesh.vertices = mesh.vertices * [3.0, 1.0, 0.5] + [0.5, -2.0, 1.0] + rng.normal(scale=0.05, size=mesh.vertices.shape)
    path = tmp_path / f"m.{ext}"
    mesh.export(str(path))
    verts = np.asarray(trimesh.load(str(path), force="mesh").vertices)  # as written (file precision)
    b = _rotated_copy(tmp_path, 2.0, offset=(0.0, 0.0, 0.01))
    r = run("diff", ARM, b, "--mesh", path, "--json", "--rot-tol", "10", "--pos-tol", "1", "--dist-tol", "100")
    assert r.exit_code == 0, r.output
    got = json.loads(r.output)["tracks"][0]["mesh"]
    assert got == pytest.approx(_brute_force_displacement(ARM, b, verts), rel=1e-9)


def test_batch_resample_writes_one_output_per_input_into_out_dir(tmp_path, two_tracks):
    out_dir = tmp_path / "baked"
    out_dir.mkdir()
    r = run("resample", ARM, two_tracks, "--out-dir", out_dir, "--step", "2")
    assert r.exit_code == 0, r.output
    assert sorted(os.listdir(out_dir)) == ["arm.json", "two.json"]
    arm = json.loads((out_dir / "arm.json").read_text())
    assert arm["tracks"][0]["times"] == [2.0 * k for k in range(13)]
    two = json.loads((out_dir / "two.json").read_text())
    assert two["tracks"][1]["times"] == two["tracks"][0]["times"]  # every track at the same times


def test_same_input_twice_gives_identical_bytes(tmp_path, two_tracks):
    outs = []
    for k in range(2):
        out = tmp_path / f"o{k}.json"
        assert run("resample", two_tracks, "-o", out, "--fps", "29.97", "--method", "screw").exit_code == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    n = len(json.loads(outs[0])["tracks"][0]["times"])
    rows = [line for line in outs[0].splitlines() if line.strip().startswith(b"[") and line.strip().rstrip(b",").endswith(b"]")]
    assert len(rows) == 2 * 3 * n  # one sample per line per channel: diff-friendly


def test_quiet_silences_warnings_and_default_prints_them(tmp_path):
    doc = doc_from_arrays(dict(name="/N", times=np.array([0.0, 1.0]), rotation=np.array([[2.0, 0, 0, 0], [1, 0, 0, 0]])))
    src = _write(tmp_path / "nonunit.json", doc)
    loud = run("resample", src, "-o", tmp_path / "a.json")
    quiet = run("resample", src, "-o", tmp_path / "b.json", "-q")
    assert loud.exit_code == 0 and quiet.exit_code == 0
    assert "warning" in loud.stderr and "non-unit" in loud.stderr
    assert quiet.stderr == ""
    assert run("resample", src, "-o", tmp_path / "c.json", "--strict").exit_code == 2


def test_version_prints_the_package_version():
    r = run("--version")
    assert r.exit_code == 0 and keybake.__version__ in r.output


def test_stdout_dash_writes_json_only_to_stdout():
    r = CliRunner().invoke(cli, ["resample", ARM, "-o", "-", "--step", "12"])
    assert r.exit_code == 0
    assert json.loads(r.stdout)["tracks"][0]["times"] == [0.0, 12.0, 24.0]
    assert r.stderr == ""
