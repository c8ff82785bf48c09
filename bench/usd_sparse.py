"""Sparse vs dense USD writing of a 300-prim x 1,000-frame bake (issue 12 item 3).

Usage::

    python bench/usd_sparse.py [--prims 300] [--frames 1000] [--repeat 5] [--dir /tmp/keybake-sparse]

Builds the input with ``fixtures/usd/make_big.py`` (translate double3 +
orient quatf, no scale op), resamples it once at 24 fps, then times
``keybake.save`` only (layer text, import, export; the resample is not
timed), dense and ``sparse=True`` interleaved, for ``.usda`` and ``.usdc``
overlays.  Reports median write time (wall and CPU: the machine may be loaded) and file size, and the dense/sparse
ratios.  Sparse leaves out the identity scale op the source does not have
(translate and orient move, so they stay sampled).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "fixtures", "usd"))

import keybake  # noqa: E402
from make_big import make  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prims", type=int, default=300)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--dir", default="/tmp/keybake-sparse")
    a = ap.parse_args(argv)
    os.makedirs(a.dir, exist_ok=True)
    src = make(os.path.join(a.dir, "in.usdc"), a.prims, 20, a.frames)
    baked = keybake.resample(keybake.load(src), fps=24)
    samples = sum(t.key_count for t in baked.tracks)
    print(f"{a.prims} prims x {a.frames} frames: {samples} samples per channel in total")
    for ext in (".usda", ".usdc"):
        wall = {False: [], True: []}
        cpu = {False: [], True: []}
        size = {}
        for _ in range(a.repeat):
            for sparse in (False, True):
                out = os.path.join(a.dir, f"{'sparse' if sparse else 'dense'}{ext}")
                t0, c0 = time.perf_counter(), time.process_time()
                keybake.save(baked, out, sparse=sparse)
                wall[sparse].append(time.perf_counter() - t0)
                cpu[sparse].append(time.process_time() - c0)
                size[sparse] = os.path.getsize(out)
        w = {k: statistics.median(v) for k, v in wall.items()}
        c = {k: statistics.median(v) for k, v in cpu.items()}
        print(f"{ext}: dense {size[False] / 1e6:.2f} MB, {w[False]:.3f} s wall, {c[False]:.3f} s CPU | "
              f"sparse {size[True] / 1e6:.2f} MB, {w[True]:.3f} s wall, {c[True]:.3f} s CPU | "
              f"dense/sparse: size {size[False] / size[True]:.2f}x, wall {w[False] / w[True]:.2f}x, "
              f"CPU {c[False] / c[True]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
