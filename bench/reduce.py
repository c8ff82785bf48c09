"""keybake reduce: keys kept and world-space error against glTF-Transform's rule, and speed.

Usage::

    python bench/reduce.py [--size small|full] [--only CASES] [--json OUT]

Cases (deterministic, seeded numpy data):

* anchors — three 20-joint humanoid skeletons (centimetres, metersPerUnit
  0.01; bones 8–45 cm; a walk-like cycle of smooth joint rotations plus
  band-limited noise, root translation and bob), baked at 30 fps for 10 s,
  and the same skeletons under a root scale of 100 (the root-scale case of
  meshoptimizer #278).  Reference reducer: glTF-Transform's ``resample``
  rule re-implemented here in Python (no node needed) — per channel, a key
  is dropped when every component lies within 1e-4 (local space) of the
  lerp/slerp between the last *kept* key and the next key (and, for
  rotations, the two arcs sum to < π); dropped keys are never re-checked.
  Its world-space error is measured by :func:`keybake.reduce.measure_errors`
  (shell R = 3 cm, slerp, the input's key times plus midpoints), then
  keybake reduces at exactly that tolerance.  "Samples" counts what a file
  stores: per track and channel, 1 for a channel constant over the result
  (sparse writers) else its key count; glTF-Transform's per-channel counts
  are its own.  Target: keybake ≤ 0.7 × glTF-Transform's samples.
* gltf-transform (``--gltf-transform BIN``, default the npm package installed
  on first use) — the same humanoids written as .glb by keybake (metres),
  reduced by the real ``gltf-transform resample``; its samples are the glb's
  sampler input counts, its error measured as above (shell 0.03 m).
* gltfpack (``--gltfpack BIN``, default the npm package installed on first
  use as bench/gltf_anchors.py does) — the same, through ``gltfpack -i IN -o
  OUT -kn`` at its default settings (it resamples at 30 fps, drops constant
  tracks, quantises).
* speed — 1,000 tracks × 10,000 samples of smooth random motion (flat: no
  parents): CPU seconds of ``keybake.reduce`` (and wall, and the load
  average).  Target ≤ 10 s.
* speed-skeletons (slow, not in the default run) — 50 skeletons × 20 joints
  × 10,000 samples (world space through the hierarchy).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import keybake  # noqa: E402
from keybake.quaternion import quat_make_continuous, quat_slerp  # noqa: E402
from keybake.reduce import measure_errors, reduce_with_report  # noqa: E402

SIZES = {
    "small": dict(frames=300, speed_tracks=100, speed_samples=2_000, skeletons=5),
    "full": dict(frames=300, speed_tracks=1_000, speed_samples=10_000, skeletons=50),
}

#: (joint, parent, bone offset in cm from the parent)
HUMANOID = [
    ("hips", None, (0, 95, 0)), ("spine", "hips", (0, 12, 0)), ("chest", "spine", (0, 14, 0)),
    ("neck", "chest", (0, 20, 0)), ("head", "neck", (0, 9, 0)),
    ("l_shoulder", "chest", (8, 16, 0)), ("l_arm", "l_shoulder", (12, 0, 0)), ("l_forearm", "l_arm", (28, 0, 0)),
    ("l_hand", "l_forearm", (25, 0, 0)),
    ("r_shoulder", "chest", (-8, 16, 0)), ("r_arm", "r_shoulder", (-12, 0, 0)), ("r_forearm", "r_arm", (-28, 0, 0)),
    ("r_hand", "r_forearm", (-25, 0, 0)),
    ("l_thigh", "hips", (9, -5, 0)), ("l_shin", "l_thigh", (0, -45, 0)), ("l_foot", "l_shin", (0, -42, 0)),
    ("l_toe", "l_foot", (0, -6, 13)),
    ("r_thigh", "hips", (-9, -5, 0)), ("r_shin", "r_thigh", (0, -45, 0)), ("r_foot", "r_shin", (0, -42, 0)),
]


def _quat_from_rotvec(v):
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    axis = np.divide(v, angle, out=np.zeros_like(v), where=angle > 0)
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def _smooth_noise(rng, n, width, scale):
    raw = rng.normal(size=(n + 4 * width, 3))
    kernel = np.exp(-0.5 * (np.arange(-2 * width, 2 * width + 1) / width) ** 2)
    kernel /= kernel.sum()
    out = np.stack([np.convolve(raw[:, k], kernel, mode="valid")[:n] for k in range(3)], axis=1)
    return out * scale / max(out.std(), 1e-12)


def _posed_curve(rng, times, period, amplitude, hold):
    """Key poses every ``period`` frames (some held), eased in and out (smoothstep), sampled at ``times``."""
    n_poses = int(times[-1] // period) + 2
    poses = rng.uniform(-1, 1, size=(n_poses, 3)) * amplitude
    for i in range(1, n_poses):
        if rng.random() < hold:
            poses[i] = poses[i - 1]
    k = np.minimum((times // period).astype(int), n_poses - 2)
    u = (times - k * period) / period
    ease = u * u * (3 - 2 * u)
    return poses[k] + ease[:, None] * (poses[k + 1] - poses[k])


def skeleton(rng, frames, name, root_scale=1.0, noise=0.0):
    """One baked humanoid (20 tracks, parents linked), ``frames`` keys at 1 time code per frame.

    Animated like hand-keyed work: each joint has key poses every 8–20
    frames (a third of them holds) eased in and out, baked every frame; the
    root walks at a steady 4 km/h with a bob.  ``noise`` adds band-limited
    rotation noise (radians, like mocap).
    """
    times = np.arange(float(frames))
    tracks = []
    for joint, parent, offset in HUMANOID:
        amp = (0.15 if joint in ("hips", "spine", "chest") else 0.6) * rng.uniform(0.3, 1.0, size=3)
        rotvec = _posed_curve(rng, times, int(rng.integers(8, 21)), amp, hold=0.33)
        if noise:
            rotvec += _smooth_noise(rng, frames, 4, noise)
        rot = quat_make_continuous(_quat_from_rotvec(rotvec))
        translation = np.broadcast_to(np.array(offset, dtype=np.float64), (frames, 3)).copy()
        scale = np.ones(3)
        if parent is None:
            bob = _posed_curve(rng, times, 15, np.array([0.0, 3.0, 0.0]), hold=0.0)
            translation = translation + np.stack([111.0 / 30.0 * times, np.zeros(frames), np.zeros(frames)], 1) + bob
            scale = np.full(3, root_scale)
        tracks.append(keybake.Track(name=f"/{name}/{joint}", times=times, translation=translation, rotation=rot,
                                    scale=scale, parent=f"/{name}/{parent}" if parent else None))
    return tracks


def anchors_data(rng, frames, root_scale=1.0, noise=0.0):
    tracks = [t for i in range(3) for t in skeleton(rng, frames, f"char{i}", root_scale, noise)]
    return keybake.Animation(tracks=tracks, time_codes_per_second=30.0, frames_per_second=30.0,
                             metadata={"metersPerUnit": 0.01})


# --- glTF-Transform's resample rule, in Python ------------------------------------------------------------

def _gltf_transform_keep(times, values, slerp, tolerance=1e-4):
    """Indices kept by glTF-Transform's rule for one channel (values (n, w))."""
    n = len(times)
    if n <= 2:
        return np.arange(n)
    kept = [0]
    for i in range(1, n - 1):
        prev = kept[-1]
        t = (times[i] - times[prev]) / (times[i + 1] - times[prev])
        a, v, b = values[prev], values[i], values[i + 1]
        if slerp:
            sample = quat_slerp(a[None], b[None], np.array([t]))[0]
            dots = np.clip(np.abs([a @ v, v @ b]), -1.0, 1.0)
            arcs = np.arccos(np.clip(2 * dots * dots - 1, -1.0, 1.0)).sum()
            keep = np.any(np.abs(v - sample) > tolerance) or arcs + np.finfo(float).eps >= np.pi
        else:
            keep = np.any(np.abs(v - (a * (1 - t) + b * t)) > tolerance)
        if keep:
            kept.append(i)
    kept.append(n - 1)
    return np.array(kept)


