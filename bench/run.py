"""keybake benchmark: keybake against what a user would otherwise write.

Usage::

    python bench/run.py [--size tiny|small|full] [--repeat N] [--only CASE,...] [--json OUT]

Every case builds its data deterministically (seeded numpy), runs keybake and
its baseline(s) interleaved in the same run (repeat r: keybake, baseline,
keybake, baseline, …) and reports medians.  "ratio" is baseline time divided
by keybake time (> 1: keybake is faster).  Each case also checks that keybake
and the baseline agree numerically and reports the largest difference.

Cases (sizes for ``--size full``; ``small`` is a < 60 s CI smoke run):

* slerp  — 300 tracks x 50 uneven keys -> 10,001 samples each (3 M samples):
  ``keybake.resample(method="slerp")`` vs scipy ``Slerp`` + ``np.interp`` per track.
* screw  — same data: ``keybake.resample(method="screw")`` vs pytransform3d's
  batch ``dual_quaternions_sclerp`` (after sign alignment).
* usd    — 300 prims x 20 keys (translate + orient, .usdc) baked to 1,000
  frames of .usdc and .usda by the keybake CLI (subprocess, process start to
  saved file) vs a write-only ``Sdf.ChangeBlock`` + ``layer.SetTimeSample``
  script writing the same precomputed samples, and a TD-style script
  (``GetLocalTransformation`` + ``Attribute.Set`` per sample); both also run as
  subprocesses end to end (``bench/usd_baselines.py``).
* json   — writing and reading 3 M baked samples: ``keybake.save`` /
  ``keybake.load`` vs ``json.dump`` / ``json.load`` of the same nested lists.
* memory — peak traced memory (tracemalloc, in a subprocess) of a 10 M-sample
  resample divided by the bytes of its output arrays.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import keybake  # noqa: E402

SIZES = {
    #        slerp/screw tracks, keys, samples; usd prims, keys, frames; json tracks; memory tracks x samples
    "tiny": dict(tracks=4, keys=12, samples=201, prims=4, usd_keys=6, frames=40, json_tracks=4,
                 mem_tracks=10, mem_samples=2_001, repeat=1, td=True),
    "small": dict(tracks=30, keys=50, samples=10_001, prims=30, usd_keys=20, frames=200, json_tracks=30,
                  mem_tracks=100, mem_samples=10_001, repeat=3, td=True),
    "full": dict(tracks=300, keys=50, samples=10_001, prims=300, usd_keys=20, frames=1_000, json_tracks=300,
                 mem_tracks=1_000, mem_samples=10_001, repeat=3, td=True),
}

TARGETS = {
    "slerp vs scipy Slerp loop": 8.0,
    "screw vs pytransform3d sclerp": 3.0,
    "screw time / keybake slerp time": None,  # <= 3 (reported as a time ratio, lower is better)
    "usd .usdc vs Sdf write-only": 1.5,
    "usd .usda vs Sdf write-only": 3.0,
    "usd .usdc vs TD-style": 5.0,
    "usd .usda vs TD-style": 5.0,
    "json write vs json.dump": 5.0,
    "json read vs json.load": 5.0,
}


# ---------------------------------------------------------------------------
# data
# ---------------------------------------------------------------------------

def random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def make_keys(n_tracks, n_keys, t_end, seed=5):
    """Uneven key times on [0, t_end] plus random-walk rotations (steps up to ~150 deg)."""
    rng = np.random.default_rng(seed)
    times = np.empty((n_tracks, n_keys))
    for j in range(n_tracks):
        inner = np.sort(rng.uniform(0.0, t_end, n_keys - 2))
        times[j] = np.concatenate([[0.0], inner, [t_end]])
        # strictly increasing even if two draws collide
        times[j] = np.maximum.accumulate(times[j] + np.arange(n_keys) * 1e-9)
        times[j, -1] = t_end
    rot = np.empty((n_tracks, n_keys, 4))
    rot[:, 0] = random_quats(rng, n_tracks)
    for k in range(1, n_keys):
        axis = rng.normal(size=(n_tracks, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        half = 0.5 * rng.uniform(0.0, np.radians(150.0), n_tracks)
        step = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], axis=1)
        rot[:, k] = keybake.quat_multiply(rot[:, k - 1], step)
    rot *= np.where(rng.uniform(size=(n_tracks, n_keys, 1)) < 0.3, -1.0, 1.0)  # random signs: inputs need not be continuous
    trans = np.cumsum(rng.normal(scale=2.0, size=(n_tracks, n_keys, 3)), axis=1)
    scale = rng.uniform(0.5, 2.0, size=(n_tracks, n_keys, 3))
    return times, trans, rot, scale


def make_animation(times, trans, rot, scale, names=None):
    tracks = [keybake.Track(name=names[j] if names else f"/World/T{j}", times=times[j], translation=trans[j],
                            rotation=rot[j], scale=scale[j]) for j in range(len(times))]
    return keybake.Animation(tracks=tracks, time_codes_per_second=24.0, frames_per_second=24.0)


def stack_result(anim):
    return (np.stack([t.translation for t in anim.tracks]), np.stack([t.rotation for t in anim.tracks]),
            np.stack([t.scale for t in anim.tracks]))


def rot_err(a, b):
    """Largest |1 - |a.b|| -- sign-independent quaternion disagreement."""
    return float(np.max(np.abs(1.0 - np.abs(np.sum(a * b, axis=-1))))) if a.size else 0.0


# ---------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------

def interleaved(fns: dict, repeat: int) -> dict:
    """Run each callable ``repeat`` times, interleaved; return {name: (median seconds, last result)}."""
    times = {k: [] for k in fns}
    last = {}
    for _ in range(repeat):
        for name, fn in fns.items():
            last.pop(name, None)  # the previous result must not weigh on this run (heap size, GC)
            gc.collect()
            t0 = time.perf_counter()
            last[name] = fn()
            times[name].append(time.perf_counter() - t0)
    return {k: (statistics.median(v), last[k]) for k, v in times.items()}


class Table:
    def __init__(self):
        self.rows = []

    def add(self, case, keybake_s, baseline, base_s, target=None, agree=None, note=""):
        ratio = base_s / keybake_s if keybake_s > 0 else float("inf")
        self.rows.append(dict(case=case, keybake=keybake_s, baseline=baseline, baseline_s=base_s, ratio=ratio,
                              target=target, met=None if target is None else ratio >= target, agree=agree, note=note))

    def extra(self, case, value, target_text, met, note=""):
        self.rows.append(dict(case=case, keybake=None, baseline=None, baseline_s=None, ratio=value,
                              target=target_text, met=met, agree=None, note=note))

    def markdown(self) -> str:
        out = ["| case | keybake (s) | baseline | baseline (s) | ratio | target | met | max diff |",
               "| --- | ---: | --- | ---: | ---: | ---: | :---: | ---: |"]
        for r in self.rows:
            k = "" if r["keybake"] is None else f"{r['keybake']:.3f}"
            b = "" if r["baseline_s"] is None else f"{r['baseline_s']:.3f}"
            tgt = "" if r["target"] is None else (r["target"] if isinstance(r["target"], str) else f"≥ {r['target']:g}×")
            met = "" if r["met"] is None else ("yes" if r["met"] else "**no**")
            ag = "" if r["agree"] is None else f"{r['agree']:.1e}"
            ratio = f"{r['ratio']:.2f}×" if isinstance(r["ratio"], float) else str(r["ratio"])
            out.append(f"| {r['case']} | {k} | {r['baseline'] or ''} | {b} | {ratio} | {tgt} | {met} | {ag} |")
            if r["note"]:
                out[-1] += f" {r['note']}"
        return "\n".join(out)


# ---------------------------------------------------------------------------
# slerp and screw
# ---------------------------------------------------------------------------

def scipy_slerp_loop(times, trans, rot, scale, samples):
    """What a user writes with scipy: one Slerp per track plus np.interp per channel."""
    from scipy.spatial.transform import Rotation, Slerp

    n = len(times)
    out_t = np.empty((n, samples.size, 3))
    out_r = np.empty((n, samples.size, 4))
    out_s = np.empty((n, samples.size, 3))
    for j in range(n):
        slerp = Slerp(times[j], Rotation.from_quat(rot[j], scalar_first=True))
        out_r[j] = slerp(samples).as_quat(scalar_first=True)
        for c in range(3):
            out_t[j, :, c] = np.interp(samples, times[j], trans[j, :, c])
            out_s[j, :, c] = np.interp(samples, times[j], scale[j, :, c])
    return out_t, out_r, out_s


def pt3d_sclerp_batch(times, trans, rot, scale, samples):
    """pytransform3d: bracket every sample, one batch ``dual_quaternions_sclerp`` for all tracks."""
    from pytransform3d import trajectories as ptr

    n, k = times.shape
    m = samples.size
    # sign alignment (q and -q are the same rotation, ScLERP must take the short way)
    q = rot.copy()
    for j in range(1, k):
        flip = np.sum(q[:, j] * q[:, j - 1], axis=-1) < 0
        q[flip, j] *= -1.0
    pqs = np.concatenate([trans, q], axis=-1).reshape(-1, 7)  # (x, y, z, qw, qx, qy, qz)
    dqs = ptr.dual_quaternions_from_pqs(pqs).reshape(n, k, 8)
    i0 = np.empty((n, m), np.intp)
    u = np.empty((n, m))
    for j in range(n):
        i0[j] = np.clip(np.searchsorted(times[j], samples, side="right") - 1, 0, k - 2)
        u[j] = (samples - times[j][i0[j]]) / (times[j][i0[j] + 1] - times[j][i0[j]])
    rows = np.arange(n)[:, None]
    out = ptr.dual_quaternions_sclerp(dqs[rows, i0], dqs[rows, i0 + 1], u)
    pq = ptr.pqs_from_dual_quaternions(out.reshape(-1, 8)).reshape(n, m, 7)
    s0, s1 = scale[rows, i0], scale[rows, i0 + 1]
    return pq[..., :3], pq[..., 3:], s0 + u[..., None] * (s1 - s0)


def case_interp(table, size, repeat, results):
    times, trans, rot, scale = make_keys(size["tracks"], size["keys"], 1000.0)
    anim = make_animation(times, trans, rot, scale)
    step = 1000.0 / (size["samples"] - 1)
    samples = keybake.resample(make_animation(times[:1], trans[:1], rot[:1], scale[:1]), step=step).tracks[0].times
    m = size["tracks"] * samples.size
    print(f"slerp/screw: {size['tracks']} tracks x {size['keys']} keys -> {samples.size} samples ({m / 1e6:.2f} M)",
          file=sys.stderr)
    kb = lambda method: (lambda: keybake.resample(anim, step=step, method=method))  # noqa: E731
    res = interleaved({
        "keybake slerp": kb("slerp"),
        "scipy": lambda: scipy_slerp_loop(times, trans, rot, scale, samples),
        "keybake screw": kb("screw"),
        "pytransform3d": lambda: pt3d_sclerp_batch(times, trans, rot, scale, samples),
    }, repeat)
    kt, kr, ks = stack_result(res["keybake slerp"][1])
    st, sr, ss = res["scipy"][1]
    agree = max(float(np.max(np.abs(kt - st))), rot_err(kr, sr), float(np.max(np.abs(ks - ss))))
    table.add("slerp vs scipy Slerp loop", res["keybake slerp"][0], "scipy Slerp + np.interp per track",
              res["scipy"][0], 8.0, agree, f"({m / res['keybake slerp'][0] / 1e6:.1f} M samples/s)")
    kt, kr, ks = stack_result(res["keybake screw"][1])
    pt, pr, ps = res["pytransform3d"][1]
    agree = max(float(np.max(np.abs(kt - pt))), rot_err(kr, pr), float(np.max(np.abs(ks - ps))))
    table.add("screw vs pytransform3d sclerp", res["keybake screw"][0], "pytransform3d dual_quaternions_sclerp (batch)",
              res["pytransform3d"][0], 3.0, agree, f"({m / res['keybake screw'][0] / 1e6:.1f} M samples/s)")
    rel = res["keybake screw"][0] / res["keybake slerp"][0]
    table.extra("screw time / keybake slerp time", rel, "≤ 3×", rel <= 3.0)
    results["baked"] = res["keybake slerp"][1]
    results["interp_agree"] = agree


# ---------------------------------------------------------------------------
# JSON
# ---------------------------------------------------------------------------

def plain_doc(anim):
    return {"format": "keybake", "version": 1, "timeCodesPerSecond": anim.time_codes_per_second,
            "framesPerSecond": anim.frames_per_second, "startTimeCode": anim.start_time_code,
            "endTimeCode": anim.end_time_code,
            "tracks": [{"name": t.name, "times": t.times.tolist(), "translation": t.translation.tolist(),
                        "rotation": t.rotation.tolist(), "scale": t.scale.tolist()} for t in anim.tracks]}


def case_json(table, size, repeat, results, tmp):
    baked = results.get("baked")
    if baked is None or len(baked.tracks) != size["json_tracks"]:
        times, trans, rot, scale = make_keys(size["json_tracks"], size["keys"], 1000.0)
        baked = keybake.resample(make_animation(times, trans, rot, scale), step=1000.0 / (size["samples"] - 1))
    n = sum(t.key_count for t in baked.tracks)
    print(f"json: {n / 1e6:.2f} M samples", file=sys.stderr)
    doc = plain_doc(baked)
    kpath, jpath = os.path.join(tmp, "kb.json"), os.path.join(tmp, "std.json")

    def std_dump():
        with open(jpath, "w") as f:
            json.dump(doc, f)

    def std_load():
        with open(jpath) as f:
            return json.load(f)

    res = interleaved({"keybake": lambda: keybake.save(baked, kpath), "json": std_dump}, repeat)
    table.add("json write vs json.dump", res["keybake"][0], "json.dump of nested lists", res["json"][0], 5.0,
              note=f"({os.path.getsize(kpath) / 2**20:.0f} MiB vs {os.path.getsize(jpath) / 2**20:.0f} MiB)")
    del doc  # ~1.5 GB of lists at full size: neither reader should run beside it
    gc.collect()
    res = interleaved({"keybake": lambda: keybake.load(kpath), "json": std_load}, repeat)
    back, plain = res["keybake"][1], res["json"][1]
    agree = 0.0
    for t, p, orig in zip(back.tracks, plain["tracks"], baked.tracks):
        for ch in ("times", "translation", "rotation", "scale"):
            agree = max(agree, float(np.max(np.abs(getattr(t, ch) - np.asarray(p[ch])))),
                        float(np.max(np.abs(getattr(t, ch) - getattr(orig, ch)))))
    table.add("json read vs json.load", res["keybake"][0], "json.load", res["json"][0], 5.0, agree)


# ---------------------------------------------------------------------------
# USD
# ---------------------------------------------------------------------------

def make_usd_input(path, n_prims, n_keys, frames, seed=7):
    """``n_prims`` Xforms under /World with uneven translate (double3) + orient (quatd) keys."""
    from pxr import Gf, Sdf

    end = float(frames - 1)
    times, trans, rot, _ = make_keys(n_prims, n_keys, end, seed=seed)
    if n_keys >= frames:  # dense: a key on every frame
        times = np.tile(np.arange(n_keys, dtype=float), (n_prims, 1))
    else:
        times = np.round(times, 3)  # keys land between frames
    times[:, -1] = end
    layer = Sdf.Layer.CreateNew(path)
    layer.timeCodesPerSecond = 24.0
    layer.framesPerSecond = 24.0
    layer.startTimeCode = 0.0
    layer.endTimeCode = end
    layer.defaultPrim = "World"
    with Sdf.ChangeBlock():
        world = Sdf.PrimSpec(layer, "World", Sdf.SpecifierDef, "Xform")
        for j in range(n_prims):
            prim = Sdf.PrimSpec(world, f"P{j}", Sdf.SpecifierDef, "Xform")
            ta = Sdf.AttributeSpec(prim, "xformOp:translate", Sdf.ValueTypeNames.Double3)
            oa = Sdf.AttributeSpec(prim, "xformOp:orient", Sdf.ValueTypeNames.Quatd)
            order = Sdf.AttributeSpec(prim, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, variability=Sdf.VariabilityUniform)
            order.default = ["xformOp:translate", "xformOp:orient"]
            for t, v, q in zip(times[j].tolist(), trans[j].tolist(), rot[j].tolist()):
                layer.SetTimeSample(ta.path, t, Gf.Vec3d(*v))
                layer.SetTimeSample(oa.path, t, Gf.Quatd(*q))
    layer.Save()


def keybake_cmd():
    exe = os.path.join(os.path.dirname(sys.executable), "keybake")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "keybake"]


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")


def read_usd_samples(path, paths, frames):
    """(translation, rotation wxyz, scale) of the baked ops of ``paths`` at each frame, via OpenUSD."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(path)
    out_t, out_r = [], []
    for p in paths:
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(p))
        m = np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(t))) for t in range(frames)])
        out_t.append(m[:, 3, :3])
        out_r.append(m[:, :3, :3])
    return np.array(out_t), np.array(out_r)


