"""The glTF options on the command line: --animation, --tcps, --gltf-interpolation."""
from __future__ import annotations

import json

from click.testing import CliRunner

from keybake.cli.main import cli
from gltfhelpers import channel_curves, fx, gltf_validator  # noqa: F401


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_flags_choose_the_clip_the_rate_and_the_written_sampler(tmp_path, gltf_validator):
    out = tmp_path / "run.glb"
    result = run("resample", fx("two_clips.gltf"), "--animation", "Run", "--tcps", "30", "--fps", "60",
                 "--gltf-interpolation", "step", "-o", out)
    assert result.exit_code == 0, result.output
    gltf_validator.assert_valid(str(out))
    curves = channel_curves(str(out))
    (kind, inputs, _), = [v for k, v in curves.items() if k == (0, "rotation")]
    assert kind == "STEP" and len(inputs) == 31 and inputs[-1] == 0.5  # Run: 0.5 s at 60 fps
    report = json.loads(run("inspect", "--json", str(out), "--animation", "Run", "--tcps", "30").output)
    assert report["timeCodesPerSecond"] == 30 and report["tracks"][0]["end"] == 15.0
    assert [a["name"] for a in report["metadata"]["gltf"]["animations"]] == ["Walk", "Run"]


def test_unknown_clip_is_a_one_line_error_naming_the_flag():
    result = run("inspect", fx("two_clips.gltf"), "--animation", "Jump")
    assert result.exit_code == 2
    assert result.output.strip().splitlines()[-1] == (
        f"keybake: error: {fx('two_clips.gltf')}: --animation: expected an animation name or index "
        "(0: 'Walk', 1: 'Run'), got 'Jump'")


def test_overlapping_clips_warning_names_the_flag():
    result = run("inspect", fx("two_clips.gltf"))
    assert result.exit_code == 0
    assert "/animations/1: --animation: animations 0 and 1 both animate node 0 translation" in result.output
