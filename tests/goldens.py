"""Building every golden file: the one place ``python -m pytest --update-golden`` calls.

Two families of golden files exist, each case self-describing:

* ``fixtures/golden/<case>/``: ``case.json`` (``description``, ``args`` after
  ``keybake``, optional ``stdin``), ``input.json`` and ``expected.json`` (the
  CLI's standard output);
* ``fixtures/usd/golden/cases.json`` (``{case: {"input", "args",
  "description"}}``) and ``<case>.usda``, baked with
  ``keybake resample fixtures/usd/<input> -o <case>.usda <args>``
  (``--usd-layout delta``, so no machine path is written).

:func:`regenerate` writes all of them into any folders (the committed ones
for ``--update-golden``, temporary ones for the reproducibility test).  A new
family registers a builder in :data:`BUILDERS`.

Bytes are deterministic: every writer spells numbers as the shortest
round-trip decimal and writes tracks, prims and attributes in a fixed order.
The *values* are computed by numpy, whose float64 ``sin``/``cos``/… may differ
in the last bit between CPU feature levels (AVX-512 code paths) and numpy
builds, so ``fixtures/golden/platform.json`` records where the committed
files were generated (:func:`platform_fingerprint`); the byte comparison is
strict there and reported as a skip elsewhere when only last-digit
differences remain.
"""
from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys

from click.testing import CliRunner

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JSON_GOLDEN = os.path.join(REPO, "fixtures", "golden")
USD_FIXTURES = os.path.join(REPO, "fixtures", "usd")
USD_GOLDEN = os.path.join(USD_FIXTURES, "golden")
PLATFORM_FILE = os.path.join(JSON_GOLDEN, "platform.json")


# --------------------------------------------------------------------------
# JSON CLI cases
# --------------------------------------------------------------------------

def json_cases() -> list:
    """Names of the folders under fixtures/golden/ that hold a case.json."""
    return sorted(d for d in os.listdir(JSON_GOLDEN) if os.path.isfile(os.path.join(JSON_GOLDEN, d, "case.json")))


def json_case(name: str) -> dict:
    with open(os.path.join(JSON_GOLDEN, name, "case.json"), encoding="utf-8") as f:
        return json.load(f)


def _keybake_exe() -> str:
    exe = os.path.join(os.path.dirname(sys.executable), "keybake")
    return exe if os.path.exists(exe) else shutil.which("keybake")


def run_json_case(name: str) -> bytes:
    """Run one case's CLI args in its folder; return the standard output bytes."""
    case = json_case(name)
    folder = os.path.join(JSON_GOLDEN, name)
    if case.get("stdin"):
        # stdin/stdout through a real process of the installed console script
        with open(os.path.join(folder, case["stdin"]), "rb") as f:
            stdin = f.read()
        proc = subprocess.run([_keybake_exe(), *case["args"]], input=stdin, cwd=folder, capture_output=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr.decode()
        return proc.stdout
    from keybake.cli.main import cli

    cwd = os.getcwd()
    os.chdir(folder)
    try:
        result = CliRunner().invoke(cli, case["args"], catch_exceptions=False)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.output
    return result.stdout_bytes


def build_json(root: str) -> list:
    """Write ``<root>/<case>/expected.json`` for every JSON case; return the paths written."""
    written = []
    for name in json_cases():
        os.makedirs(os.path.join(root, name), exist_ok=True)
        path = os.path.join(root, name, "expected.json")
        with open(path, "wb") as f:
            f.write(run_json_case(name))
        written.append(path)
    return written


# --------------------------------------------------------------------------
# USD bakes
# --------------------------------------------------------------------------

def usd_cases() -> dict:
    with open(os.path.join(USD_GOLDEN, "cases.json"), encoding="utf-8") as f:
        return json.load(f)


def bake_usd_case(case: str, out: str) -> None:
    """``keybake resample fixtures/usd/<input> -o OUT <args>`` of one case, in-process."""
    from keybake.cli.main import cli

    spec = usd_cases()[case]
    args = ["resample", os.path.join(USD_FIXTURES, spec["input"]), "-o", str(out), *spec["args"]]
    result = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert result.exit_code == 0, f"keybake {' '.join(args)}: {result.output}"


def build_usd(root: str) -> list:
    """Write ``<root>/<case>.usda`` for every USD case; return the paths written."""
    os.makedirs(root, exist_ok=True)
    written = []
    for case in sorted(usd_cases()):
        path = os.path.join(root, f"{case}.usda")
        bake_usd_case(case, path)
        written.append(path)
    return written


# --------------------------------------------------------------------------
# all of them
# --------------------------------------------------------------------------

#: family -> (builder(root) -> paths written, committed root).  Extend for a new golden family.
BUILDERS = {
    "json": (build_json, JSON_GOLDEN),
    "usd": (build_usd, USD_GOLDEN),
}


def platform_fingerprint() -> dict:
    """What the last bits of the golden values depend on besides keybake's code."""
    import numpy as np

    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
        simd = sorted(f for f in __cpu_dispatch__ if __cpu_features__.get(f))
    except ImportError:  # pragma: no cover - other numpy layouts
        simd = ["unknown"]
    from pxr import Usd

    return {"machine": platform.machine(), "system": platform.system(), "numpy": np.__version__,
            "numpy_simd": simd, "usd": ".".join(map(str, Usd.GetVersion()))}


def write_platform(path: str = PLATFORM_FILE) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(json.dumps(platform_fingerprint(), indent=2, sort_keys=True) + "\n")


def recorded_platform() -> dict:
    try:
        with open(PLATFORM_FILE, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        return {}


def platform_differences() -> list:
    """``["numpy: recorded 2.4.6, here 2.3.0", …]``; empty on the platform that made the goldens."""
    rec, here = recorded_platform(), platform_fingerprint()
    return [f"{k}: recorded {rec.get(k)!r}, here {here[k]!r}" for k in sorted(here) if rec.get(k) != here[k]]


def regenerate(roots: dict | None = None) -> list:
    """Build every golden family into ``roots`` ({family: folder}; default: the committed folders).

    Writing the committed folders also records :func:`platform_fingerprint`.
    """
    written = []
    for family, (build, committed) in BUILDERS.items():
        written += build((roots or {}).get(family, committed))
    if roots is None:
        write_platform()
        written.append(PLATFORM_FILE)
    return written


if __name__ == "__main__":  # python tests/goldens.py OUTDIR: build into OUTDIR/json and OUTDIR/usd
    out = sys.argv[1]
    for p in regenerate({f: os.path.join(out, f) for f in BUILDERS}):
        print(os.path.relpath(p, out))