def case_usd(table, size, repeat, results, tmp):
    src = os.path.join(tmp, "shot.usdc")
    make_usd_input(src, size["prims"], size["usd_keys"], size["frames"])
    anim = keybake.load(src)
    baked = keybake.resample(anim)
    assert all(t.key_count == size["frames"] for t in baked.tracks)
    npz = os.path.join(tmp, "samples.npz")
    np.savez(npz, paths=np.array([t.name for t in baked.tracks]), times=baked.tracks[0].times,
             translation=np.stack([t.translation for t in baked.tracks]),
             rotation=np.stack([t.rotation for t in baked.tracks]), scale=np.stack([t.scale for t in baked.tracks]))
    print(f"usd: {size['prims']} prims x {size['usd_keys']} keys -> {size['frames']} frames "
          f"({size['prims'] * size['frames'] / 1e3:.0f} k samples x 3 ops)", file=sys.stderr)
    script = os.path.join(HERE, "usd_baselines.py")
    py = sys.executable
    check_paths = [t.name for t in baked.tracks[:: max(1, len(baked.tracks) // 5)]]
    for ext in (".usdc", ".usda"):
        outs = {k: os.path.join(tmp, f"{k}{ext}") for k in ("keybake", "sdf", "td")}
        fns = {
            "keybake": lambda o=outs["keybake"]: run(keybake_cmd() + ["resample", src, "-o", o, "-q"]),
            "sdf": lambda o=outs["sdf"]: run([py, script, "write-only", npz, src, o]),
        }
        if size["td"]:
            fns["td"] = lambda o=outs["td"]: run([py, script, "td-style", npz, src, o])
        res = interleaved(fns, repeat if ext == ".usdc" else max(1, repeat))
        # agreement: the three outputs, evaluated by OpenUSD, must show the same motion
        ref_t, ref_r = read_usd_samples(outs["keybake"], check_paths, size["frames"])
        agree = {}
        for k in fns:
            t, r = read_usd_samples(outs[k], check_paths, size["frames"])
            agree[k] = max(float(np.max(np.abs(t - ref_t))), float(np.max(np.abs(r - ref_r))))
        sizes = {k: os.path.getsize(v) / 2**20 for k, v in outs.items() if os.path.exists(v)}
        table.add(f"usd {ext} vs Sdf write-only", res["keybake"][0], "Sdf.ChangeBlock + layer.SetTimeSample + Save",
                  res["sdf"][0], 1.5 if ext == ".usdc" else 3.0, agree["sdf"],
                  f"({sizes['keybake']:.1f} MiB vs {sizes['sdf']:.1f} MiB)")
        if "td" in res:
            table.add(f"usd {ext} vs TD-style", res["keybake"][0], "GetLocalTransformation + Attribute.Set per sample",
                      res["td"][0], 5.0, agree["td"])


# ---------------------------------------------------------------------------
# memory
# ---------------------------------------------------------------------------

MEMORY_CHILD = r"""
import json, resource, sys, tracemalloc
import numpy as np
sys.path.insert(0, {here!r})
import keybake
from run import make_keys, make_animation
n, m = {tracks}, {samples}
times, trans, rot, scale = make_keys(n, 20, 1000.0)
anim = make_animation(times, trans, rot, scale)
del times, trans, rot, scale
step = 1000.0 / (m - 1)
tracemalloc.start()
base = tracemalloc.get_traced_memory()[0]
out = keybake.resample(anim, step=step, method={method!r})
cur, peak = tracemalloc.get_traced_memory()
arrays = {{}}
for t in out.tracks:
    for a in (t.times, t.translation, t.rotation, t.scale):
        b = a
        while b.base is not None and isinstance(b.base, np.ndarray):
            b = b.base
        arrays[id(b)] = b.nbytes
# VmHWM, not ru_maxrss: Linux carries ru_maxrss over exec from the (large) parent
hwm = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmHWM"))
print(json.dumps(dict(samples=n * m, peak=peak - base, retained=cur - base, output=sum(arrays.values()), maxrss=hwm)))
"""


def case_memory(table, size, results):
    out = {}
    for method in ("slerp", "screw"):
        code = MEMORY_CHILD.format(here=HERE, tracks=size["mem_tracks"], samples=size["mem_samples"], method=method)
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if p.returncode:
            raise RuntimeError(p.stderr)
        r = json.loads(p.stdout.strip().splitlines()[-1])
        ratio = r["peak"] / r["output"]
        out[method] = r
        table.extra(f"memory {method}: peak / output ({r['samples'] / 1e6:.1f} M samples)", ratio, "≤ 3×",
                    ratio <= 3.0, f"(peak {r['peak'] / 2**20:.0f} MiB, output {r['output'] / 2**20:.0f} MiB, "
                                  f"peak RSS of the process {r['maxrss'] / 2**20:.0f} MiB)")
    results["memory"] = out


# ---------------------------------------------------------------------------

def machine() -> str:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import scipy
    from pxr import Usd

    return (f"{os.cpu_count()} cores ({cpu}); Python {platform.python_version()}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}, usd-core {'.'.join(map(str, Usd.GetVersion()))}, "
            f"keybake {keybake.__version__}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", choices=sorted(SIZES), default="full")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--only", default="interp,json,usd,memory", help="comma-separated cases: interp,json,usd,memory")
    ap.add_argument("--json", default=None, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    size = SIZES[args.size]
    repeat = args.repeat or size["repeat"]
    only = set(args.only.split(","))
    table, results = Table(), {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="keybake-bench-") as tmp:
        if "interp" in only:
            case_interp(table, size, repeat, results)
        if "json" in only:
            case_json(table, size, repeat, results, tmp)
        if "usd" in only:
            case_usd(table, size, repeat, results, tmp)
        if "memory" in only:
            case_memory(table, size, results)
    print(f"keybake bench --size {args.size}, medians of {repeat} interleaved runs; ratio = baseline / keybake")
    print(machine())
    print()
    print(table.markdown())
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(size=args.size, repeat=repeat, machine=machine(), rows=table.rows), f, indent=1, default=float)
    return table, results


if __name__ == "__main__":
    main()