def gltf_transform_like(animation):
    """The animation glTF-Transform's rule leaves, as keybake tracks, and its per-channel sample count.

    Each channel keeps its own keys; a track is written at the union of its
    channels' kept times, each channel evaluated by its own lerp/slerp there
    — exactly what a glTF player plays (points on one lerp/slerp segment stay
    on it).
    """
    out, samples = [], 0
    for tr in animation.tracks:
        channels = {}
        for name, values, slerp in (("translation", tr.translation, False), ("rotation", tr.rotation, True),
                                    ("scale", tr.scale, False)):
            keep = _gltf_transform_keep(tr.times, values, slerp)
            channels[name] = (keep, slerp)
            samples += len(keep)
        union = np.unique(np.concatenate([tr.times[k] for k, _ in channels.values()]))
        vals = {}
        for name, (keep, slerp) in channels.items():
            kt, kv = tr.times[keep], getattr(tr, name)[keep]
            i = np.clip(np.searchsorted(kt, union, side="right") - 1, 0, max(len(kt) - 2, 0))
            u = np.clip((union - kt[i]) / np.where(len(kt) > 1, kt[np.minimum(i + 1, len(kt) - 1)] - kt[i], 1.0), 0, 1)
            j = np.minimum(i + 1, len(kt) - 1)
            vals[name] = quat_slerp(kv[i], kv[j], u) if slerp else kv[i] + u[:, None] * (kv[j] - kv[i])
        out.append(tr.with_keys(union, vals["translation"], vals["rotation"], vals["scale"]))
    return animation.replace(tracks=tuple(out)), samples


