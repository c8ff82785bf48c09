"""keybake beside the glTF tools TDs use: glTF-Transform and gltfpack.

Usage::

    python bench/gltf_anchors.py [--repeat N] [--json OUT] [FILE.gltf|.glb ...]

For each input (default: fixtures/gltf/*.gl*, the Khronos sample there, and a
generated mocap-like rig of 60 joints x 601 LINEAR keys):

* ``keybake resample IN --fps 60 -o OUT.glb`` (the CLI, ``python -m keybake``; default
  method slerp, so STEP and CUBICSPLINE sources are re-interpolated);
* ``keybake-source``: the same bake evaluating the glTF samplers themselves
  (``--method source``), through the library until the CLI offers it;
* ``gltf-transform resample IN OUT.glb`` (npm @gltf-transform/cli: it removes
  redundant keys within its default tolerance; it has no frame rate);
* ``gltfpack -i IN -o OUT.glb -af 60 -kn`` (npm gltfpack; ``-kn`` keeps named
  nodes so tracks can be matched; it also quantises: rotations 12 bits by default).

Each run is a subprocess timed from start to saved file (median of
``--repeat``).  Reported: wall time, output size, and the largest deviation
of the result from the *source's own sampler evaluation* -- both files read
by keybake and evaluated with ``--method source`` semantics (the glTF
samplers) at 240 Hz over the source's key range, per track matched by name:
rotation in degrees, translation and scale in the file's units.

The npm tools are installed on first use into ``~/.cache/keybake-bench``
(``npm install @gltf-transform/cli gltfpack``; about 20 s).
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
CACHE = os.path.join(os.path.expanduser("~"), ".cache", "keybake-bench")
TOOLS = {"gltf-transform": "@gltf-transform/cli@4.5.1", "gltfpack": "gltfpack@0.25.0"}


def tool(name: str) -> str:
    path = os.path.join(CACHE, "node_modules", ".bin", name)
    if not os.path.exists(path):
        if shutil.which("npm") is None:
            sys.exit("npm is not on PATH: the anchors (@gltf-transform/cli, gltfpack) are npm packages")
        os.makedirs(CACHE, exist_ok=True)
        subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--prefix", CACHE, *TOOLS.values()],
                       check=True, capture_output=True)
    return path


def commands(src: str, out: str) -> dict:
    return {
        "keybake": [sys.executable, "-m", "keybake", "resample", src, "--fps", "60", "-o", out],
        "keybake-source": [sys.executable, os.path.abspath(__file__), "--bake-source", src, out],
        "gltf-transform": [tool("gltf-transform"), "resample", src, out],
        "gltfpack": [tool("gltfpack"), "-i", src, "-o", out, "-af", "60", "-kn"],
    }


def make_rig(folder: str, joints: int = 60, seconds: float = 20.0, fps: float = 30.0) -> str:
    """A mocap-like asset: a chain of ``joints`` nodes, LINEAR rotation + translation keys at ``fps``
    (seeded, smooth random motion), written by the fixtures' own glTF builder."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_gltf_fixtures", os.path.join(ROOT, "fixtures", "gltf", "make_fixtures.py"))
    mf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mf)
    mf.OUT = folder
    rng = np.random.default_rng(13)
    a = mf.Asset()
    times = np.arange(int(seconds * fps) + 1) / fps
    parent, channels = None, []
    for j in range(joints):
        node = a.node(f"joint_{j}", root=parent is None, translation=[0, 0.1, 0])
        if parent is not None:
            a.child(parent, node)
        phase, speed = rng.uniform(0, 2 * np.pi, 3), rng.uniform(0.2, 1.5, 3)
        angles = 40 * np.sin(speed * times[:, None] * 2 * np.pi + phase)
        axis = mf.unit(rng.normal(size=3))
        q = mf.axis_angle_xyzw(axis, angles[:, 0])
        channels.append((node, "rotation", "LINEAR", times, a.accessor(q)))
        if j == 0:
            channels.append((node, "translation", "LINEAR", times, a.accessor(np.c_[np.sin(times), 0 * times, times])))
        parent = node
    a.animation("mocap", channels)
    a.write_glb("rig.glb")
    return os.path.join(folder, "rig.glb")


