"""Output paths are checked before any work, and an overlay never sublayers itself."""
from __future__ import annotations

import os
import shutil

from click.testing import CliRunner

from keybake.cli.main import cli

HERE = os.path.dirname(os.path.abspath(__file__))
TRS = os.path.join(HERE, "..", "fixtures", "usd", "trs.usda")


def run(*args):
    return CliRunner().invoke(cli, list(args))


def test_missing_output_folder_is_refused_before_the_input_is_read(tmp_path):
    # the input does not exist either: the error must be about the output
    result = run("resample", str(tmp_path / "absent.json"), "-o", str(tmp_path / "no" / "out.json"))
    assert result.exit_code == 2
    assert "output folder does not exist" in result.output and "no/out.json" in result.output


def test_overlay_onto_its_own_input_is_refused_and_the_input_kept(tmp_path):
    src = tmp_path / "shot.usda"
    shutil.copy(TRS, src)
    before = src.read_bytes()
    result = run("resample", str(src), "-o", str(src))
    assert result.exit_code == 2
    assert "overlay would sublayer itself" in result.output
    assert src.read_bytes() == before


def test_flatten_may_replace_its_own_input_with_force(tmp_path):
    """Issue 10: refused without --force (the input is kept), done with it."""
    from pxr import Usd

    src = tmp_path / "shot.usda"
    shutil.copy(TRS, src)
    before = src.read_bytes()
    refused = run("resample", str(src), "-o", str(src), "--usd-layout", "flatten", "--fps", "12")
    assert refused.exit_code == 2 and "--force: writing would replace the input" in refused.output
    assert src.read_bytes() == before
    result = run("resample", str(src), "-o", str(src), "--usd-layout", "flatten", "--fps", "12", "--force")
    assert result.exit_code == 0, result.output
    stage = Usd.Stage.Open(str(src))
    assert not stage.GetRootLayer().subLayerPaths
    assert stage.GetPrimAtPath("/World/Ground").IsValid()  # static prims survive the flatten


def test_batch_refuses_two_inputs_that_would_share_an_output(tmp_path):
    src = os.path.join(HERE, "..", "fixtures", "examples", "arm.json")
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        shutil.copy(src, tmp_path / sub / "arm.json")
    (tmp_path / "out").mkdir()
    result = run("resample", str(tmp_path / "a" / "arm.json"), str(tmp_path / "b" / "arm.json"),
                 "--out-dir", str(tmp_path / "out"))
    assert result.exit_code == 2
    assert "would both be written to" in result.output
    assert not any((tmp_path / "out").iterdir())  # refused before anything was written
