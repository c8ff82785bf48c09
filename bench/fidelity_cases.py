"""Measure issue 9's cases: bake each fixture with a ``keybake`` executable and
compare OpenUSD's evaluation of the bake with the source's, at 4x the stage rate.

Usage::

    python bench/fidelity_cases.py [KEYBAKE_EXECUTABLE] [--json]

For each case it prints the exit code, the number of warnings, and the worst
rotation (degrees) and translation (scene units) difference between
``GetLocalTransformation`` of the baked prim and of the source prim at 4x the
stage rate inside the bake's range (both evaluated by OpenUSD, so the figure
is what a renderer sees; a bake at the stage rate also shows OpenUSD's own
interpolation between the baked samples).  The ``source`` cases bake at 4x
the stage rate (``--fps 96``), as issue 9's "Done means" asks.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from pxr import Usd, UsdGeom
from scipy.spatial.transform import Rotation

HERE = os.path.dirname(os.path.abspath(__file__))
FID = os.path.join(os.path.dirname(HERE), "fixtures", "usd", "fidelity")

#: (issue case, label, fixture, prim, extra flags)
CASES = [
    ("1", "spline rotateY + translate, default", "spline.usda", "/World/Arm", []),
    ("1", "spline, --method source at 4x", "spline.usda", "/World/Arm", ["--method", "source", "--fps", "96"]),
    ("2", "Step3 spin, default", "spin3.usda", "/Top", []),
    ("2", "Step3 spin, --method source at 4x", "spin3.usda", "/Top", ["--method", "source", "--fps", "96"]),
    ("2", "Step5 four ops, default", "spin5.usda", "/Top", []),
    ("2", "Step5 four ops, --method euler", "spin5.usda", "/Top", ["--method", "euler"]),
    ("2", "Step5 four ops, --method source at 4x", "spin5.usda", "/Top", ["--method", "source", "--fps", "96"]),
    ("4", "mirror, --method euler", "mirror.usda", "/World/Mirror", ["--method", "euler"]),
    ("4", "mirror, --method euler (keys 2..3, same mirror)", "mirror.usda", "/World/Mirror",
     ["--method", "euler", "--start", "2", "--end", "3", "--step", "0.25"]),
    ("5", "value block, default", "block.usda", "/muda", []),
    ("5", "value block, --method source at 4x", "block.usda", "/muda", ["--method", "source", "--fps", "96"]),
    ("6", "no animated prim", "static.usda", None, []),
    ("6", "--select matching nothing", "spin3.usda", None, ["--select", "/Nothing*"]),
    ("7", "end missed by the grid (--step 5), pose at the end", "trs_double.usda", "/World/Box", ["--step", "5"]),
]


def _trs(m):
    a = m[:3, :3]
    u, s, vt = np.linalg.svd(a)
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return m[:3, 3], r


def deviation(src_path, out_path, prim, times):
    s = Usd.Stage.Open(src_path)
    b = Usd.Stage.Open(out_path)
    xs = UsdGeom.Xformable(s.GetPrimAtPath(prim))
    xb = UsdGeom.Xformable(b.GetPrimAtPath(prim))
    rot = pos = 0.0
    for t in times:
        ms = np.array(xs.GetLocalTransformation(Usd.TimeCode(t))).T
        mb = np.array(xb.GetLocalTransformation(Usd.TimeCode(t))).T
        ts, rs = _trs(ms)
        tb, rb = _trs(mb)
        rot = max(rot, float(np.degrees(Rotation.from_matrix(rs.T @ rb).magnitude())))  # precise near 0
        pos = max(pos, float(np.linalg.norm(ts - tb)))
    return rot, pos


def run(exe, case, tmp):
    issue, label, name, prim, flags = case
    src = os.path.join(FID, name)
    out = os.path.join(tmp, f"out_{abs(hash(label))}.usda")
    proc = subprocess.run([exe, "resample", src, "-o", out, "--usd-layout", "flatten", *flags],
                          capture_output=True, text=True)
    warnings = [ln for ln in proc.stderr.splitlines() if "warning" in ln]
    row = {"case": issue, "label": label, "exit": proc.returncode, "warnings": len(warnings),
           "stderr": proc.stderr.strip().splitlines()[:3]}
    if proc.returncode == 0 and prim is not None and os.path.exists(out):
        stage = Usd.Stage.Open(src)
        step = stage.GetTimeCodesPerSecond() / stage.GetFramesPerSecond() / 4
        start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
        times = start + step * np.arange(int(round((end - start) / step)) + 1)
        if issue == "7":
            times = np.array([end])  # the final pose
        baked = Usd.Stage.Open(out)
        if issue != "7":  # case 7 asks for the source's end pose, wherever the bake stops
            times = times[(times >= baked.GetStartTimeCode()) & (times <= baked.GetEndTimeCode())]
        row["bakeEnd"] = baked.GetEndTimeCode()
        row["sourceEnd"] = end
        row["rotDeg"], row["pos"] = deviation(src, out, prim, times)
    return row


def main(argv):
    exe = argv[1] if len(argv) > 1 and not argv[1].startswith("--") else "keybake"
    with tempfile.TemporaryDirectory() as tmp:
        rows = [run(exe, c, tmp) for c in CASES]
    if "--json" in argv:
        print(json.dumps(rows, indent=1))
        return
    for r in rows:
        dev = f"rot {r['rotDeg']:.4g} deg  pos {r['pos']:.4g}" if "rotDeg" in r else ""
        end = f"  end {r['bakeEnd']:g}/{r['sourceEnd']:g}" if "bakeEnd" in r else ""
        print(f"case {r['case']}: {r['label']}: exit {r['exit']}, {r['warnings']} warning(s)  {dev}{end}")
        if r["exit"] != 0:
            print(f"    {r['stderr'][0] if r['stderr'] else ''}")


if __name__ == "__main__":
    main(sys.argv)
