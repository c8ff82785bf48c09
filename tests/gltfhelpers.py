"""Helpers for the glTF tests: the Khronos glTF-Validator, an independent glTF parser and
the specification's sampler formulas, and fixture paths.

Nothing here imports keybake: the raw parser (:func:`load_raw`,
:func:`accessor`) reads the container with ``json``/``struct`` and the
sampler oracle (:func:`spec_sample`) is the glTF 2.0 specification's
Appendix C written out per sample, so the reader's vectorised evaluation is
checked against code it shares nothing with.

The validator is the npm package ``gltf-validator`` run by node.  It is
installed on first use into a per-user cache folder
(``~/.cache/keybake-tests/node_modules``, or ``$KEYBAKE_TEST_CACHE``), so a
fresh CI machine needs only node and npm; where either is missing the tests
that need it are skipped with that reason.  Installing takes about a second
from the npm registry (measured: ``npm install gltf-validator``, 0.8-1.1 s
wall); one node process then serves the whole session.
"""
from __future__ import annotations

import base64
import json
import math
import os
import shutil
import struct
import subprocess
import urllib.parse

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIXTURES = os.path.join(ROOT, "fixtures", "gltf")
VALIDATOR_VERSION = "2.0.0-dev.3.10"
CACHE = os.environ.get("KEYBAKE_TEST_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "keybake-tests")

# A long-lived validator process: reads one JSON list of paths per line on stdin and
# answers one JSON line {path: issues} per request (node starts once per session).
_SCRIPT = r"""
const fs = require('fs');
const path = require('path');
const readline = require('readline');
const validator = require('gltf-validator');
async function validate(file) {
  const data = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file), maxIssues: 100,
    externalResourceFunction: (uri) => new Promise((resolve, reject) => {
      fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)),
                  (err, d) => err ? reject(err.toString()) : resolve(new Uint8Array(d)));
    }),
  });
  return report.issues;
}
const lines = readline.createInterface({input: process.stdin});
let queue = Promise.resolve();
lines.on('line', (line) => {
  queue = queue.then(async () => {
    const out = {};
    try {
      for (const file of JSON.parse(line)) out[file] = await validate(file);
    } catch (e) {
      out.error = String(e);
    }
    process.stdout.write(JSON.stringify(out) + '\n');
  });
});
"""


def fx(name: str) -> str:
    return os.path.join(FIXTURES, name)


class Validator:
    """The Khronos glTF-Validator in one node process, fed file paths."""

    def __init__(self, folder: str):
        self.folder = folder
        self.script = os.path.join(folder, "validate.js")
        self._proc = None

    def _process(self):
        if self._proc is None or self._proc.poll() is not None:
            self._proc = subprocess.Popen(["node", self.script], cwd=self.folder, stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, text=True)
        return self._proc

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.stdin.close()
            self._proc.wait(timeout=30)

    def reports(self, *paths) -> dict:
        """``{path: issues}`` with the validator's counts and messages."""
        proc = self._process()
        proc.stdin.write(json.dumps([str(p) for p in paths]) + "\n")
        proc.stdin.flush()
        line = proc.stdout.readline()
        assert line, "the glTF-Validator process ended without answering"
        out = json.loads(line)
        assert "error" not in out, out.get("error")
        return out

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
def gltf_validator():
    """Session-wide Khronos glTF-Validator (installed with npm on first use; one node process)."""
    validator = install_validator()
    yield validator
    validator.close()


# -- an independent glTF parser ----------------------------------------------

_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def load_raw(path):
    """``(document dict, [buffer bytes])`` of a .gltf or .glb, parsed by hand."""
    with open(path, "rb") as f:
        data = f.read()
    bin_chunk = None
    if data[:4] == b"glTF":
        _magic, _version, total = struct.unpack_from("<4sII", data, 0)
        offset, chunks = 12, {}
        while offset < total:
            length, kind = struct.unpack_from("<I4s", data, offset)
            chunks[kind] = data[offset + 8: offset + 8 + length]
            offset += 8 + length
        doc = json.loads(chunks[b"JSON"])
        bin_chunk = chunks.get(b"BIN\0")
    else:
        doc = json.loads(data)
    buffers = []
    for buf in doc.get("buffers", []):
        uri = buf.get("uri")
        if uri is None:
            buffers.append(bin_chunk)
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(os.path.join(os.path.dirname(path), urllib.parse.unquote(uri)), "rb") as f:
                buffers.append(f.read())
    return doc, buffers


def accessor_bytes(doc, buffers, index) -> bytes:
    """The exact bytes a (non-sparse) accessor's bufferView range holds."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    start = view.get("byteOffset", 0)
    return buffers[view["buffer"]][start:start + view["byteLength"]]


def accessor(doc, buffers, index) -> np.ndarray:
    """Accessor ``index`` as float64 (count, width): strides, normalisation (spec §3.11), sparse."""
    acc = doc["accessors"][index]
    dtype = np.dtype(_DTYPES[acc["componentType"]])
    width, count = _WIDTH[acc["type"]], acc["count"]
    out = np.zeros((count, width))
    if "bufferView" in acc:
        view = doc["bufferViews"][acc["bufferView"]]
        data = buffers[view["buffer"]]
        stride = view.get("byteStride", dtype.itemsize * width)
        base = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        for i in range(count):
            row = np.frombuffer(data, dtype, width, base + i * stride)
            out[i] = row
    if "sparse" in acc:
        sp = acc["sparse"]
        iv, vv = doc["bufferViews"][sp["indices"]["bufferView"]], doc["bufferViews"][sp["values"]["bufferView"]]
        idx = np.frombuffer(buffers[iv["buffer"]], _DTYPES[sp["indices"]["componentType"]], sp["count"],
                            iv.get("byteOffset", 0) + sp["indices"].get("byteOffset", 0))
        vals = np.frombuffer(buffers[vv["buffer"]], dtype, sp["count"] * width,
                             vv.get("byteOffset", 0) + sp["values"].get("byteOffset", 0)).reshape(-1, width)
        out[idx.astype(int)] = vals
    if acc.get("normalized"):
        bits = dtype.itemsize * 8
        out = np.maximum(out / (2 ** (bits - 1) - 1), -1.0) if dtype.kind == "i" else out / (2 ** bits - 1)
    return out


# -- the specification's sampler formulas, one sample at a time ---------------

def _spec_slerp(a, b, t):
    """glTF 2.0 Appendix C slerp (quaternions x, y, z, w)."""
    d = float(np.dot(a, b))
    s = 1.0 if d >= 0 else -1.0
    angle = math.acos(min(abs(d), 1.0))
    if angle < 1e-9:
        v = (1 - t) * a + s * t * b
    else:
        v = math.sin(angle * (1 - t)) / math.sin(angle) * a + s * math.sin(angle * t) / math.sin(angle) * b
    return v / np.linalg.norm(v)


def spec_sample(interpolation, inputs, outputs, t, rotation=False):
    """The value of a glTF sampler at ``t`` seconds (values clamped outside the keys)."""
    n = len(inputs)
    if interpolation == "CUBICSPLINE":
        a, v, b = outputs[0::3], outputs[1::3], outputs[2::3]
    else:
        v = outputs
    if t <= inputs[0] or n == 1:
        return v[0] / (np.linalg.norm(v[0]) if rotation else 1.0)
    if t >= inputs[-1]:
        return v[-1] / (np.linalg.norm(v[-1]) if rotation else 1.0)
    k = max(i for i in range(n - 1) if inputs[i] <= t)
    td = inputs[k + 1] - inputs[k]
    u = (t - inputs[k]) / td
    if interpolation == "STEP":
        return v[k] / (np.linalg.norm(v[k]) if rotation else 1.0)
    if interpolation == "LINEAR":
        if rotation:
            return _spec_slerp(v[k] / np.linalg.norm(v[k]), v[k + 1] / np.linalg.norm(v[k + 1]), u)
        return (1 - u) * v[k] + u * v[k + 1]
    p = ((2 * u**3 - 3 * u**2 + 1) * v[k] + (u**3 - 2 * u**2 + u) * td * b[k]
         + (-2 * u**3 + 3 * u**2) * v[k + 1] + (u**3 - u**2) * td * a[k + 1])
    return p / np.linalg.norm(p) if rotation else p


def channel_curves(path):
    """``{(node index, path): (interpolation, inputs, outputs)}`` for every channel of every animation."""
    doc, buffers = load_raw(path)
    curves = {}
    for anim in doc.get("animations", []):
        for ch in anim["channels"]:
            sampler = anim["samplers"][ch["sampler"]]
            curves[(ch["target"].get("node"), ch["target"]["path"])] = (
                sampler.get("interpolation", "LINEAR"), accessor(doc, buffers, sampler["input"])[:, 0],
                accessor(doc, buffers, sampler["output"]))
    return curves


def same_rotation(a, b) -> np.ndarray:
    """Distance between quaternion rows up to sign (q and -q are one rotation)."""
    return np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
