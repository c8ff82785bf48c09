"""``keybake skin`` and ``keybake resample --space world`` on the command line.

Oracles: ``UsdSkel.BakeSkinning`` on a copy of the stage (world positions of
the points) and ``ComputeLocalToWorldTransform``; the CLI's output is read
back with OpenUSD / json only.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner
from pxr import Usd

from keybake.cli.main import cli, main
from test_skin_usd import assert_close_to_oracle, authored_times, fixture, usd_baked
from test_world_usd import WORLD, usd_world


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def run_main(capsys, *args):
    """The console entry point (usage errors are worded there): (exit status, stderr)."""
    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in args])
    return exit_.value.code, capsys.readouterr().err


@pytest.mark.parametrize("name", ["lbs.usda", "dqs.usda", "tube.usda"])
def test_skin_source_at_authored_times_equals_bakeskinning(tmp_path, name):
    src = fixture(name)
    times = authored_times(src)
    out = tmp_path / "skinned.usda"
    r = run("skin", src, "-o", out, "--skinning", "source", "--method", "source",
            "--times", ",".join(map(repr, times.tolist())))
    assert r.exit_code == 0, r.output
    stage = Usd.Stage.Open(str(out))
    baked = [str(p.GetPath()) for p in stage.Traverse() if p.GetAttribute("points").GetNumTimeSamples()]
    assert baked
    assert_close_to_oracle(stage, usd_baked(src, tmp_path), baked, times)


def test_skin_at_a_rate_with_screw_joints_writes_every_sample(tmp_path):
    out = tmp_path / "skinned.usdc"
    r = run("skin", fixture("tube.usda"), "-o", out, "--fps", "60", "--method", "screw", "--skinning", "dqs", "-q")
    assert r.exit_code == 0 and r.stderr == ""
    stage = Usd.Stage.Open(str(out))
    samples = stage.GetPrimAtPath("/World/Char/Tube").GetAttribute("points").GetTimeSamples()
    np.testing.assert_allclose(samples, np.arange(61) * 0.4)  # 24 time codes per second, sampled at 60 fps


def test_method_source_is_listed_and_unknown_methods_name_it(tmp_path, capsys):
    code, err = run_main(capsys, "skin", fixture("lbs.usda"), "-o", tmp_path / "x.usda", "--method", "cubicish")
    assert code == 2
    assert "--method: expected one of" in err and "source" in err and "'cubicish'" in err
    assert not os.path.exists(tmp_path / "x.usda")


@pytest.mark.parametrize("args, message", [
    (("-o", "{tmp}/x.json"), "cannot write .json; expected .usda, .usdc or .usd"),
    (("-o", "-"), "expected an output file"),
    (("-o", "{tmp}/x.usda", "--skinning", "linear"), "--skinning: expected one of source, dqs, lbs"),
])
def test_skin_refusals(tmp_path, capsys, args, message):
    code, err = run_main(capsys, "skin", fixture("lbs.usda"), *[a.format(tmp=tmp_path) for a in args])
    assert code == 2 and message in err, err
    assert err.count("keybake: error:") == 1 and "Traceback" not in err
    assert os.listdir(tmp_path) == []


def test_a_stage_without_skinning_is_one_error_and_no_output(tmp_path):
    src = os.path.join(os.path.dirname(fixture("lbs.usda")), "..", "nested.usda")
    r = run("skin", src, "-o", tmp_path / "x.usda")
    assert r.exit_code == 2 and "expected a SkelRoot binding a Skeleton to point-based prims" in r.stderr
    assert os.listdir(tmp_path) == []


def test_failed_skin_leaves_an_existing_output_alone(tmp_path):
    out = tmp_path / "x.usda"
    out.write_text("keep me")
    r = run("skin", fixture("lbs.usda"), "-o", out, "--fps", "-1")
    assert r.exit_code == 2 and "--fps: expected a positive number" in r.stderr
    assert out.read_text() == "keep me"


def test_resample_space_world_writes_world_tracks(tmp_path):
    out = tmp_path / "world.json"
    r = run("resample", WORLD, "-o", out, "--space", "world", "--fps", "96")
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["tracks"] and all("parent" not in t or t["parent"] is None for t in doc["tracks"])
    import keybake

    for track in keybake.load(str(out)).tracks:
        m = np.zeros((track.key_count, 4, 4))
        m[:] = keybake.matrix_from_trs(track.translation, track.rotation, track.scale)
        np.testing.assert_allclose(m, usd_world(WORLD, track.name, track.times), atol=1e-9, rtol=0)


def test_resample_space_world_refuses_gltf_output_before_baking(tmp_path):
    r = run("resample", WORLD, "-o", tmp_path / "w.gltf", "--space", "world")
    assert r.exit_code == 2 and "--space: expected a JSON or USD output for world-space tracks, got glTF" in r.stderr
    assert os.listdir(tmp_path) == []


def test_resample_space_local_is_the_default(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert run("resample", WORLD, "-o", a, "--fps", "48").exit_code == 0
    assert run("resample", WORLD, "-o", b, "--fps", "48", "--space", "local").exit_code == 0
    assert a.read_bytes() == b.read_bytes()
