"""--report, --dry-run, the progress bar, global options, diff's wording (issue 15 items 2 and 4)."""
from __future__ import annotations

import json
import os
import pty
import subprocess

import pytest

import keybake
from errorcases import PRECIOUS, assert_untouched, keybake_command, run_cli, run_subprocess

ARM = os.path.join(os.path.dirname(__file__), "..", "fixtures", "examples", "arm.json")
TRS = os.path.join(os.path.dirname(__file__), "..", "fixtures", "usd", "trs.usda")
#: A bake that takes well over a second: 1 s of animation at 2 M samples per second.
SLOW = ["--fps", "2000000", "--max-samples", "100000000"]


def test_resample_report_counts_what_was_read_and_written(tmp_path):
    out = tmp_path / "baked.json"
    result = run_cli(["resample", ARM, "-o", out, "--fps", "60", "--report", "-"])
    assert result.code == 0, result.stderr
    report = json.loads(result.stdout)
    source, baked = keybake.load(ARM), keybake.load(str(out))  # the oracle: the files themselves
    assert report["command"] == "resample" and report["ok"] is True and report["dryRun"] is False
    assert report["inputs"] == [ARM] and report["outputs"] == [str(out)]
    assert report["tracks"] == len(source.tracks)
    assert report["keysIn"] == sum(t.key_count for t in source.tracks)
    assert report["keysOut"] == sum(t.key_count for t in baked.tracks)
    assert report["samples"] == baked.tracks[0].key_count
    assert report["timings"]["totalSeconds"] >= report["timings"]["bakeSeconds"] > 0


def test_dry_run_writes_nothing_and_reports_what_would_be(tmp_path):
    existing = tmp_path / "baked.json"
    existing.write_bytes(PRECIOUS)
    result = run_cli(["resample", ARM, "-o", existing, "--dry-run", "--report", tmp_path / "r.json"])
    assert result.code == 0, result.stderr
    assert_untouched(str(existing))
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["dryRun"] is True and report["outputs"] == [str(existing)]
    assert report["files"][0]["written"] is False and report["keysOut"] == 25
    batch = run_cli(["resample", ARM, TRS, "--out-dir", tmp_path / "new", "--dry-run", "-q"])
    assert batch.code == 0 and not os.path.exists(tmp_path / "new")
    assert sorted(os.listdir(tmp_path)) == ["baked.json", "r.json"]


def test_dry_run_still_refuses_what_the_write_would(tmp_path):
    result = run_cli(["convert", ARM, "-o", tmp_path / "x.txt", "--dry-run"])
    assert result.code == 2 and "unsupported extension '.txt'" in result.stderr


def test_report_and_output_cannot_both_be_stdout():
    result = run_cli(["resample", ARM, "-o", "-", "--report", "-"])
    assert result.code == 2 and "--report - and -o - both write to stdout" in result.stderr


@pytest.mark.parametrize("args", [["inspect", ARM], ["diff", ARM, ARM], ["convert", ARM, "-o", "{tmp}/c.json"]])
def test_every_command_takes_report(tmp_path, args):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    result = run_cli(args + ["--report", tmp_path / "r.json"])
    assert result.code == 0, result.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["command"] == args[0] and ARM in report["inputs"]


def test_global_options_before_the_command(tmp_path):
    doc = json.load(open(ARM))
    doc["tracks"][0]["rotation"][1] = [0.8, 0, 0.8, 0]  # non-unit: a warning
    src = tmp_path / "warn.json"
    src.write_text(json.dumps(doc))
    loud = run_cli(["resample", src, "-o", tmp_path / "a.json"])
    assert loud.code == 0 and "warning" in loud.stderr
    assert run_cli(["-q", "resample", src, "-o", tmp_path / "b.json"]).stderr == ""
    strict = run_cli(["--strict", "resample", src, "-o", tmp_path / "c.json"])
    assert strict.code == 2 and "--strict makes warnings errors" in strict.stderr
    assert not os.path.exists(tmp_path / "c.json")
    debug = run_subprocess(["--debug", "resample", "nope.json", "-o", tmp_path / "d.json"])
    assert "Traceback" in debug.stderr


def test_no_progress_bar_when_piped(tmp_path):
    result = run_subprocess(["resample", ARM, "-o", tmp_path / "slow.json", *SLOW], timeout=120)
    assert result.code == 0 and result.stderr == ""


