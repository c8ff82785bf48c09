"""JSON load time and peak memory (issue 10: 100k tracks in <= 3 s; peak <= 2x a large file).

Generates two documents in a temporary folder -- "small": many short tracks
(default 100,000 tracks x 3 keys), "large": few long ones (default 4 tracks
x 450,000 keys of random doubles) -- and loads each with ``keybake.load`` in
a fresh process per run, by the bulk route (the default) and by the
per-track route (``loads_json(..., per_track=True)``, what a load was before
it).  Runs are interleaved; medians are reported.  Per run: CPU seconds of
the load (``time.process_time`` around it), wall seconds, and the process's
peak RSS divided by the file size (``VmHWM``, which includes the
interpreter and imports: shown separately as "base")::

    python bench/json_load.py [--tracks 100000] [--keys 450000] [--repeat 3] [--only small|large]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

import numpy as np

CHILD = r"""
import sys, time
import keybake
from keybake.formats.json_format import loads_json
from keybake.formats.bounded import read_buffer
def hwm():  # this process's peak RSS (ru_maxrss would carry the parent's across exec)
    return next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")) * 1024
base = hwm()
path, per_track = sys.argv[1], sys.argv[2] == "per-track"
w0, c0 = time.perf_counter(), time.process_time()
a = loads_json(read_buffer(path), path, per_track=per_track)
c, w = time.process_time() - c0, time.perf_counter() - w0
print(len(a.tracks), c, w, hwm(), base)
"""
ROUTES = ("bulk", "per-track")


def many_tracks(path, n):
    tr = [{"name": f"/W/T{i}", "times": [0, 12, 24], "translation": [[0, 0, 0], [1, 0, 0], [2, 0, 0]],
           "rotation": [[1, 0, 0, 0], [0.7071067811865476, 0, 0.7071067811865476, 0], [0, 0, 1, 0]],
           "scale": [[1, 1, 1]]} for i in range(n)]
    with open(path, "w") as f:
        json.dump({"format": "keybake", "version": 1, "tracks": tr}, f)


def many_keys(path, n):
    rng = np.random.default_rng(0)
    tr = []
    for j in range(4):
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1)[:, None]
        tr.append({"name": f"/W/T{j}", "times": np.arange(n, dtype=float).tolist(),
                   "translation": rng.normal(size=(n, 3)).tolist(), "rotation": q.tolist(),
                   "scale": (1 + rng.random((n, 3))).tolist()})
    with open(path, "w") as f:
        json.dump({"format": "keybake", "version": 1, "tracks": tr}, f)


def run(path, route):
    out = subprocess.run([sys.executable, "-c", CHILD, path, route], capture_output=True, text=True, check=True)
    count, cpu, wall, peak, base = out.stdout.split()
    return int(count), float(cpu), float(wall), int(peak), int(base)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", type=int, default=100_000)
    ap.add_argument("--keys", type=int, default=450_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", choices=("small", "large"))
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.1f} {os.getloadavg()[1]:.1f} {os.getloadavg()[2]:.1f}; "
          f"{args.repeat} interleaved runs per route, medians")
    with tempfile.TemporaryDirectory() as tmp:
        for name, make, n in (("small", many_tracks, args.tracks), ("large", many_keys, args.keys)):
            if args.only and name != args.only:
                continue
            path = os.path.join(tmp, name + ".json")
            make(path, n)
            size = os.path.getsize(path)
            results = {r: [] for r in ROUTES}
            for _ in range(args.repeat):
                for route in ROUTES:
                    results[route].append(run(path, route))
            line = {}
            for route, rows in results.items():
                count = rows[0][0]
                cpu, wall, peak, base = (statistics.median(r[k] for r in rows) for k in (1, 2, 3, 4))
                line[route] = cpu
                print(f"{name}: {count} tracks, {size / 2**20:.0f} MiB, {route:9s}: {cpu:6.2f} s CPU, {wall:6.2f} s wall, "
                      f"peak RSS {peak / 2**20:5.0f} MiB = {peak / size:4.2f}x the file "
                      f"(base {base / 2**20:.0f} MiB; {(peak - base) / size:4.2f}x above it)")
            print(f"{name}: per-track / bulk CPU = {line['per-track'] / line['bulk']:.2f}x")
            os.remove(path)
    print(f"load average {os.getloadavg()[0]:.1f} {os.getloadavg()[1]:.1f} {os.getloadavg()[2]:.1f}")


if __name__ == "__main__":
    main()
