"""End-to-end benchmarks: the keybake CLI against the script a user would otherwise write.

Usage::

    python bench/e2e.py [--size tiny|small|full] [--repeat N] [--only json,usd] [--json OUT]

Every contender is a **subprocess**, timed from process start to saved file
(wall clock, and CPU time user + system of the child from ``os.wait4``),
together with the child's peak RSS (``ru_maxrss``) and the size of what it
wrote.  Contenders run interleaved (repeat r: A, B, C, A, B, C, …) and the
table shows medians.  Ratios are baseline / keybake (> 1: keybake faster);
"met" is judged on the CPU-time ratio, which a loaded machine disturbs less
than wall time (both are shown).

Cases (``--size full``):

* json — 300 tracks x 50 uneven keys -> 10,001 samples each:
  ``keybake resample in.json -o out.json --step 0.1`` vs
  ``bench/json_baseline.py`` (json.load, scipy ``Slerp`` + ``np.interp`` per
  track, json.dump).
* usd sparse — 300 prims, translate (double3) + orient (quatd) at 20 uneven
  keys each, baked to 1,000 frames at the stage rate; usd dense — the same
  prims keyed on every one of the 1,000 frames.  For each of ``.usdc`` and
  ``.usda``: ``keybake resample`` (and with ``--sparse``) vs
  ``bench/usd_baselines.py write-only`` (values already in hand: Sdf.ChangeBlock
  + SetTimeSample + Save) and ``td-style`` (GetLocalTransformation +
  Attribute.Set per sample).
* floor — for each keybake USD output, OpenUSD's own unavoidable cost of
  producing that file: a process that imports ``pxr.Sdf``, imports the
  layer's ``.usda`` text (``Sdf.Layer.ImportFromString``) and ``Export``\\ s it
  in the output's format.  "x floor" is keybake's time over it.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import keybake  # noqa: E402
from run import keybake_cmd, machine, make_animation, make_keys, make_usd_input, read_usd_samples, rot_err  # noqa: E402

SIZES = {
    "tiny": dict(json_tracks=4, json_keys=12, json_samples=201, prims=4, usd_keys=6, frames=40, repeat=1),
    "small": dict(json_tracks=30, json_keys=50, json_samples=10_001, prims=30, usd_keys=20, frames=200, repeat=3),
    "full": dict(json_tracks=300, json_keys=50, json_samples=10_001, prims=300, usd_keys=20, frames=1_000, repeat=3),
}

FLOOR_CHILD = r"""
import sys, time
c0, t0 = time.process_time(), time.perf_counter()
from pxr import Sdf
src, dst = sys.argv[1], sys.argv[2]
text = open(src).read()
c1, t1 = time.process_time(), time.perf_counter()
layer = Sdf.Layer.CreateAnonymous(".usda")
layer.ImportFromString(text)
c2, t2 = time.process_time(), time.perf_counter()
layer.Export(dst)
c3, t3 = time.process_time(), time.perf_counter()
print(f"{t2 - t1} {t3 - t2} {c2 - c1} {c3 - c2}")
"""


# Linux keeps the parent's peak RSS across fork + exec in the child's ru_maxrss, and this
# process is large (numpy, pxr, the workload): children are started by a small launcher
# process that times them (wall from its own spawn to reap) and reports their rusage.
LAUNCHER = r"""
import json, os, subprocess, sys, time
t0 = time.perf_counter()
p = subprocess.Popen(sys.argv[2:])
_, status, ru = os.wait4(p.pid, 0)
wall = time.perf_counter() - t0
with open(sys.argv[1], "w") as f:
    json.dump(dict(wall=wall, cpu=ru.ru_utime + ru.ru_stime, rss=ru.ru_maxrss * 1024,
                   code=os.waitstatus_to_exitcode(status)), f)