def stored_samples(animation, rel=1e-12):
    """Per track and channel: 1 if constant over the track (a sparse writer stores it once), else its keys."""
    total = 0
    for tr in animation.tracks:
        for values in (tr.translation, tr.rotation, tr.scale):
            const = np.all(np.abs(values - values[0]) <= rel * np.maximum(1.0, np.abs(values[0])))
            total += 1 if const else tr.key_count
    return total


def case_anchors(size):
    rows = []
    for label, noise in (("keyed humanoids", 0.0), ("keyed humanoids + 0.002 rad noise", 0.002)):
        anim = anchors_data(np.random.default_rng(12), size["frames"], noise=noise)
        shell = 3.0  # 3 cm
        t0 = time.perf_counter()
        gt, gt_samples = gltf_transform_like(anim)
        gt_time = time.perf_counter() - t0
        gt_err = max(e for e, _ in measure_errors(anim, gt, shell=shell))
        t0 = time.process_time()
        rep = reduce_with_report(anim, tolerance=gt_err, shell=shell)
        kb_time = time.process_time() - t0
        kb_samples = stored_samples(rep.animation)
        rows.append(dict(
            case=label, tracks=len(anim.tracks), keys_in=sum(t.key_count for t in anim.tracks),
            input_samples=stored_samples(anim), gltf_transform_samples=gt_samples,
            gltf_transform_key_times=sum(t.key_count for t in gt.tracks), gltf_transform_max_error=gt_err,
            gltf_transform_seconds=gt_time, keybake_tolerance=gt_err, keybake_samples=kb_samples,
            keybake_key_times=rep.keys_out, keybake_max_error=rep.max_error, keybake_cpu_seconds=kb_time,
            ratio=kb_samples / gt_samples, target_ratio=0.7, ok=kb_samples <= 0.7 * gt_samples and rep.max_error <= gt_err,
        ))
    return rows


def _anchor_tool(name, binary=None):
    """The npm tool ``name``: ``binary`` if given, else installed on first use as bench/gltf_anchors.py does."""
    if binary:
        return binary
    from gltf_anchors import tool

    return tool(name)


#: The anchors run on the humanoids as .glb, each at its own default settings (``-kn`` keeps gltfpack from
#: merging named nodes away, so tracks can be matched by name).
CLI_ANCHORS = {
    "gltf-transform": lambda exe, src, out: [exe, "resample", src, out],
    "gltfpack": lambda exe, src, out: [exe, "-i", src, "-o", out, "-kn"],
}


def case_cli_anchor(size, name, binary=None):
    """The real ``gltf-transform resample`` or ``gltfpack`` (node) on the keyed humanoids written as .glb by keybake.

    Its samples are the output's sampler input counts; its error is measured
    as keybake's (shell 0.03 m, slerp, the input's key times and midpoints);
    keybake then reduces at exactly that error.
    """
    import subprocess
    import tempfile

    import pygltflib

    exe = _anchor_tool(name, binary)
    rows = []
    with tempfile.TemporaryDirectory(prefix="keybake-bench-") as tmp:
        for label, noise in (("keyed humanoids", 0.0), ("keyed humanoids + 0.002 rad noise", 0.002)):
            src, out = os.path.join(tmp, "in.glb"), os.path.join(tmp, "out.glb")
            keybake.save(anchors_data(np.random.default_rng(12), size["frames"], noise=noise), src)
            t0 = time.perf_counter()
            subprocess.run(CLI_ANCHORS[name](exe, src, out), check=True, capture_output=True)
            tool_time = time.perf_counter() - t0
            anim = keybake.load(src)  # glTF is in metres: the shell is 3 cm = 0.03
            by_label = {t.label: t for t in keybake.load(out).tracks}
            missing = [t.label for t in anim.tracks if t.label not in by_label]
            # a track the tool dropped (constant, or merged away) plays its rest pose: the input's first key
            theirs = anim.replace(tracks=tuple(by_label.get(t.label, t.with_keys(t.times[:1], t.translation[:1],
                                  t.rotation[:1], t.scale[:1])) for t in anim.tracks))
            doc = pygltflib.GLTF2().load(out)
            tool_samples = sum(doc.accessors[smp.input].count for a in doc.animations for smp in a.samplers)
            tool_err = max(e for e, _ in measure_errors(anim, theirs, shell=0.03))
            t0 = time.process_time()
            rep = reduce_with_report(anim, tolerance=tool_err, shell=0.03)
            kb_time = time.process_time() - t0
            kb_samples = stored_samples(rep.animation)
            rows.append({"case": f"{label} (.glb, real {name})", "tool": name, "tool_samples": tool_samples,
                         "tool_max_error_m": tool_err, "tool_seconds_wall": tool_time, "tracks_dropped": len(missing),
                         "keybake_samples": kb_samples, "keybake_max_error_m": rep.max_error,
                         "keybake_cpu_seconds": kb_time, "ratio": kb_samples / tool_samples, "target_ratio": 0.7,
                         "ok": kb_samples <= 0.7 * tool_samples and rep.max_error <= tool_err})
    return rows


