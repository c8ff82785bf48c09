"""Helpers for the glTF tests: the Khronos glTF-Validator, and fixture paths.

The validator is the npm package ``gltf-validator`` run by node.  It is
installed on first use into a per-user cache folder
(``~/.cache/keybake-tests/node_modules``, or ``$KEYBAKE_TEST_CACHE``), so a
fresh CI machine needs only node and npm; where either is missing the tests
that need it are skipped with that reason.  Installing takes about a second
from the npm registry (measured: ``npm install gltf-validator``, 1.1 s wall).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIXTURES = os.path.join(ROOT, "fixtures", "gltf")
VALIDATOR_VERSION = "2.0.0-dev.3.10"
CACHE = os.environ.get("KEYBAKE_TEST_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "keybake-tests")

# Validates every path given on the command line; prints one JSON report per file.
_SCRIPT = r"""
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');
(async () => {
  const out = {};
  for (const file of process.argv.slice(2)) {
    const data = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(data, {
      uri: path.basename(file), maxIssues: 100,
      externalResourceFunction: (uri) => new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)),
                    (err, d) => err ? reject(err.toString()) : resolve(new Uint8Array(d)));
      }),
    });
    out[file] = report.issues;
  }
  process.stdout.write(JSON.stringify(out));
})().catch((e) => { console.error(String(e)); process.exit(3); });
"""


def fx(name: str) -> str:
    return os.path.join(FIXTURES, name)


class Validator:
    """Runs the Khronos glTF-Validator (node) on files."""

    def __init__(self, folder: str):
        self.folder = folder
        self.script = os.path.join(folder, "validate.js")

    def reports(self, *paths) -> dict:
        """``{path: issues}`` with the validator's counts and messages."""
        proc = subprocess.run(["node", self.script, *map(str, paths)], capture_output=True, text=True,
                              cwd=self.folder, timeout=300)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)

    def errors(self, path) -> list:
        """The error messages (severity 0) the validator reports for ``path``."""
        issues = self.reports(path)[str(path)]
        return [f"{m['code']} {m.get('pointer', '')}: {m['message']}" for m in issues["messages"] if m["severity"] == 0]

    def assert_valid(self, *paths) -> None:
        for path, issues in self.reports(*paths).items():
            errors = [f"{m['code']} {m.get('pointer', '')}: {m['message']}" for m in issues["messages"]
                      if m["severity"] == 0]
            assert issues["numErrors"] == 0, f"{path}: glTF-Validator errors:\n" + "\n".join(errors)


def install_validator() -> Validator:
    """The validator, installed into the cache folder when missing (or pytest.skip)."""
    for tool in ("node", "npm"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} is not on PATH: the Khronos glTF-Validator (npm gltf-validator) needs node and npm")
    folder = os.path.join(CACHE, f"gltf-validator-{VALIDATOR_VERSION}")
    package = os.path.join(folder, "node_modules", "gltf-validator", "package.json")
    if not os.path.exists(package):
        os.makedirs(folder, exist_ok=True)
        proc = subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--no-save", "--prefix", folder,
                               f"gltf-validator@{VALIDATOR_VERSION}"], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            pytest.fail(f"npm install gltf-validator@{VALIDATOR_VERSION} failed:\n{proc.stderr[-2000:]}")
    with open(os.path.join(folder, "validate.js"), "w", encoding="utf-8") as f:
        f.write(_SCRIPT)
    return Validator(folder)


@pytest.fixture(scope="session")
def gltf_validator() -> Validator:
    """Session-wide Khronos glTF-Validator (installed with npm on first use)."""
    return install_validator()
