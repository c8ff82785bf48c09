"""``inspect``: what an animation holds and what looks wrong in it."""
from __future__ import annotations

import json
import time

import numpy as np

from .model import Animation, Track
from .quaternion import quat_angle

__all__ = ["inspect_animation", "inspect_track", "HALF_TURN_WARN_DEG", "RunReport", "playback_deviation"]

#: A key-to-key step at or above this (degrees) is ambiguous for slerp.
HALF_TURN_WARN_DEG = 179.9


def inspect_track(track: Track) -> dict:
    """Facts and warnings of one track, as a JSON-ready dict."""
    q = track.rotation
    steps = np.degrees(quat_angle(q[:-1], q[1:])) if track.key_count > 1 else np.zeros(0)
    flips = int(np.sum(np.sum(q[:-1] * q[1:], axis=1) < 0))
    warnings = []
    if flips:
        warnings.append(f"{flips} sign flip(s) between consecutive quaternion keys (made continuous before interpolating)")
    if steps.size and steps.max() >= HALF_TURN_WARN_DEG:
        i = int(np.argmax(steps))
        warnings.append(f"step of {steps[i]:.3f} deg between keys {i} and {i + 1}: a half turn, its direction is ambiguous")
    if track.euler is not None and track.key_count > 1:
        jumps = np.abs(np.diff(track.euler, axis=0)).max(axis=1)
        if jumps.max() >= 180.0:
            i = int(np.argmax(jumps))
            warnings.append(f"Euler step of {jumps[i]:.3f} deg between keys {i} and {i + 1}: only method euler keeps the spin")
    negative = np.any(track.scale < 0, axis=1)
    if negative.any():
        warnings.append(f"negative scale at {int(negative.sum())} key(s)")
    return {
        "name": track.name,
        "joint": track.joint,
        "parent": track.parent,
        "keys": track.key_count,
        "start": float(track.times[0]),
        "end": float(track.times[-1]),
        "source": track.source,
        "eulerOrder": track.euler_order,
        "maxAngularStepDeg": float(steps.max()) if steps.size else 0.0,
        "warnings": warnings,
    }


def inspect_animation(animation: Animation, *, load_warnings=()) -> dict:
    """Report of ``animation``: timing, metadata and one entry per track.

    Parameters
    ----------
    animation : Animation
    load_warnings : sequence of str
        Warnings issued while reading (non-unit quaternions, shear), listed
        under ``warnings`` at the top level.
    """
    first, last = animation.key_time_range()
    return {
        "timeCodesPerSecond": animation.time_codes_per_second,
        "framesPerSecond": animation.frames_per_second,
        "startTimeCode": animation.start_time_code,
        "endTimeCode": animation.end_time_code,
        "keyRange": [first, last],
        "metadata": dict(animation.metadata),
        "trackCount": len(animation.tracks),
        "tracks": [inspect_track(t) for t in animation.tracks],
        "warnings": list(load_warnings),
    }


class RunReport:
    """The JSON report of one command run (``--report``): what was read, written, measured, and how long it took.

    Commands fill it as they go (:meth:`add_batch`, :meth:`set`); any
    command can add its own figures (``diff`` adds its tracks' errors).
    Keys are camelCase, as in ``inspect --json``.
    """

    def __init__(self, command: str, *, dry_run: bool = False):
        from . import __version__

        self._started = time.perf_counter()
        self.data = {"command": command, "keybakeVersion": __version__, "dryRun": bool(dry_run), "ok": True,
                     "inputs": [], "outputs": [], "files": [], "warnings": [], "timings": {}}

    def set(self, **fields) -> "RunReport":
        self.data.update(fields)
        return self

    def add_input(self, path: str) -> None:
        self.data["inputs"].append(str(path))

    def add_batch(self, result, flag_for=None) -> None:
        """Every job of a :class:`keybake.batch.BatchResult`: inputs, outputs (written or would be), per-file figures."""
        files = [r.as_dict(flag_for) for r in result.results]
        self.data["files"].extend(files)
        self.data["inputs"].extend(f["input"] for f in files)
        self.data["outputs"].extend(f["output"] for f in files if f["written"] or result.dry_run and f["ok"])
        self.data["warnings"].extend(w for f in files for w in f["warnings"])
        self.data["ok"] = self.data["ok"] and result.ok
        self.data["timings"]["bakeSeconds"] = round(sum(r.seconds for r in result.results), 6)
        for key in ("tracks", "keysIn", "keysOut", "samples"):
            self.data[key] = sum(f[key] for f in files)
        measured = [f["playback"] for f in files if f.get("playback") and f["playback"]["maxRotDeg"] is not None]
        if measured:
            self.data["playback"] = {"maxRotDeg": max(m["maxRotDeg"] for m in measured),
                                     "maxPos": max(m["maxPos"] for m in measured)}
        self.data["failed"] = sum(not f["ok"] for f in files)

    def as_dict(self) -> dict:
        self.data["timings"]["totalSeconds"] = round(time.perf_counter() - self._started, 6)
        return self.data

    def dumps(self) -> str:
        return json.dumps(self.as_dict(), indent=2, allow_nan=False) + "\n"


def playback_deviation(source: Animation, baked: Animation, method: str = "slerp") -> dict:
    """How far a bake, played back as a dense bake is (slerp between its samples), strays from its source.

    Not to be confused with :mod:`keybake.fidelity` (``sourceFidelity`` in
    reports): that compares the *method* with the source's own
    interpolation, before any sampling; this compares the *written bake*,
    sampling included, with the source played by the method.

    Both are evaluated at the union of every source key time and every
    baked sample time plus each interval's midpoint (between two samples is
    where a bake loses motion); the source with ``method`` (the method that
    made the bake), the bake with slerp.

    Returns
    -------
    dict
        ``maxRotDeg`` (degrees) and ``maxPos`` (scene units), the worst over
        every track and time, with ``rotTrack``/``rotTime`` and
        ``posTrack``/``posTime`` where they occur; values are None without tracks.
    """
    from .compare import diff_times
    from .resample import evaluate

    pairs = [(s, b) for s, b in zip(source.tracks, baked.tracks) if s.label == b.label]
    out = {"maxRotDeg": None, "rotTrack": None, "rotTime": None, "maxPos": None, "posTrack": None, "posTime": None}
    if not pairs:
        return out
    times = diff_times(np.concatenate([s.times for s, _ in pairs]), np.concatenate([b.times for _, b in pairs]))
    ts, rs, _, _ = evaluate([s for s, _ in pairs], times, method=method)
    tb, rb, _, _ = evaluate([b for _, b in pairs], times, method="slerp")
    rot = np.degrees(quat_angle(rs, rb))  # (tracks, m)
    pos = np.linalg.norm(ts - tb, axis=-1)
    for key, values in (("rot", rot), ("pos", pos)):
        j, i = np.unravel_index(int(np.argmax(values)), values.shape)
        out["maxRotDeg" if key == "rot" else "maxPos"] = float(values[j, i])
        out[key + "Track"], out[key + "Time"] = pairs[j][0].label, float(times[i])
    return out