def _random_tracks(rng, n, m):
    times = np.arange(float(m))
    x = times / m
    out = []
    for j in range(n):
        freq = rng.uniform(1, 8, size=3)
        ph = rng.uniform(0, 2 * np.pi, size=3)
        tr = rng.uniform(1, 50, size=3) * np.sin(2 * np.pi * freq * x[:, None] + ph)
        rot = quat_make_continuous(_quat_from_rotvec(rng.uniform(0.2, 1.5, size=3) * np.sin(2 * np.pi * freq[::-1] * x[:, None] + ph)))
        out.append(keybake.Track(name=f"/t{j}", times=times, translation=tr, rotation=rot))
    return keybake.Animation(tracks=out, metadata={"metersPerUnit": 0.01})


def _timed_reduce(label, anim):
    t0, c0 = time.perf_counter(), time.process_time()
    rep = reduce_with_report(anim, tolerance=0.01, shell=3.0)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    return dict(case=label, cpu_seconds=cpu, wall_seconds=wall, load_average=os.getloadavg()[0],
                keys_in=rep.keys_in, keys_out=rep.keys_out, max_error=rep.max_error, tolerance=0.01,
                target_seconds=10.0, ok=cpu <= 10.0)


def case_speed(size):
    """1,000 flat tracks x 10,000 samples of smooth random motion: CPU seconds of ``keybake.reduce``."""
    n, m = size["speed_tracks"], size["speed_samples"]
    return [_timed_reduce(f"{n} tracks x {m} samples, flat", _random_tracks(np.random.default_rng(7), n, m))]


def case_speed_skeletons(size):
    """50 skeletons x 20 joints x 10,000 samples, world space through the hierarchy."""
    rng = np.random.default_rng(7)
    _random_tracks(rng, size["speed_tracks"], size["speed_samples"])  # the same random stream as before
    m = size["speed_samples"]
    skel = keybake.Animation(tracks=[t for i in range(size["skeletons"]) for t in skeleton(rng, m, f"s{i}")],
                             metadata={"metersPerUnit": 0.01})
    return [_timed_reduce(f"{size['skeletons']} skeletons x 20 joints x {m} samples, world", skel)]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", choices=sorted(SIZES), default="full")
    p.add_argument("--only", default="anchors,gltf-transform,gltfpack,speed",
                   help="comma-separated cases: anchors, gltf-transform, gltfpack, speed, speed-skeletons (slow)")
    p.add_argument("--json", help="write the results here")
    p.add_argument("--gltf-transform", metavar="BIN", help="the gltf-transform executable for case gltf-transform "
                   "(default: npm @gltf-transform/cli, installed on first use as bench/gltf_anchors.py does)")
    p.add_argument("--gltfpack", metavar="BIN", help="the gltfpack executable for case gltfpack (default: npm "
                   "gltfpack, installed on first use)")
    args = p.parse_args(argv)
    size = SIZES[args.size]
    results = {}
    cases = {"anchors": case_anchors, "speed": case_speed,
             "gltf-transform": lambda size: case_cli_anchor(size, "gltf-transform", args.gltf_transform),
             "gltfpack": lambda size: case_cli_anchor(size, "gltfpack", args.gltfpack),
             "speed-skeletons": case_speed_skeletons}
    names = args.only.split(",")
    for name in dict.fromkeys(names):
        results[name] = cases[name](size)
        for row in results[name]:
            print(json.dumps(row))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
