"""Spline methods benchmark: keybake's cubic / squad / screw-spline against
scipy's RotationSpline (+ CubicSpline) evaluated per track on the same data.

Usage::

    python bench/splines.py [--size tiny|small|full] [--repeat N] [--procs N] [--json OUT]

Data (``full``): 300 tracks x 50 uneven keys (random-walk rotations, steps up
to 90 deg; random-walk translations), every track sampled at the same 10,001
times across its key range: 3,000,300 samples per method.  keybake runs the
whole resample maths (``keybake.evaluate``: prepare + evaluate, all tracks at
once); the baselines build one scipy spline per track and evaluate it.
Times are CPU seconds (``time.process_time``: the shared, loaded machine
disturbs them less than wall time).  "warm" is the median of ``--repeat``
interleaved runs in this process; "cold" is the median over ``--procs``
fresh Python processes of the first call of that method (imports done,
nothing of the method evaluated yet).  keybake's ``slerp`` on the same
data is listed as the floor: the part of ``keybake.evaluate`` every method
pays (bracketing, extrapolation, sign continuity, finiteness check).  Targets (issue 11): cubic >= 5x
scipy RotationSpline per track; screw-spline time <= 3x keybake's cubic time.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import keybake  # noqa: E402
from run import rot_err  # noqa: E402

SIZES = {"tiny": (4, 12, 201, 1), "small": (30, 50, 10_001, 3), "full": (300, 50, 10_001, 3)}
METHODS = ("cubic", "squad", "screw-spline")


def make_data(n_tracks, n_keys, n_samples, seed=11):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    tracks = []
    for j in range(n_tracks):
        times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 5.0, n_keys - 1))])
        axes = rng.normal(size=(n_keys - 1, 3))
        axes *= (rng.uniform(0, np.radians(90), n_keys - 1) / np.linalg.norm(axes, axis=1))[:, None]
        rots = [Rotation.random(random_state=int(rng.integers(1 << 30)))]
        for step in Rotation.from_rotvec(axes):
            rots.append(rots[-1] * step)
        q = Rotation.concatenate(rots).as_quat(scalar_first=True)
        tracks.append(keybake.Track(name=f"/T{j}", times=times, rotation=q,
                                    translation=np.cumsum(rng.normal(size=(n_keys, 3)), axis=0),
                                    scale=rng.uniform(0.5, 2.0, (n_keys, 3))))
    end = min(t.times[-1] for t in tracks)
    return tracks, np.linspace(0.0, end, n_samples)


def run_keybake(method, tracks, times):
    t, r, s, _ = keybake.evaluate(tracks, times, method=method)
    return t, r, s


def run_scipy_rotation(tracks, times):
    from scipy.spatial.transform import Rotation, RotationSpline

    return np.stack([RotationSpline(tr.times, Rotation.from_quat(tr.rotation, scalar_first=True))(times)
                     .as_quat(scalar_first=True) for tr in tracks])


def run_scipy_full(tracks, times):
    from scipy.interpolate import CubicSpline
    from scipy.spatial.transform import Rotation, RotationSpline

    out_t, out_r, out_s = [], [], []
    for tr in tracks:
        out_r.append(RotationSpline(tr.times, Rotation.from_quat(tr.rotation, scalar_first=True))(times)
                     .as_quat(scalar_first=True))
        out_t.append(CubicSpline(tr.times, tr.translation, bc_type="not-a-knot")(times))
        out_s.append(CubicSpline(tr.times, tr.scale, bc_type="not-a-knot")(times))
    return np.stack(out_t), np.stack(out_r), np.stack(out_s)


def cold(size, name):
    """CPU seconds of the first call of ``name`` in a fresh process."""
    code = (f"import sys, time; sys.path.insert(0, {HERE!r}); import splines as b; "
            f"tr, ts = b.make_data(*b.SIZES[{size!r}][:3]); t0 = time.process_time(); "
            f"(b.run_scipy_rotation(tr, ts) if {name!r} == 'scipy' else b.run_keybake({name!r}, tr, ts)); "
            f"print(time.process_time() - t0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def interleaved_cpu(fns: dict, repeat: int) -> dict:
    """Each callable ``repeat`` times, interleaved: {name: (median CPU seconds, last result)}."""
    times = {k: [] for k in fns}
    last = {}
    for _ in range(repeat):
        for name, fn in fns.items():
            last.pop(name, None)  # the previous result must not weigh on this run
            gc.collect()
            t0 = time.process_time()
            last[name] = fn()
            times[name].append(time.process_time() - t0)
    return {k: (statistics.median(v), last[k]) for k, v in times.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", choices=SIZES, default="full")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--procs", type=int, default=3, help="fresh processes per method for the cold time")
    args = ap.parse_args(argv)
    n_tracks, n_keys, n_samples, repeat = SIZES[args.size]
    repeat = args.repeat or repeat
    tracks, times = make_data(n_tracks, n_keys, n_samples)
    samples = n_tracks * n_samples
    fns = {m: (lambda m=m: run_keybake(m, tracks, times)) for m in METHODS + ("slerp",)}
    fns["scipy RotationSpline"] = lambda: run_scipy_rotation(tracks, times)
    fns["scipy RotationSpline+CubicSpline"] = lambda: run_scipy_full(tracks, times)
    warm = interleaved_cpu(fns, repeat)
    cold_runs = {m: [] for m in METHODS + ("slerp", "scipy")}
    for _ in range(args.procs):  # interleaved fresh processes
        for m in cold_runs:
            cold_runs[m].append(cold(args.size, m))
    colds = {m: statistics.median(v) for m, v in cold_runs.items()}
    base = warm["scipy RotationSpline"][0]
    print(f"{n_tracks} tracks x {n_keys} uneven keys -> {n_samples} samples each ({samples:,} samples); "
          f"CPU s, warm = median of {repeat}, cold = median of {args.procs} fresh processes; "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'method':34s} {'warm s':>8s} {'samples/s':>12s} {'cold s':>8s} {'vs scipy RS':>12s}")
    rows = {}
    for name, (sec, _) in warm.items():
        c = colds.get(name, colds["scipy"] if name == "scipy RotationSpline" else None)
        rows[name] = dict(warm_s=sec, samples_per_s=samples / sec, cold_s=c, ratio=base / sec)
        print(f"{name:34s} {sec:8.3f} {samples / sec:12.3g} {'' if c is None else f'{c:8.3f}':>8s} "
              f"{base / sec:11.2f}x")
    kt, kr, ks = warm["cubic"][1]
    st, sr, ss = warm["scipy RotationSpline+CubicSpline"][1]
    agree = dict(rotation=rot_err(kr, sr), translation=float(np.abs(kt - st).max()), scale=float(np.abs(ks - ss).max()))
    print(f"cubic vs scipy: rotation 1-|q.q'| {agree['rotation']:.2e}, translation {agree['translation']:.2e}, "
          f"scale {agree['scale']:.2e}")
    cubic_ratio = base / warm["cubic"][0]
    cold_ratio = colds["scipy"] / colds["cubic"]
    screw_ratio = warm["screw-spline"][0] / warm["cubic"][0]
    print(f"target cubic >= 5x scipy RotationSpline: warm {cubic_ratio:.2f}x, cold {cold_ratio:.2f}x "
          f"({'met' if min(cubic_ratio, cold_ratio) >= 5 else 'NOT met'})")
    print(f"target screw-spline <= 3x keybake cubic time: {screw_ratio:.2f}x ({'met' if screw_ratio <= 3 else 'NOT met'})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(size=args.size, rows=rows, agreement=agree, cubic_ratio=cubic_ratio,
                           cubic_cold_ratio=cold_ratio, screw_over_cubic=screw_ratio), f, indent=1)


if __name__ == "__main__":
    main()
