"""Peak memory per output sample of each output format (issue 10: --max-memory).

Each measurement is a fresh process: load a 10-track document, resample it to
N samples per track, write it to the format, and report the peak RSS
(``resource.getrusage``).  Bytes per sample = the slope of peak RSS over the
sample count between the sizes (the fixed cost of Python, numpy, pxr drops
out).  Run::

    python bench/memory_per_sample.py            # prints a table
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

TRACKS = 10
CHILD = r"""
import resource, sys, keybake
src, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
anim = keybake.load(src)
baked = keybake.resample(anim, step=1.0, start=0, end=n - 1, max_samples=10**9)
if out != "none":
    keybake.save(baked, out, force=True)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def peak(src: str, out: str, n: int) -> int:
    p = subprocess.run([sys.executable, "-c", CHILD, src, out, str(n)], capture_output=True, text=True, check=True)
    return int(p.stdout.split()[-1])


def main(sizes=(20_000, 80_000, 160_000)):
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "in.json")
        tracks = [{"name": f"/W/T{i}", "times": [0, 10, 20], "translation": [[0, 0, 0], [1, 2, 3], [0, 0, 1]],
                   "rotation": [[1, 0, 0, 0], [0.7071067811865476, 0, 0.7071067811865476, 0], [0, 0, 1, 0]],
                   "scale": [[1, 1, 1], [2, 2, 2], [1, 1, 1]]} for i in range(TRACKS)]
        with open(src, "w") as f:
            json.dump({"format": "keybake", "version": 1, "tracks": tracks}, f)
        print(f"{'format':8} " + " ".join(f"{n * TRACKS:>12}" for n in sizes) + "   bytes/sample (slope)")
        for ext in ("none", ".json", ".usda", ".usdc"):
            out = "none" if ext == "none" else os.path.join(tmp, "out" + ext)
            peaks = [peak(src, out, n) for n in sizes]
            slope = (peaks[-1] - peaks[0]) / ((sizes[-1] - sizes[0]) * TRACKS)
            print(f"{ext:8} " + " ".join(f"{p / 2**20:10.0f}Mi" for p in peaks) + f"   {slope:8.0f}")


if __name__ == "__main__":
    main()