def bake_source(src: str, out: str, fps: float = 60.0) -> None:
    """What ``keybake resample --method source --fps 60`` does, through the library: every track
    sampled at 60 Hz by its glTF samplers (``Track.origin``), written as LINEAR.  (Stand-in until
    the methods registry offers ``source`` on the command line.)"""
    import keybake

    anim = keybake.load(src)
    first, last = anim.key_time_range()
    step = anim.time_codes_per_second / fps
    times = first + step * np.arange(int(np.floor((last - first) / step + 1e-9)) + 1)
    if times[-1] < last:
        times = np.append(times, last)
    tracks = [t.with_keys(times, *t.origin.evaluate(times)) for t in anim.tracks]
    keybake.save(anim.replace(tracks=tracks), out)


def timed(cmd) -> float:
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-1500:]}")
    return elapsed


def deviation(src: str, out: str) -> dict:
    """Largest deviation of ``out`` from ``src``, both evaluated by their glTF samplers at 240 Hz
    (``rot_deg``, ``pos``, ``scale``) and at the 60 Hz frames only (``rot_deg_60``, ``pos_60``)."""
    import keybake
    from keybake.quaternion import quat_angle

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a, b = keybake.load(src), keybake.load(out)
    first, last = a.key_time_range()
    times = np.arange(first, last + 1e-9, a.time_codes_per_second / 240.0)
    other = {t.name: t for t in b.tracks}
    frames = (np.arange(len(times)) % 4) == 0  # 240 Hz from the first key: every 4th is a 60 Hz frame
    rot = pos = scale = rot60 = pos60 = 0.0
    missing = []
    for track in a.tracks:
        if track.name not in other:
            missing.append(track.name)
            continue
        ta, ra, sa = track.origin.evaluate(times)
        tb, rb, sb = other[track.name].origin.evaluate(times)
        angle = np.degrees(quat_angle(ra, rb))
        rot, rot60 = max(rot, float(angle.max())), max(rot60, float(angle[frames].max()))
        pos = max(pos, float(np.abs(ta - tb).max()))
        pos60 = max(pos60, float(np.abs(ta - tb)[frames].max()))
        scale = max(scale, float(np.abs(sa - sb).max()))
    return {"rot_deg": rot, "pos": pos, "scale": scale, "rot_deg_60": rot60, "pos_60": pos60, "missing": missing}


def label(src: str) -> str:
    return "rig.glb (60 joints x 601 keys, generated)" if os.path.basename(src) == "rig.glb" else os.path.relpath(src, ROOT)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("inputs", nargs="*")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", help="write the rows as JSON here")
    parser.add_argument("--bake-source", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.bake_source:
        warnings.simplefilter("ignore")
        return bake_source(*args.bake_source)
    inputs = args.inputs or sorted(glob.glob(os.path.join(ROOT, "fixtures", "gltf", "*.gl*"))
                                   + glob.glob(os.path.join(ROOT, "fixtures", "gltf", "khronos", "*.gl*")))
    rows = []
    with tempfile.TemporaryDirectory(prefix="keybake-anchors-") as tmp:
        if not args.inputs:
            inputs.append(make_rig(tmp))
        for src in inputs:
            for name, cmd in commands(src, "").items():
                out = os.path.join(tmp, f"{name}-{os.path.splitext(os.path.basename(src))[0]}.glb")
                cmd = commands(src, out)[name]
                try:
                    wall = statistics.median(timed(cmd) for _ in range(args.repeat))
                    dev = deviation(src, out)
                except (RuntimeError, Exception) as e:  # a tool refusing a file is a result too
                    rows.append({"file": label(src), "tool": name, "error": str(e).splitlines()[-1][:100]})
                    continue
                rows.append({"file": label(src), "tool": name, "wall_s": wall,
                             "bytes": os.path.getsize(out), **dev})
    print("| file | tool | wall s | output bytes | rot dev deg (240 Hz) | pos dev (240 Hz) | scale dev (240 Hz) "
          "| rot dev deg (60 Hz frames) | pos dev (60 Hz frames) | unmatched tracks |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for r in rows:
        if "error" in r:
            print(f"| {r['file']} | {r['tool']} | failed: {r['error']} | | | | | | | |")
            continue
        print(f"| {r['file']} | {r['tool']} | {r['wall_s']:.3f} | {r['bytes']} | {r['rot_deg']:.3g} | {r['pos']:.3g} "
              f"| {r['scale']:.3g} | {r['rot_deg_60']:.3g} | {r['pos_60']:.3g} | {', '.join(r['missing']) or '-'} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
