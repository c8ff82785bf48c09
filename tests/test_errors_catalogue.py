"""The catalogue of hostile inputs (issue 4, SPEC §8).

Every case runs ``keybake`` (in-process through the console entry point, and
for a representative subset as a real subprocess) and asserts: exit status 2,
exactly one ``keybake: error: FILE: WHERE: WHAT`` line on stderr with a useful
WHERE and WHAT, no traceback, and a pre-existing output file left
byte-for-byte untouched with no temporary file beside it.

Root caveat: the suite may run as root, where ``chmod 000`` blocks neither
reading nor writing.  The chmod cases are then skipped, and the same error
paths are exercised another way that also works for root: reading
``/proc/self/mem`` (EIO on read) and writing into ``/proc`` (no file can be
created there).
"""
from __future__ import annotations

import json
import os
import stat
import time

import pytest

try:
    from errorcases import (PRECIOUS, assert_one_error, assert_untouched, doc_bytes, good, run_cli,
                            run_subprocess, snapshot, temp_leftovers)
except ImportError:  # pragma: no cover - tests/ as a package
    from .errorcases import (PRECIOUS, assert_one_error, assert_untouched, doc_bytes, good, run_cli,
                             run_subprocess, snapshot, temp_leftovers)

IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _write(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else doc_bytes(data))
    return name


def _mutated(fn):
    """A case whose input is GOOD changed by ``fn(doc)``."""
    def make(tmp_path):
        doc = good()
        fn(doc)
        return _write(tmp_path, "in.json", doc)
    return make


def _text(data: bytes):
    def make(tmp_path):
        return _write(tmp_path, "in.json", data)
    return make


def _track(doc):
    return doc["tracks"][0]


def _set(d, **kw):
    d.update(kw)


def _replace_rotation_with(form, value):
    def fn(doc):
        t = _track(doc)
        del t["rotation"]
        t[form] = value
    return fn


_GOOD_TEXT = json.dumps(good(), separators=(",", ":"))
_Q1 = "0.7071067811865476,0,0.7071067811865476,0"


def _token(tok):
    return _GOOD_TEXT.replace(_Q1, f"{tok},0,0.7071067811865476,0", 1).encode()


