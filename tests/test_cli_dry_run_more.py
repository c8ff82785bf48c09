"""--dry-run and --report on the commands that write: skin and reduce (resample/convert: test_daily_report)."""
from __future__ import annotations

import json
import os

from click.testing import CliRunner

from keybake.cli.main import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKIN = os.path.join(ROOT, "fixtures", "usd", "skin", "lbs.usda")
ARM = os.path.join(ROOT, "fixtures", "examples", "arm.json")


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_skin_dry_run_writes_nothing_and_reports_what_it_would(tmp_path):
    out = tmp_path / "baked.usda"
    r = run("skin", SKIN, "-o", out, "--fps", "24", "--dry-run", "--report", "-")
    assert r.exit_code == 0, r.output
    assert not out.exists() and os.listdir(tmp_path) == []
    doc = json.loads(r.stdout)
    assert doc["command"] == "skin" and doc["dryRun"] is True and doc["outputs"] == [str(out)]
    assert doc["prims"] >= 1 and doc["samples"] >= 2 and doc["vertices"] > 0


def test_skin_report_to_a_file_beside_a_real_bake(tmp_path):
    out, rep = tmp_path / "baked.usda", tmp_path / "report.json"
    r = run("skin", SKIN, "-o", out, "--fps", "24", "--report", rep)
    assert r.exit_code == 0, r.output
    doc = json.loads(rep.read_text())
    assert out.exists() and doc["dryRun"] is False and doc["inputs"] == [SKIN]


def test_reduce_dry_run_writes_nothing(tmp_path):
    out = tmp_path / "small.json"
    r = run("reduce", ARM, "-o", out, "--tolerance", "0.01", "--dry-run", "--report", "-")
    assert r.exit_code == 0, r.output
    assert not out.exists()
    doc = json.loads(r.stdout)
    assert doc["dryRun"] is True and doc["outputs"] == [str(out)]
    # the shared run report, with reduce's own figures
    assert doc["command"] == "reduce" and doc["inputs"] == [ARM] and doc["ok"] is True
    assert doc["tracks"] == len(doc["reducedTracks"]) and doc["keysIn"] == sum(t["keysIn"] for t in doc["reducedTracks"])
    assert "reduceSeconds" in doc["timings"] and "totalSeconds" in doc["timings"]
