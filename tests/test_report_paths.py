"""``--report FILE`` never replaces an input or the bake (found by the adversarial pass).

``keybake resample a.json -o b.json --report a.json`` (also reduce,
convert, skin, plot) overwrote the input with the report, exit 0;
``--report b.json`` replaced the bake with it.  Now refused before
anything is read; the oracle is the folder's bytes before and after.
"""
from __future__ import annotations

import os
import shutil

import pytest

from errorcases import assert_one_error, doc_bytes, folder_state, good, run_cli
from test_skin_usd import fixture

JSON_COMMANDS = {
    "resample": ["resample", "in.json", "-o", "out.json"],
    "convert": ["convert", "in.json", "-o", "out.json"],
    "reduce": ["reduce", "in.json", "-o", "out.json"],
    "plot": ["plot", "in.json", "-o", "out.png"],
    "resample-batch": ["resample", "in.json", "--out-dir", "."],
}


def _folder(tmp_path):
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    shutil.copy(fixture("dqs.usda"), tmp_path / "rig.usda")
    os.symlink("in.json", tmp_path / "link.json")
    return folder_state(tmp_path)


@pytest.mark.parametrize("command", list(JSON_COMMANDS))
@pytest.mark.parametrize("report", ["in.json", "./in.json", "link.json"])
def test_a_report_over_the_input_is_refused(tmp_path, command, report):
    before = _folder(tmp_path)
    args = JSON_COMMANDS[command] + ["--report", report]
    if command == "resample-batch":
        args.append("--force")  # the batch writes ./in.json over its input only with --force
    result = run_cli(args, cwd=str(tmp_path))
    assert_one_error(result, f"keybake: error: {report}: --report: the report would replace the input")
    assert folder_state(tmp_path) == before


@pytest.mark.parametrize("command", ["resample", "convert", "reduce"])
def test_a_report_over_the_output_is_refused(tmp_path, command):
    before = _folder(tmp_path)
    result = run_cli(JSON_COMMANDS[command] + ["--report", "./out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: ./out.json: --report: the report would replace the output out.json")
    assert folder_state(tmp_path) == before


def test_skin_report_over_its_input_is_refused(tmp_path):
    before = _folder(tmp_path)
    result = run_cli(["skin", "rig.usda", "-o", "baked.usda", "--report", "rig.usda"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: rig.usda: --report: the report would replace the input rig.usda")
    assert folder_state(tmp_path) == before


def test_a_report_beside_the_output_is_written(tmp_path):
    _folder(tmp_path)
    result = run_cli(["resample", "in.json", "-o", "out.json", "--report", "report.json"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    assert (tmp_path / "report.json").read_text().startswith("{")


@pytest.mark.parametrize("args", [["diff", "in.json", "in.json", "--report", "./in.json"],
                                  ["inspect", "in.json", "--report", "link.json"]])
def test_diff_and_inspect_reports_over_an_input_are_refused(tmp_path, args):
    before = _folder(tmp_path)
    result = run_cli(args, cwd=str(tmp_path))
    assert_one_error(result, f"keybake: error: {args[-1]}: --report: the report would replace the input in.json")
    assert folder_state(tmp_path) == before


def test_a_plot_over_its_input_is_refused(tmp_path):
    (tmp_path / "in.png").write_bytes(doc_bytes(good()))  # a JSON document named .png
    before = folder_state(tmp_path)
    result = run_cli(["plot", "in.png", "--input-format", "json", "-o", "in.png"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: in.png: --output: the plot would replace the input in.png")
    assert folder_state(tmp_path) == before