ZERO_SCALE_MATRICES = [
    [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    [[0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]],
    [[1, 0, 0, 2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
]


def _matrix_case(doc):
    t = _track(doc)
    for k in ("rotation", "translation", "scale"):
        del t[k]
    t["matrix"] = ZERO_SCALE_MATRICES


# id -> (make input (returns the INPUT argument), extra args, expected pieces of the line)
# Pieces name FILE, WHERE and WHAT; "in.json" is the input written in tmp_path.
JSON_CASES = {
    "missing-file": (lambda p: "nope.json", [], ["keybake: error: nope.json: ", "no such file"]),
    "input-is-a-directory": (lambda p: (p / "dir.json").mkdir() or "dir.json", [],
                             ["dir.json: ", "is a directory, expected a file"]),
    "unsupported-extension": (lambda p: _write(p, "in.txt", good()), [],
                              ["in.txt: ", "unsupported extension '.txt'", "--input-format"]),
    "syntax-error": (_text(b'{"format": "keybake",\n "version": 1,\n "tracks": [}\n'), [],
                     ["in.json: 3:13: ", "invalid JSON"]),
    "empty-file": (_text(b""), [], ["in.json: 1:1: ", "expected a JSON document, got an empty file"]),
    "truncated-json": (_text(doc_bytes(good())[:150]), [], ["in.json: ", "invalid JSON"]),
    "top-level-array": (_text(b"[1, 2, 3]"), [], ["in.json: /: ", "expected a JSON object at the top level, got list"]),
    "wrong-format": (_mutated(lambda d: _set(d, format="gltf")), [], ["in.json: /format: ", 'expected "keybake", got "gltf"']),
    "wrong-version": (_mutated(lambda d: _set(d, version=2)), [], ["in.json: /version: ", "expected 1, got 2"]),
    "missing-tracks": (_mutated(lambda d: d.pop("tracks")), [], ["in.json: /: ", "'tracks' is required"]),
    "unknown-field": (_mutated(lambda d: _track(d).update(rotate=[[1, 0, 0, 0]])), [],
                      ["in.json: /tracks/0: ", "unexpected field(s)", "rotate"]),
    "rows-not-len-times": (_mutated(lambda d: _track(d)["translation"].pop()), [],
                           ["in.json: /tracks/0/translation: ", "expected 3 rows (one per key time) or 1, got 2"]),
    "times-decreasing": (_mutated(lambda d: _track(d).update(times=[0, 12, 6])), [],
                         ["in.json: /tracks/0/times/2: ", "expected strictly increasing times, got 6 after 12"]),
    "times-duplicated": (_mutated(lambda d: _track(d).update(times=[0, 12, 12])), [],
                         ["in.json: /tracks/0/times/2: ", "expected strictly increasing times, got 12 after 12"]),
    "string-for-number": (_mutated(lambda d: _track(d)["rotation"][1].__setitem__(1, "0.5")), [],
                          ["in.json: /tracks/0/rotation/1/1: ", 'expected number, got "0.5"']),
    "string-time": (_mutated(lambda d: _track(d)["times"].__setitem__(1, "12")), [],
                    ["in.json: /tracks/0/times/1: ", 'expected number, got "12"']),
    "nan-token": (_text(_token("NaN")), [], ["in.json: 1:", "expected a finite number, got NaN (JSON has no NaN or Infinity)"]),
    "infinity-token": (_text(_token("Infinity")), [], ["in.json: 1:", "expected a finite number, got Infinity"]),
    "minus-infinity-token": (_text(_token("-Infinity")), [], ["in.json: 1:", "expected a finite number, got -Infinity"]),
    "1e999": (_text(_token("1e999")), [], ["in.json: 1:", "expected a finite number, got 1e999 (too large for a double)"]),
    "nan-string": (_mutated(lambda d: _track(d)["rotation"][1].__setitem__(0, "NaN")), [],
                   ["in.json: /tracks/0/rotation/1/0: ", 'expected number, got "NaN"']),
    "zero-quaternion": (_mutated(lambda d: _track(d)["rotation"].__setitem__(1, [0, 0, 0, 0])), [],
                        ["in.json: /tracks/0/rotation/1: ", "expected a non-zero quaternion, got length 0"]),
    "3-component-quaternion": (_mutated(lambda d: _track(d)["rotation"].__setitem__(1, [0, 1, 0])), [],
                               ["in.json: /tracks/0/rotation/1: ", "expected at least 4 items, got 3"]),
    "unknown-euler-order": (_mutated(_replace_rotation_with("euler", {"order": "XYX", "degrees": [[0, 0, 0]]})), [],
                            ["in.json: /tracks/0/euler/order: ", "expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX, got \"XYX\""]),
    "two-rotation-forms": (_mutated(lambda d: _track(d).update(axisAngle=[[0, 0, 1, 90]])), [],
                           ["in.json: /tracks/0: ", "expected at most one rotation form, got rotation and axisAngle"]),
    "zero-axis": (_mutated(_replace_rotation_with("axisAngle", [[0, 0, 0, 90]])), [],
                  ["in.json: /tracks/0/axisAngle/0: ", "expected a non-zero axis"]),
    "singular-matrix": (_mutated(_matrix_case), [],
                        ["in.json: /tracks/0/matrix/1: ", "singular 3x3 part (zero scale), expected an invertible one"]),
    "zero-scale": (_mutated(lambda d: _track(d)["scale"].__setitem__(2, [1, 0, 1])), [],
                   ["in.json: /tracks/0/scale/2: ", "expected a non-zero scale, got [1.0, 0.0, 1.0]"]),
    "duplicate-track-names": (_mutated(lambda d: d["tracks"].append(good()["tracks"][0])), [],
                              ["in.json: /tracks/1/name: ", "duplicate track '/World/Arm'", "expected unique names"]),
    "tcps-zero": (_mutated(lambda d: _set(d, timeCodesPerSecond=0)), [],
                  ["in.json: /timeCodesPerSecond: ", "expected a value above 0, got 0"]),
    "tcps-negative": (_mutated(lambda d: _set(d, timeCodesPerSecond=-24)), [],
                      ["in.json: /timeCodesPerSecond: ", "expected a value above 0, got -24"]),
    "empty-times": (_mutated(lambda d: _track(d).update(times=[], translation=[[0, 0, 0]], rotation=[[1, 0, 0, 0]], scale=[[1, 1, 1]])), [],
                    ["in.json: /tracks/0/times: ", "expected at least 1 items, got 0"]),
    "deep-nesting": (_text(b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", "times": [0], "translation": '
                           + b"[" * 1000 + b"]" * 1000 + b"}]}"), [],
                     ["in.json: /tracks/0/translation/0/0/0/0/0/0/0/0/0/0/0/0/0/0: ",
                      "expected at most 16 levels of nesting, got more"]),
    "times-equal-after-rounding": (_text(b'{"format": "keybake", "version": 1, "tracks": [{"name": "/a", '
                                         b'"times": [18446744073709551615, 18446744073709551616]}]}'), [],
                                   ["in.json: /tracks/0/times/1: ",
                                    "got 1.8446744073709552e+19 after 1.8446744073709552e+19"]),
}

_ok = lambda p: _write(p, "in.json", good())  # noqa: E731

OPTION_CASES = {
    "fps-zero": (_ok, ["--fps", "0"], ["keybake: error: --fps: expected a positive number, got 0"]),
    "fps-negative": (_ok, ["--fps", "-24"], ["keybake: error: --fps: expected a positive number, got -24"]),
    "fps-nan": (_ok, ["--fps", "nan"], ["keybake: error: --fps: expected a positive number, got nan"]),
    "fps-not-a-number": (_ok, ["--fps", "abc"], ["keybake: error: --fps: expected a number, got 'abc'"]),
    "fps-step-overflows": (_ok, ["--fps", "1e-320"], ["keybake: error: --fps: expected a frame rate giving a finite step"]),
    "start-overflows": (_ok, ["--start", "1e999"], ["keybake: error: --start: expected a finite number, got inf"]),
    "step-zero": (_ok, ["--step", "0"], ["keybake: error: --step: expected a positive number, got 0"]),
    "fps-with-step": (_ok, ["--fps", "30", "--step", "1"],
                      ["keybake: error: --step: expected at most one of --fps and --step, got both"]),
    "times-with-fps": (_ok, ["--times", "1,2", "--fps", "30"], ["keybake: error: --times: expected only one of"]),
    "end-before-start": (_ok, ["--start", "10", "--end", "5"],
                         ["keybake: error: --end: expected an end >= the start (10), got 5"]),
    "end-infinite": (_ok, ["--end", "inf"], ["keybake: error: --end: expected a finite number, got inf"]),
    "unknown-method": (_ok, ["--method", "bezier"],
                       ["keybake: error: --method: expected one of slerp, nlerp, screw, dlb, euler, step, cubic, squad, screw-spline, source, got 'bezier'"]),
    "unknown-extrapolate": (_ok, ["--extrapolate", "mirror"],
                            ["keybake: error: --extrapolate: expected one of hold, loop, pingpong, got 'mirror'"]),
    "times-not-increasing": (_ok, ["--times", "1,3,2"],
                             ["keybake: error: --times: expected strictly increasing times, got 2 after 3"]),
    "times-duplicated": (_ok, ["--times", "1,1"], ["keybake: error: --times: expected strictly increasing times, got 1 after 1"]),
    "times-not-numbers": (_ok, ["--times", "1,x"], ["keybake: error: --times: expected comma-separated numbers, got '1,x'"]),
    "times-outside-range": (_ok, ["--times", "100,200"],
                            ["keybake: error: --times: expected at least one sample time inside [0, 24], got none"]),
    "max-samples-exceeded": (_ok, ["--end", "1e15"],
                             ["keybake: error: --max-samples: 1000000000000001 samples x 1 tracks",
                              "exceeds the limit of 50000000", "raise the limit with --max-samples"]),
    "max-samples-infinite-count": (_ok, ["--end", "1e300", "--step", "1e-300"],
                                   ["keybake: error: --max-samples: more than 1e308 samples", "exceeds the limit of 50000000"]),
    "max-samples-low-limit": (_ok, ["--fps", "240", "--max-samples", "100"],
                              ["keybake: error: --max-samples: 241 samples x 1 tracks = 241 samples",
                               "exceeds the limit of 100"]),
    "max-samples-zero": (_ok, ["--max-samples", "0"], ["keybake: error: --max-samples: expected a positive whole number, got 0"]),
    "unknown-option": (_ok, ["--fsp", "30"], ["keybake: error: resample: No such option", "--fsp"]),
}


def _run_case(tmp_path, make, extra, pieces, *, runner=run_cli):
    out = snapshot(tmp_path)
    src = make(tmp_path)
    result = runner(["resample", src, "-o", "out.json", *extra], cwd=str(tmp_path))
    line = assert_one_error(result, *pieces)
    assert result.stdout == b""
    assert_untouched(out)
    return line


@pytest.mark.parametrize("case", list(JSON_CASES))
def test_bad_json_input(tmp_path, case):
    _run_case(tmp_path, *JSON_CASES[case])


@pytest.mark.parametrize("case", list(OPTION_CASES))
def test_bad_option(tmp_path, case):
    _run_case(tmp_path, *OPTION_CASES[case])


# The real console script: exact stderr bytes and exit status, for a subset.
SUBPROCESS_CASES = ["missing-file", "syntax-error", "nan-token", "zero-quaternion", "singular-matrix"]
SUBPROCESS_OPTIONS = ["fps-zero", "unknown-method", "max-samples-exceeded"]


@pytest.mark.parametrize("case", SUBPROCESS_CASES + SUBPROCESS_OPTIONS)
def test_subprocess_gives_the_same_line(tmp_path, case):
    make, extra, pieces = {**JSON_CASES, **OPTION_CASES}[case]
    line = _run_case(tmp_path, make, extra, pieces, runner=run_subprocess)
    (tmp_path / "out.json").unlink()
    assert _run_case(tmp_path, make, extra, pieces) == line  # in-process gives the same line


def test_max_samples_is_refused_before_allocating(tmp_path):
    """1e15 samples would need ~80 PB: the refusal must be immediate."""
    out = snapshot(tmp_path)
    _write(tmp_path, "in.json", good())
    t0 = time.perf_counter()
    result = run_subprocess(["resample", "in.json", "-o", "out.json", "--end", "1e15", "--fps", "1000"], cwd=str(tmp_path))
    elapsed = time.perf_counter() - t0
    line = assert_one_error(result, "--max-samples", "PiB of output arrays", "exceeds the limit of 50000000")
    assert "4166666666666666" in line, line  # (1e15 - 0) / (24 / 1000) + 1 samples, named in the line
    assert elapsed < 30  # it is the start-up time; allocation would be killed or take forever
    assert_untouched(out)


def test_max_samples_counts_tracks(tmp_path):
    doc = good()
    doc["tracks"] += [dict(good()["tracks"][0], name=f"/World/T{i}") for i in range(9)]
    _write(tmp_path, "in.json", doc)
    out = snapshot(tmp_path)
    result = run_cli(["resample", "in.json", "-o", "out.json", "--max-samples", "200"], cwd=str(tmp_path))
    assert_one_error(result, "--max-samples: 25 samples x 10 tracks = 250 samples", "exceeds the limit of 200")
    assert_untouched(out)
    ok = run_cli(["resample", "in.json", "-o", "out.json", "--max-samples", "250"], cwd=str(tmp_path))
    assert ok.code == 0, ok.stderr


def test_sample_guard_library_level():
    """keybake.resample refuses before allocating, with the count and the parameter."""
    import keybake
    from keybake.formats.json_format import loads_json

    anim = loads_json(doc_bytes(good()))
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.resample(anim, end=1e18)
    assert e.value.param == "max_samples" and e.value.location() == "max_samples"
    assert "1e+18 samples" in e.value.what and "--max-samples" in e.value.what


# -- files and folders ---------------------------------------------------------

def test_stdin_syntax_error_names_stdin(tmp_path):
    out = snapshot(tmp_path)
    result = run_cli(["resample", "-", "-o", "out.json"], input=b'{"format": ', cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: -: 1:", "invalid JSON")
    assert_untouched(out)


def test_output_folder_missing(tmp_path):
    _write(tmp_path, "in.json", good())
    result = run_cli(["resample", "in.json", "-o", "no/such/folder/out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: no/such/folder/out.json: output folder does not exist")
    assert temp_leftovers(tmp_path) == []


def test_output_is_a_directory(tmp_path):
    _write(tmp_path, "in.json", good())
    (tmp_path / "out.json").mkdir()
    result = run_cli(["resample", "in.json", "-o", "out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: out.json: is a directory, expected a file path")


def test_unsupported_output_extension(tmp_path):
    _write(tmp_path, "in.json", good())
    out = snapshot(tmp_path, "out.txt")
    result = run_cli(["resample", "in.json", "-o", "out.txt"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: out.txt: unsupported extension '.txt'", "--output-format")
    assert_untouched(out)


def test_output_folder_where_no_file_can_be_created(tmp_path):
    """Works as root too: nothing can be created in /proc."""
    _write(tmp_path, "in.json", good())
    result = run_cli(["resample", "in.json", "-o", "/proc/keybake-out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: /proc/keybake-out.json: ")


@pytest.mark.skipif(IS_ROOT, reason="root ignores chmod; see test_output_folder_where_no_file_can_be_created")
def test_output_folder_not_writable(tmp_path):
    _write(tmp_path, "in.json", good())
    ro = tmp_path / "ro"
    ro.mkdir()
    out = snapshot(ro)
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        result = run_cli(["resample", "in.json", "-o", "ro/out.json"], cwd=str(tmp_path))
        assert_one_error(result, "keybake: error: ro/out.json: permission denied")
        assert_untouched(out)
    finally:
        ro.chmod(0o755)


@pytest.mark.skipif(IS_ROOT, reason="root ignores chmod; see test_unreadable_file_read_error")
def test_unreadable_file(tmp_path):
    _write(tmp_path, "in.json", good())
    (tmp_path / "in.json").chmod(0)
    out = snapshot(tmp_path)
    try:
        result = run_cli(["resample", "in.json", "-o", "out.json"], cwd=str(tmp_path))
        assert_one_error(result, "keybake: error: in.json: permission denied")
        assert_untouched(out)
    finally:
        (tmp_path / "in.json").chmod(0o644)


@pytest.mark.skipif(not os.path.exists("/proc/self/mem"), reason="needs /proc/self/mem")
def test_unreadable_file_read_error(tmp_path):
    """A file that opens but cannot be read (EIO), which blocks root too."""
    out = snapshot(tmp_path)
    result = run_cli(["resample", "/proc/self/mem", "--input-format", "json", "-o", "out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: /proc/self/mem: cannot read: ")
    assert_untouched(out)


def test_disk_full_on_write(tmp_path):
    """/dev/full takes no byte: ENOSPC becomes one line."""
    _write(tmp_path, "in.json", good())
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    result = run_cli(["resample", "in.json", "-o", "/dev/full", "--output-format", "json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: /dev/full: cannot write: No space left on device (disk full)")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # a device is written in place, never replaced


def test_other_commands_report_the_same_way(tmp_path):
    _write(tmp_path, "in.json", good())
    _write(tmp_path, "bad.json", b"[]")
    cwd = str(tmp_path)
    assert_one_error(run_cli(["inspect", "nope.json"], cwd=cwd), "keybake: error: nope.json: no such file")
    assert_one_error(run_cli(["diff", "in.json", "bad.json"], cwd=cwd), "keybake: error: bad.json: /: expected a JSON object")
    out = snapshot(tmp_path)
    assert_one_error(run_cli(["convert", "bad.json", "-o", "out.json"], cwd=cwd), "bad.json: /: ")
    assert_untouched(out)


# -- warnings, not errors --------------------------------------------------------

def _non_unit(tmp_path):
    doc = good()
    _track(doc)["rotation"][1] = [0.8, 0, 0.8, 0]
    return _write(tmp_path, "in.json", doc)


def test_non_unit_quaternion_is_normalised_with_a_warning(tmp_path):
    _non_unit(tmp_path)
    result = run_cli(["resample", "in.json", "-o", "out.json"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("keybake: warning: in.json: /tracks/0/rotation/1: "), lines
    assert "non-unit quaternion (length 1.13137085) normalised" in lines[0]
    out = json.loads((tmp_path / "out.json").read_bytes())
    import numpy as np
    q = np.array(out["tracks"][0]["rotation"])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_quiet_silences_the_warning(tmp_path):
    _non_unit(tmp_path)
    result = run_cli(["resample", "in.json", "-o", "out.json", "-q"], cwd=str(tmp_path))
    assert result.code == 0 and result.stderr == ""


def test_strict_refuses_a_non_unit_quaternion(tmp_path):
    _non_unit(tmp_path)
    out = snapshot(tmp_path)
    result = run_cli(["resample", "in.json", "-o", "out.json", "--strict"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: in.json: /tracks/0/rotation/1: non-unit quaternion",
                     "--strict makes warnings errors")
    assert_untouched(out)
    result = run_cli(["resample", "in.json", "-o", "new.json", "--strict"], cwd=str(tmp_path))
    assert result.code == 2 and not (tmp_path / "new.json").exists()


def test_debug_shows_the_traceback(tmp_path):
    result = run_subprocess(["resample", "nope.json", "-o", "out.json", "--debug"], cwd=str(tmp_path))
    assert result.code != 0 and "Traceback" in result.stderr and "KeybakeError" in result.stderr


# -- usage ------------------------------------------------------------------------

@pytest.mark.parametrize("args, pieces", [
    (["resample"], ["keybake: error: resample: Missing argument 'INPUT...'"]),
    (["inspect"], ["keybake: error: inspect: Missing argument 'INPUT'"]),
    (["resample", "in.json"], ["keybake: error: resample: missing -o/--output"]),
    (["frobnicate"], ["keybake: error: No such command 'frobnicate'"]),
    (["resample", "in.json", "-o", "out.json", "--fps"], ["keybake: error: ", "'--fps' requires an argument"]),
], ids=["no-input", "inspect-no-input", "no-output", "unknown-command", "option-without-value"])
def test_usage_errors(tmp_path, args, pieces):
    _write(tmp_path, "in.json", good())
    out = snapshot(tmp_path)
    assert_one_error(run_cli(args, cwd=str(tmp_path)), *pieces)
    assert_untouched(out)


def test_bare_keybake_shows_help_and_exits_2():
    result = run_cli([])
    assert result.code == 2 and result.stderr.startswith("Usage: keybake") and "Traceback" not in result.stderr


# Root ignores permission bits, so the permission checks are also exercised by
# making os.access answer as it would for an ordinary user.

def _deny(monkeypatch, denied_path, denied_mode):
    real = os.access

    def access(path, mode, *a, **kw):
        if os.path.abspath(path) == os.path.abspath(denied_path) and mode & denied_mode:
            return False
        return real(path, mode, *a, **kw)

    monkeypatch.setattr(os, "access", access)


def test_unreadable_file_as_seen_by_a_user(tmp_path, monkeypatch):
    _write(tmp_path, "in.json", good())
    out = snapshot(tmp_path)
    _deny(monkeypatch, tmp_path / "in.json", os.R_OK)
    result = run_cli(["resample", "in.json", "-o", "out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: in.json: permission denied: the file is not readable")
    assert_untouched(out)


def test_unwritable_folder_as_seen_by_a_user(tmp_path, monkeypatch):
    _write(tmp_path, "in.json", good())
    (tmp_path / "ro").mkdir()
    out = snapshot(tmp_path / "ro")
    _deny(monkeypatch, tmp_path / "ro", os.W_OK)
    result = run_cli(["resample", "in.json", "-o", "ro/out.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: ro/out.json: permission denied: the output folder is not writable")
    assert_untouched(out)
