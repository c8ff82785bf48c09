"""Batch benchmark: ``keybake resample DIR --out-dir OUT`` with ``--jobs 2`` vs ``--jobs 1``.

Usage::

    python bench/batch.py [--files 100] [--tracks 40] [--keys 2000] [--repeat 3]

Writes FILES copies of a seeded animation (TRACKS tracks x KEYS uneven keys,
JSON) to a temporary folder, then runs the keybake console script as a
user would (a subprocess: process start to the last rename), alternately
with ``--jobs 1`` and ``--jobs 2``, REPEAT times each, and prints the
medians and their ratio (target on a 2-core machine: >= 1.7x).  The outputs
of the two runs are compared byte for byte.  The CPU seconds of keybake
and its worker processes are reported too: on a machine shared with other
jobs the wall-time ratio depends on their load, the CPU time does not.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def animation(tracks: int, keys: int, seed: int = 7) -> dict:
    rng = np.random.default_rng(seed)
    out = []
    for j in range(tracks):
        times = np.cumsum(rng.uniform(0.5, 1.5, keys)).round(3)
        q = rng.normal(size=(keys, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        out.append({"name": f"/Rig/J{j}", "times": times.tolist(), "translation": rng.normal(size=(keys, 3)).tolist(),
                    "rotation": q.tolist()})
    return {"format": "keybake", "version": 1, "timeCodesPerSecond": 24, "framesPerSecond": 24, "tracks": out}


def keybake_exe() -> list:
    exe = os.path.join(os.path.dirname(sys.executable), "keybake")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "keybake"]


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # waited-for descendants: keybake and its workers
    return usage.ru_utime + usage.ru_stime


def run(folder: str, out: str, jobs: int, extra: list) -> tuple[float, float]:
    """(wall seconds, CPU seconds of keybake and its worker processes)."""
    started, cpu = time.perf_counter(), _cpu()
    subprocess.run(keybake_exe() + ["-q", "resample", folder, "--out-dir", out, "--jobs", str(jobs)] + extra,
                   check=True)
    return time.perf_counter() - started, _cpu() - cpu


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--files", type=int, default=100)
    p.add_argument("--tracks", type=int, default=40)
    p.add_argument("--keys", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--method", default="screw")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="keybake-bench-batch-") as tmp:
        shots = os.path.join(tmp, "shots")
        os.makedirs(shots)
        text = json.dumps(animation(args.tracks, args.keys))
        for i in range(args.files):
            with open(os.path.join(shots, f"shot{i:04d}.json"), "w") as f:
                f.write(text)
        times, cpus = {1: [], 2: []}, {1: [], 2: []}
        load_before = os.getloadavg()[0]
        for r in range(args.repeat):
            for jobs in (1, 2):
                wall, cpu = run(shots, os.path.join(tmp, f"out{jobs}-{r}"), jobs, ["--method", args.method])
                times[jobs].append(wall)
                cpus[jobs].append(cpu)
        load_after = os.getloadavg()[0]
        same = all(open(os.path.join(tmp, "out1-0", n), "rb").read() == open(os.path.join(tmp, "out2-0", n), "rb").read()
                   for n in os.listdir(os.path.join(tmp, "out1-0")))
    one, two = statistics.median(times[1]), statistics.median(times[2])
    cpu1, cpu2 = statistics.median(cpus[1]), statistics.median(cpus[2])
    result = {"files": args.files, "tracks": args.tracks, "keys": args.keys, "jobs1_s": one, "jobs2_s": two,
              "ratio": one / two, "cpu1_s": cpu1, "cpu2_s": cpu2, "cores": os.cpu_count(),
              "identical_outputs": same, "load": (load_before, load_after)}
    print(f"{args.files} files x {args.tracks} tracks x {args.keys} keys, --method {args.method}, "
          f"{os.cpu_count()} cores, median of {args.repeat}:")
    print(f"  --jobs 1: {one:.2f} s   --jobs 2: {two:.2f} s   ratio {one / two:.2f}x (target >= 1.7x)   "
          f"outputs identical: {same}")
    print(f"  CPU seconds (keybake + workers): --jobs 1: {cpu1:.2f}   --jobs 2: {cpu2:.2f}   "
          f"(parallel overhead {cpu2 / cpu1 - 1:+.0%}); load average {load_before:.1f} -> {load_after:.1f} "
          f"on {os.cpu_count()} cores (other jobs take CPU from both runs)")
    return result


if __name__ == "__main__":
    main()