"""


def _child(cmd) -> dict:
    """Run ``cmd``: wall seconds, CPU seconds (user + sys) and peak RSS (bytes) of that child alone, its stdout."""
    with tempfile.TemporaryDirectory() as d:
        stats, so, se = (os.path.join(d, n) for n in ("stats.json", "out", "err"))
        with open(so, "w") as fo, open(se, "w") as fe:
            subprocess.run([sys.executable, "-S", "-c", LAUNCHER, stats] + list(cmd), stdout=fo, stderr=fe, check=False)
        with open(stats) as f:
            r = json.load(f)
        with open(so) as fo, open(se) as fe:
            r["out"], err = fo.read(), fe.read()
    if r["code"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r['code']}):\n{err[-2000:]}")
    return r


def interleaved(cmds: dict, repeat: int) -> dict:
    """{name: dict(wall, cpu medians, rss max, runs, out of the last run)} of interleaved child runs."""
    runs = {k: [] for k in cmds}
    for _ in range(repeat):
        for name, cmd in cmds.items():
            runs[name].append(_child(cmd))
    return {k: dict(wall=statistics.median(r["wall"] for r in v), cpu=statistics.median(r["cpu"] for r in v),
                    rss=max(r["rss"] for r in v), walls=[r["wall"] for r in v], out=v[-1]["out"])
            for k, v in runs.items()}


class Table:
    HEAD = ("| case | keybake wall / CPU (s) | baseline | baseline wall / CPU (s) | ratio CPU (wall) | target | met "
            "| floor wall / CPU (s) | keybake × floor CPU (wall) | peak RSS keybake / baseline (MiB) "
            "| output keybake / baseline (MiB) | max diff |")

    def __init__(self):
        self.rows = []

    def add(self, case, kb, baseline, base, target, agree, sizes, floor=None):
        ratio_cpu, ratio_wall = base["cpu"] / kb["cpu"], base["wall"] / kb["wall"]
        self.rows.append(dict(case=case, kb_wall=kb["wall"], kb_cpu=kb["cpu"], baseline=baseline,
                              base_wall=base["wall"], base_cpu=base["cpu"], ratio_cpu=ratio_cpu,
                              ratio_wall=ratio_wall, target=target,
                              met=None if target is None else ratio_cpu >= target,
                              floor_wall=floor and floor["wall"], floor_cpu=floor and floor["cpu"],
                              kb_rss=kb["rss"], base_rss=base["rss"], kb_size=sizes[0], base_size=sizes[1],
                              agree=agree))

    def markdown(self) -> str:
        out = [self.HEAD, "| --- | ---: | --- | ---: | ---: | ---: | :---: | ---: | ---: | ---: | ---: | ---: |"]
        mib = 2 ** 20
        for r in self.rows:
            tgt = "" if r["target"] is None else f"≥ {r['target']:g}×"
            met = "" if r["met"] is None else ("yes" if r["met"] else "**no**")
            if r["floor_cpu"]:
                floor = f"{r['floor_wall']:.2f} / {r['floor_cpu']:.2f}"
                times_floor = f"{r['kb_cpu'] / r['floor_cpu']:.2f}× ({r['kb_wall'] / r['floor_wall']:.2f}×)"
            else:
                floor = times_floor = ""
            out.append(
                f"| {r['case']} | {r['kb_wall']:.2f} / {r['kb_cpu']:.2f} | {r['baseline']} | "
                f"{r['base_wall']:.2f} / {r['base_cpu']:.2f} | {r['ratio_cpu']:.2f}× ({r['ratio_wall']:.2f}×) | "
                f"{tgt} | {met} | {floor} | {times_floor} | {r['kb_rss'] / mib:.0f} / {r['base_rss'] / mib:.0f} | "
                f"{r['kb_size'] / mib:.1f} / {r['base_size'] / mib:.1f} | "
                f"{'' if r['agree'] is None else format(r['agree'], '.1e')} |")
        return "\n".join(out)


# ---------------------------------------------------------------------------

def case_json(table, size, repeat, tmp):
    n, k, m = size["json_tracks"], size["json_keys"], size["json_samples"]
    times, trans, rot, scale = make_keys(n, k, 1000.0)
    src = os.path.join(tmp, "keys.json")
    keybake.save(make_animation(times, trans, rot, scale), src)
    step = 1000.0 / (m - 1)
    kb_out, base_out = os.path.join(tmp, "kb.json"), os.path.join(tmp, "base.json")
    print(f"json: {n} tracks x {k} keys -> {m} samples ({n * m / 1e6:.2f} M)", file=sys.stderr)
    res = interleaved({
        "keybake": keybake_cmd() + ["resample", src, "-o", kb_out, "--step", repr(step), "-q"],
        "script": [sys.executable, os.path.join(HERE, "json_baseline.py"), src, base_out, repr(step)],
    }, repeat)
    a, b = keybake.load(kb_out), keybake.load(base_out)
    agree = 0.0
    for x, y in zip(a.tracks, b.tracks, strict=True):
        agree = max(agree, float(np.max(np.abs(x.times - y.times))), float(np.max(np.abs(x.translation - y.translation))),
                    rot_err(x.rotation, y.rotation), float(np.max(np.abs(x.scale - y.scale))))
    table.add(f"json → json CLI, {n} tracks × {m:,} samples", res["keybake"], "json + scipy Slerp per track script",
              res["script"], 5.0, agree, (os.path.getsize(kb_out), os.path.getsize(base_out)))


def _floor_cmd(text_path, out_path):
    return [sys.executable, "-c", FLOOR_CHILD, text_path, out_path]


def case_usd(table, size, repeat, tmp, workload):
    prims, frames = size["prims"], size["frames"]
    keys = size["usd_keys"] if workload == "sparse" else frames
    d = os.path.join(tmp, workload)
    os.makedirs(d)
    src = os.path.join(d, "shot.usdc")
    make_usd_input(src, prims, keys, frames)
    baked = keybake.resample(keybake.load(src))
    assert all(t.key_count == frames for t in baked.tracks)
    npz = os.path.join(d, "samples.npz")
    np.savez(npz, paths=np.array([t.name for t in baked.tracks]), times=baked.tracks[0].times,
             translation=np.stack([t.translation for t in baked.tracks]),
             rotation=np.stack([t.rotation for t in baked.tracks]), scale=np.stack([t.scale for t in baked.tracks]))
    print(f"usd {workload}: {prims} prims x {keys} keys -> {frames} frames", file=sys.stderr)
    script, py, kb = os.path.join(HERE, "usd_baselines.py"), sys.executable, keybake_cmd()
    out = lambda name, ext: os.path.join(d, name + ext)  # noqa: E731
    cmds = {}
    for ext in (".usdc", ".usda"):
        cmds["kb" + ext] = kb + ["resample", src, "-o", out("kb", ext), "-q"]
        cmds["kb-sparse" + ext] = kb + ["resample", src, "-o", out("kb-sparse", ext), "-q", "--sparse"]
        cmds["sdf" + ext] = [py, script, "write-only", npz, src, out("sdf", ext)]
        cmds["td" + ext] = [py, script, "td-style", npz, src, out("td", ext)]
    # the floor's inputs: the text of each keybake output (its .usda twin is the same layer)
    for name in ("kb", "kb-sparse"):
        _child(kb + ["resample", src, "-o", out(name + "-text", ".usda"), "-q"] + (["--sparse"] if "sparse" in name else []))
        for ext in (".usdc", ".usda"):
            cmds[f"floor-{name}{ext}"] = _floor_cmd(out(name + "-text", ".usda"), out(f"floor-{name}", ext))
    res = interleaved(cmds, repeat)
    check = [t.name for t in baked.tracks[:: max(1, len(baked.tracks) // 5)]]
    ref_t, ref_r = read_usd_samples(out("kb", ".usdc"), check, frames)

    def agree(path):
        t, r = read_usd_samples(path, check, frames)
        return max(float(np.max(np.abs(t - ref_t))), float(np.max(np.abs(r - ref_r))))

    for ext in (".usdc", ".usda"):
        for name, label in (("kb", "keybake"), ("kb-sparse", "keybake --sparse")):
            kb_res, floor = res[name + ext], res[f"floor-{name}{ext}"]
            for base, base_label, target in (
                    ("sdf", "write-only Sdf script (ChangeBlock + SetTimeSample + Save)", 1.5 if ext == ".usdc" else 3.0),
                    ("td", "TD-style script (GetLocalTransformation + Attribute.Set)", 5.0)):
                table.add(f"usd {workload} {ext}: {label}", kb_res, base_label, res[base + ext], target,
                          agree(out(base, ext)) if name == "kb" else agree(out(name, ext)),
                          (os.path.getsize(out(name, ext)), os.path.getsize(out(base, ext))), floor)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", choices=sorted(SIZES), default="full")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--only", default="json,usd", help="comma-separated: json,usd,usd-sparse,usd-dense")
    ap.add_argument("--json", default=None, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    size = SIZES[args.size]
    repeat = args.repeat or size["repeat"]
    only = set(args.only.split(","))
    table = Table()
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="keybake-e2e-") as tmp:
        if "json" in only:
            case_json(table, size, repeat, tmp)
        for workload in ("sparse", "dense"):
            if "usd" in only or f"usd-{workload}" in only:
                case_usd(table, size, repeat, tmp, workload)
    load1 = os.getloadavg()
    print(f"keybake e2e --size {args.size}: medians of {repeat} interleaved runs, each a subprocess "
          f"(process start to saved file); ratio = baseline / keybake, judged on CPU time")
    print(machine())
    print(f"load average (1 min) at start / end: {load0[0]:.1f} / {load1[0]:.1f}")
    print()
    print(table.markdown())
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(size=args.size, repeat=repeat, machine=machine(), load=[load0, load1], rows=table.rows),
                      f, indent=1, default=float)
    return table


if __name__ == "__main__":
    main()
