"""The JSON baseline of ``bench/e2e.py``, written plainly as a user would.

    python bench/json_baseline.py INPUT.json OUTPUT.json STEP

Loads a keybake JSON document with ``json``, bakes every track at a common
``STEP`` (time codes) over the animation's range with one scipy ``Slerp``
per track plus ``np.interp`` per translation/scale channel, and writes the
same document layout back with ``json.dump``.
"""
from __future__ import annotations

import json
import sys

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def bake(src: str, dst: str, step: float) -> None:
    with open(src) as f:
        doc = json.load(f)
    # the range: the document's start/end time codes, else the key range (as keybake does)
    start = doc.get("startTimeCode", min(tr["times"][0] for tr in doc["tracks"]))
    end = doc.get("endTimeCode", max(tr["times"][-1] for tr in doc["tracks"]))
    n = int(round((end - start) / step))
    samples = start + step * np.arange(n + 1)
    samples[-1] = min(samples[-1], end)
    out_tracks = []
    for tr in doc["tracks"]:
        times = np.asarray(tr["times"], float)
        rot = Slerp(times, Rotation.from_quat(np.asarray(tr["rotation"], float), scalar_first=True))
        q = rot(np.clip(samples, times[0], times[-1])).as_quat(scalar_first=True)
        lin = {}
        for ch in ("translation", "scale"):
            v = np.asarray(tr[ch], float)
            lin[ch] = np.stack([np.interp(samples, times, v[:, c]) for c in range(3)], axis=1)
        out_tracks.append({"name": tr["name"], "times": samples.tolist(), "translation": lin["translation"].tolist(),
                           "rotation": q.tolist(), "scale": lin["scale"].tolist()})
    doc = dict(doc, tracks=out_tracks, startTimeCode=float(samples[0]), endTimeCode=float(samples[-1]))
    with open(dst, "w") as f:
        json.dump(doc, f)


if __name__ == "__main__":
    bake(sys.argv[1], sys.argv[2], float(sys.argv[3]))
