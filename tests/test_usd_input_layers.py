"""No layer of a USD input is replaced unless asked (found by the adversarial pass).

``resample wrap.usda -o base.usda --usd-layout flatten`` (wrap sublayers
base) replaced the input's sublayer without ``--force``, exit 0: only the
root file was compared with the output.  The oracle is the folder's bytes.
"""
from __future__ import annotations

import os
import shutil

import pytest

from errorcases import assert_one_error, folder_state, run_cli

NESTED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd", "nested.usda")


def _scene(tmp_path, how="subLayers = [@./base.usda@]"):
    shutil.copy(NESTED, tmp_path / "base.usda")
    (tmp_path / "wrap.usda").write_text(f"#usda 1.0\n(\n    {how}\n)\n")
    return folder_state(tmp_path)


@pytest.mark.parametrize("layout", ["flatten", "overlay", "delta"])
def test_an_output_over_a_sublayer_of_the_input_is_refused(tmp_path, layout):
    before = _scene(tmp_path)
    result = run_cli(["resample", "wrap.usda", "-o", "base.usda", "--usd-layout", layout, "--fps", "6"],
                     cwd=str(tmp_path))
    flag = "--force" if layout == "flatten" else "--usd-layout"
    assert_one_error(result, f"keybake: error: base.usda: {flag}: ", "a layer of the input")
    assert folder_state(tmp_path) == before


def test_a_batch_output_over_a_sublayer_of_another_input_is_refused(tmp_path):
    """shots/wrap.usda sublayers lib/base.usda; baking base.usda into lib/ would replace that layer."""
    for folder in ("shots", "lib"):
        os.mkdir(tmp_path / folder)
    shutil.copy(NESTED, tmp_path / "lib" / "base.usda")
    shutil.copy(NESTED, tmp_path / "base.usda")
    (tmp_path / "shots" / "wrap.usda").write_text("#usda 1.0\n(\n    subLayers = [@../lib/base.usda@]\n)\n")
    before = {name: folder_state(tmp_path / name) for name in ("lib", "shots")}
    result = run_cli(["resample", "shots/wrap.usda", "base.usda", "--out-dir", "lib", "--usd-layout", "flatten",
                      "--fps", "6"], cwd=str(tmp_path))
    assert_one_error(result, "a layer of the input")
    assert {name: folder_state(tmp_path / name) for name in ("lib", "shots")} == before


def test_force_allows_flatten_over_a_sublayer(tmp_path):
    _scene(tmp_path)
    result = run_cli(["resample", "wrap.usda", "-o", "base.usda", "--usd-layout", "flatten", "--fps", "6",
                      "--force"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr


def test_rebaking_over_an_earlier_bake_is_still_allowed(tmp_path):
    _scene(tmp_path)
    for _ in range(2):
        result = run_cli(["resample", "wrap.usda", "-o", "baked.usda", "--fps", "6"], cwd=str(tmp_path))
        assert result.code == 0, result.stderr
