"""Shared helpers for the error catalogue, atomic-write and fuzz tests.

* :data:`GOOD` — a small valid keybake JSON document (a fresh copy each call
  of :func:`good`), and :func:`doc_bytes` to serialise mutations of it.
* :func:`run_cli` — run ``keybake`` in-process (``keybake.cli.main.main``,
  which does its own error mapping and ``sys.exit``) with stdout and stderr
  captured separately; :func:`run_subprocess` runs the real console script.
* :func:`assert_one_error` — exit 2, exactly one ``keybake: error:`` line on
  stderr holding the expected pieces, no traceback.
* :func:`snapshot` / :func:`assert_untouched` — a pre-existing output file is
  byte-for-byte unchanged and no temporary file is left beside it;
  :func:`folder_state` — every file of a folder, to compare before and after.
"""
from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from dataclasses import dataclass

from click.testing import CliRunner

GOOD = {
    "format": "keybake",
    "version": 1,
    "timeCodesPerSecond": 24,
    "framesPerSecond": 24,
    "startTimeCode": 0,
    "endTimeCode": 24,
    "tracks": [
        {
            "name": "/World/Arm",
            "times": [0, 12, 24],
            "translation": [[0, 0, 0], [1, 0, 0], [2, 0, 0]],
            "rotation": [[1, 0, 0, 0], [0.7071067811865476, 0, 0.7071067811865476, 0], [0, 0, 1, 0]],
            "scale": [[1, 1, 1], [1, 1, 1], [1, 1, 1]],
        }
    ],
}

#: What a pre-existing output holds before a run that must fail.
PRECIOUS = b'{"precious": "this output existed before the failed run"}\n'
TMP_MARK = ".keybake-tmp"


def good() -> dict:
    return copy.deepcopy(GOOD)


def doc_bytes(doc) -> bytes:
    return json.dumps(doc, indent=1).encode()


@dataclass
class Result:
    code: int
    stdout: bytes
    stderr: str


def run_cli(args, *, input: bytes | None = None, cwd: str | None = None) -> Result:
    """``keybake ARGS`` in-process, through the console entry point."""
    from keybake.cli.main import main

    runner = CliRunner()
    old = os.getcwd()
    if cwd:
        os.chdir(cwd)
    try:
        with runner.isolation(input=input) as (out, err, _mixed):
            try:
                main([str(a) for a in args])
                code = 0
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
            stdout, stderr = out.getvalue(), err.getvalue()
    finally:
        os.chdir(old)
    return Result(code, stdout, stderr.decode("utf-8", "backslashreplace"))


def keybake_command() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "keybake")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "keybake"]


def run_subprocess(args, *, input: bytes | None = None, cwd: str | None = None, timeout: float = 60) -> Result:
    """The real ``keybake`` console script (exact stderr and exit status)."""
    p = subprocess.run(keybake_command() + [str(a) for a in args], input=input, cwd=cwd,
                       capture_output=True, timeout=timeout)
    return Result(p.returncode, p.stdout, p.stderr.decode("utf-8", "backslashreplace"))


def error_line(result: Result) -> str:
    """The single error line (asserting there is exactly one line)."""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"expected exactly one stderr line, got {len(lines)}:\n{result.stderr}"
    return lines[0]


def assert_one_error(result: Result, *pieces: str, code: int = 2, internal_ok: bool = False) -> str:
    """Exit ``code``, one ``keybake: error:`` line containing every piece.

    A line reporting an internal error (a bug caught by the last-resort
    handler) fails unless ``internal_ok``.
    """
    assert "Traceback" not in result.stderr, result.stderr
    assert result.code == code, f"exit {result.code}, expected {code}; stderr:\n{result.stderr}"
    line = error_line(result)
    assert line.startswith("keybake: error: "), line
    assert internal_ok or "internal error" not in line, line
    for piece in pieces:
        assert piece in line, f"{piece!r} not in {line!r}"
    return line


def snapshot(folder, name: str = "out.json", data: bytes = PRECIOUS) -> str:
    """Create a pre-existing output file; return its path."""
    path = os.path.join(str(folder), name)
    with open(path, "wb") as f:
        f.write(data)
    return path


def temp_leftovers(folder) -> list[str]:
    return sorted(n for n in os.listdir(str(folder)) if TMP_MARK in n)


def assert_untouched(path: str, data: bytes = PRECIOUS) -> None:
    with open(path, "rb") as f:
        assert f.read() == data, f"{path} was modified by a failed run"
    assert temp_leftovers(os.path.dirname(path)) == []


def folder_state(folder) -> dict:
    """name -> bytes of every regular file in ``folder`` (a symlink by its target's bytes)."""
    out = {}
    for name in sorted(os.listdir(str(folder))):
        path = os.path.join(str(folder), name)
        if os.path.isfile(path):
            with open(path, "rb") as f:
                out[name] = f.read()
    return out