def _stderr_on_a_tty(args) -> bytes:
    leader, follower = pty.openpty()
    p = subprocess.Popen(keybake_command() + [str(a) for a in args], stderr=follower, stdout=subprocess.DEVNULL)
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    assert p.wait(timeout=120) == 0
    os.close(leader)
    return b"".join(chunks)


def test_progress_bar_on_a_tty_for_a_long_bake_only_and_never_with_quiet(tmp_path):
    assert b"keybake [" in _stderr_on_a_tty(["resample", ARM, "-o", tmp_path / "a.json", *SLOW])
    assert _stderr_on_a_tty(["-q", "resample", ARM, "-o", tmp_path / "b.json", *SLOW]) == b""
    assert _stderr_on_a_tty(["resample", ARM, "-o", tmp_path / "c.json"]) == b""  # short: no bar


def test_diff_says_which_tolerance_failed_by_how_much_and_when(tmp_path):
    a, b = tmp_path / "slerp.json", tmp_path / "held.json"
    assert run_cli(["resample", ARM, "-o", a, "--fps", "60"]).code == 0
    assert run_cli(["resample", ARM, "-o", b, "--fps", "60", "--method", "step"]).code == 0
    result = run_cli(["diff", a, b, "--rot-tol", "0.01", "--pos-tol", "1e-4", "--scale-tol", "1"])
    assert result.code == 1
    failures = json.loads(run_cli(["diff", a, b, "--rot-tol", "0.01", "--pos-tol", "1e-4", "--json"]).stdout)
    failed = failures["tracks"][0]["failed"]
    lines = result.stdout.decode().splitlines()
    assert lines[-1] == "different"
    for f, flag in zip(failed, ("--rot-tol", "--pos-tol")):
        line = next(ln for ln in lines if flag in ln)
        assert f"{flag} {f['tolerance']:g} by {f['excess']:.6g} at t={f['time']:g}" in line
    assert not any("--scale-tol" in ln for ln in lines)  # scale was within its tolerance
    quiet = run_cli(["-q", "diff", a, b])
    assert quiet.code == 1 and quiet.stdout == b"different\n"


def test_every_command_help_has_examples_and_diff_defines_its_measures():
    from keybake.cli.registry import COMMANDS

    for name in COMMANDS:
        text = run_cli([name, "--help"]).stdout.decode()
        assert "Example" in text, name
    diff_help = " ".join(run_cli(["diff", "--help"]).stdout.decode().split())
    for word in ("rot, the angle (degrees)", "pos, the distance", "scale, the largest", "shell (--shell R)"):
        assert word in diff_help


def _fidelity(tmp_path, *args):
    result = run_cli(["resample", ARM, "-o", tmp_path / "f.json", "--report", "-", *args])
    assert result.code == 0, result.stderr
    return json.loads(result.stdout)["playback"]


def test_report_fidelity_is_zero_when_the_bake_plays_back_exactly_and_shrinks_quadratically(tmp_path):
    # arm.json: constant-rate turn about one axis and a straight line: slerp samples replay it exactly
    exact = _fidelity(tmp_path, "--fps", "4", "--method", "slerp")
    assert exact["maxRotDeg"] < 1e-9 and exact["maxPos"] < 1e-12
    # screw motion moves on an arc; its slerp/linear playback cuts chords: error ~ step^2
    coarse, fine = (_fidelity(tmp_path, "--fps", f, "--method", "screw")["maxPos"] for f in ("4", "8"))
    assert coarse > 1e-3 and 3.5 < coarse / fine < 4.5


def test_convert_dry_run_and_flatten(tmp_path):
    out = tmp_path / "trs.usda"
    dry = run_cli(["convert", TRS, "-o", out, "--flatten", "--dry-run", "--report", "-"])
    assert dry.code == 0 and not out.exists()
    assert json.loads(dry.stdout)["outputs"] == [str(out)]
    assert run_cli(["convert", TRS, "-o", out, "--flatten"]).code == 0
    assert run_cli(["convert", TRS, "-o", tmp_path / "ref.usda", "--usd-layout", "flatten"]).code == 0
    assert out.read_bytes() == (tmp_path / "ref.usda").read_bytes()
