"""JSON load time and peak memory (issue 10: 100k tracks; a large file).

Generates the files in a temporary folder and loads each in a fresh process::

    python bench/json_load.py [tracks] [keys]     # defaults 100000 tracks, 450000 keys x 4 tracks
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

CHILD = r"""
import resource, sys, time, keybake
t0 = time.perf_counter(); a = keybake.load(sys.argv[1]); t = time.perf_counter() - t0
print(len(a.tracks), t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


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


def main(tracks=100_000, keys=450_000):
    with tempfile.TemporaryDirectory() as tmp:
        for name, make, n in (("tracks", many_tracks, tracks), ("keys", many_keys, keys)):
            path = os.path.join(tmp, name + ".json")
            make(path, n)
            out = subprocess.run([sys.executable, "-c", CHILD, path], capture_output=True, text=True, check=True)
            count, seconds, peak = out.stdout.split()
            size = os.path.getsize(path)
            print(f"{name}: {count} tracks, {size / 2**20:.0f} MiB: {float(seconds):.2f} s, "
                  f"peak RSS {int(peak) / 2**20:.0f} MiB ({int(peak) / size:.1f}x the file)")
            os.remove(path)


if __name__ == "__main__":
    main(*map(int, sys.argv[1:3]))
