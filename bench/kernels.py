"""Cold and warm kernels: slerp and screw on their first call in a fresh process, and warm.

Usage::

    python bench/kernels.py [--tracks 300] [--keys 50] [--samples 10001] [--repeat 5] [--procs 3]

A CLI run calls the kernel once, in a fresh process: its first call pays for
lazy imports, fresh (never touched) output pages and one-off tables.  Each
contender runs in ``--procs`` fresh processes (interleaved: keybake slerp,
scipy, keybake screw, ...); in each, the first call is timed, then
``--repeat`` warm calls.  Times are CPU seconds (``time.process_time``, the
loaded machine disturbs it less than wall time; wall is printed too) and
minor page faults (``ru_minflt``) of the call.  The data are those of
``bench/run.py``'s slerp case (300 tracks x 50 uneven keys -> 10,001 samples).

* keybake slerp / screw: ``keybake.resample(anim, step=..., method=...)``.
* scipy: ``Slerp`` + ``np.interp`` per track (``bench/run.py``'s loop),
  scipy imported before timing (a script imports it at the top).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {here!r})
import numpy as np
import keybake
from run import make_keys, make_animation, scipy_slerp_loop
import scipy.spatial.transform  # noqa: F401  (a script imports it at the top)
times, trans, rot, scale = make_keys({tracks}, {keys}, 1000.0)
anim = make_animation(times, trans, rot, scale)
step = 1000.0 / ({samples} - 1)
samples = keybake.resample(make_animation(times[:1], trans[:1], rot[:1], scale[:1]), step=step).tracks[0].times
what = {what!r}
if what == "scipy":
    fn = lambda: scipy_slerp_loop(times, trans, rot, scale, samples)
else:
    fn = lambda: keybake.resample(anim, step=step, method=what)
runs = []
for i in range({repeat} + 1):
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    c1, t1 = time.process_time(), time.perf_counter()
    runs.append(dict(cpu=c1 - c0, wall=t1 - t0, faults=resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0))
    del out
print(json.dumps(runs))
"""


def run_child(what, a) -> list:
    code = CHILD.format(here=HERE, tracks=a.tracks, keys=a.keys, samples=a.samples, what=what, repeat=a.repeat)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(p.stderr)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", type=int, default=300)
    ap.add_argument("--keys", type=int, default=50)
    ap.add_argument("--samples", type=int, default=10_001)
    ap.add_argument("--repeat", type=int, default=5, help="warm calls per process")
    ap.add_argument("--procs", type=int, default=3, help="fresh processes per contender")
    a = ap.parse_args(argv)
    whats = ("slerp", "scipy", "screw")
    first = {w: [] for w in whats}
    warm = {w: [] for w in whats}
    for _ in range(a.procs):
        for w in whats:
            runs = run_child(w, a)
            first[w].append(runs[0])
            warm[w].extend(runs[1:])
    med = lambda rs, k: statistics.median(r[k] for r in rs)  # noqa: E731
    print(f"kernels: {a.tracks} tracks x {a.keys} keys -> {a.samples} samples; first call = median of {a.procs} "
          f"fresh processes, warm = median of {a.procs} x {a.repeat} calls; load average {os.getloadavg()[0]:.1f}")
    print("| kernel | first call CPU (wall) s | first-call page faults | warm CPU (wall) s | warm page faults |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for w in whats:
        print(f"| {w} | {med(first[w], 'cpu'):.3f} ({med(first[w], 'wall'):.3f}) | {med(first[w], 'faults'):.0f} | "
              f"{med(warm[w], 'cpu'):.3f} ({med(warm[w], 'wall'):.3f}) | {med(warm[w], 'faults'):.0f} |")
    rows = {}
    for label, d in (("first call", first), ("warm", warm)):
        s, c, sc = med(d["slerp"], "cpu"), med(d["scipy"], "cpu"), med(d["screw"], "cpu")
        rows[label] = dict(slerp_vs_scipy=c / s, screw_vs_slerp=sc / s)
        print(f"{label}: slerp {c / s:.2f}× scipy Slerp per track (target ≥ 8×); "
              f"screw time / slerp time {sc / s:.2f} (target ≤ 1.5)")
    return rows


if __name__ == "__main__":
    main()
