"""Skinning benchmark: vertices × samples per second for LBS and DQS.

Usage::

    python bench/skin.py [--size tiny|small|full] [--repeat N] [--json OUT]

Cases (``full``: 20,000 vertices × 4 influences × 40 joints × 100 samples):

* ``blend``: :func:`keybake.skin.lbs` / :func:`keybake.skin.dqs` against a
  straightforward numpy implementation (one vectorised pass per sample,
  gathering every influence's 4×4 matrix — or, for DQS, scipy's quaternion
  of it — for all vertices), and against OpenUSD's C++ ``UsdSkel.SkinPoints``
  called once per sample (float32, multithreaded).
* ``bake``: a generated stage with one skinned mesh and a SkelAnimation
  authored at every sample: ``keybake.skin`` (read, skin at the authored
  times with ``--skinning source``, write the ``.usda`` overlay) against
  ``UsdSkel.BakeSkinning`` plus exporting its layer as ``.usda``, in LBS and
  DQS.

Each case checks agreement (largest difference, relative to the mesh size)
and reports medians of interleaved repeats (keybake, baseline, keybake, …)
of **CPU time** (``time.process_time``: every thread of the process, so
OpenUSD's multithreaded C++ is charged for all its threads — on a shared
machine CPU time is what is stable) and, beside it, wall time; "ratio" is
baseline CPU time divided by keybake CPU time (> 1: keybake is cheaper).
The load average is printed with the table.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

import keybake.skin as skin

SIZES = {
    "tiny": dict(vertices=300, influences=3, joints=6, samples=5, repeat=1),
    "small": dict(vertices=4_000, influences=4, joints=20, samples=30, repeat=3),
    "full": dict(vertices=20_000, influences=4, joints=40, samples=100, repeat=3),
}


def make_rig(v, k, j, s, seed=1):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(v, 3))
    idx = np.stack([rng.choice(j, size=k, replace=False) for _ in range(v)])
    w = rng.random((v, k)) ** 2
    w /= w.sum(axis=1, keepdims=True)
    m = np.zeros((s, j, 4, 4))
    m[..., :3, :3] = Rotation.random(s * j, random_state=seed).as_matrix().reshape(s, j, 3, 3)
    m[..., :3, 3] = rng.normal(size=(s, j, 3))
    m[..., 3, 3] = 1.0
    return points, idx, w, m


def numpy_lbs(points, idx, w, m):
    """The obvious numpy LBS: per sample, gather all influences' matrices and blend."""
    out = np.empty((m.shape[0], len(points), 3))
    hom = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    for s in range(m.shape[0]):
        blend = np.einsum("vk,vkij->vij", w, m[s][idx])
        out[s] = np.einsum("vij,vj->vi", blend, hom)[:, :3]
    return out


def numpy_dqs(points, idx, w, m):
    """The obvious numpy DQS (rigid matrices): scipy quaternions, pivot = largest weight, blend, normalise."""
    out = np.empty((m.shape[0], len(points), 3))
    pivot = np.argmax(w, axis=1)
    for s in range(m.shape[0]):
        q = Rotation.from_matrix(m[s, :, :3, :3]).as_quat()  # (J, 4) x, y, z, w
        t = m[s, :, :3, 3]
        tq = np.concatenate([t, np.zeros((len(t), 1))], axis=1)
        d = 0.5 * _qmul(tq, q)  # dual part ½ t q
        qr, qd = q[idx], d[idx]  # (V, K, 4)
        sign = np.sign(np.sum(qr * qr[np.arange(len(points)), pivot][:, None], axis=-1))
        sign[sign == 0] = 1
        ww = (w * sign)[..., None]
        r, dd = np.sum(ww * qr, axis=1), np.sum(ww * qd, axis=1)
        n = np.linalg.norm(r, axis=1, keepdims=True)
        r, dd = r / n, dd / n
        trans = 2.0 * _qmul(dd, r * [-1, -1, -1, 1])[:, :3]
        out[s] = Rotation.from_quat(r).apply(points) + trans
    return out


def _qmul(a, b):
    """Hamilton product of x, y, z, w quaternions."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], -1)


def usd_skin_points(method, points, idx, w, m):
    from pxr import Gf, UsdSkel, Vt

    token = {"lbs": "classicLinear", "dqs": "dualQuaternion"}[method]
    ji, jw = Vt.IntArray.FromNumpy(idx.reshape(-1).astype(np.int32)), Vt.FloatArray.FromNumpy(w.reshape(-1).astype(np.float32))
    rest = points.astype(np.float32)
    out = np.empty((m.shape[0], len(points), 3))
    for s in range(m.shape[0]):
        xf = Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(np.swapaxes(m[s], 1, 2)))
        pts = Vt.Vec3fArray.FromNumpy(rest)
        UsdSkel.SkinPoints(token, Gf.Matrix4d(1), xf, ji, jw, idx.shape[1], pts, False)
        out[s] = np.array(pts)
    return out


def make_stage(path, points, idx, w, m, method):
    """A SkelRoot with one mesh bound to J joints (all children of one root), animated at every sample."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    s, j = m.shape[:2]
    stage = Usd.Stage.CreateNew(path)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(s - 1)
    root = UsdSkel.Root.Define(stage, "/Root")
    skel = UsdSkel.Skeleton.Define(stage, "/Root/Skel")
    joints = ["root"] + [f"root/j{i}" for i in range(1, j)]
    skel.GetJointsAttr().Set(joints)
    eye = Vt.Matrix4dArray([Gf.Matrix4d(1)] * j)
    skel.GetBindTransformsAttr().Set(eye)
    skel.GetRestTransformsAttr().Set(eye)
    anim = UsdSkel.Animation.Define(stage, "/Root/Skel/Anim")
    anim.GetJointsAttr().Set(joints)
    # local = skel-space for children of an identity root (root keeps M_0 only if it is the identity)
    local = m.copy()
    local[:, 0] = np.eye(4)
    q = Rotation.from_matrix(local[..., :3, :3].reshape(-1, 3, 3)).as_quat().reshape(s, j, 4)
    for t in range(s):
        anim.GetTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(local[t, :, :3, 3].astype(np.float32)), t)
        anim.GetRotationsAttr().Set(Vt.QuatfArray.FromNumpy(q[t].astype(np.float32)), t)
        anim.GetScalesAttr().Set(Vt.Vec3hArray.FromNumpy(np.ones((j, 3), np.float16)), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPrim().GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPrim().GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Mesh")
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateJointIndicesPrimvar(False, idx.shape[1]).Set(Vt.IntArray.FromNumpy(idx.reshape(-1).astype(np.int32)))
    binding.CreateJointWeightsPrimvar(False, idx.shape[1]).Set(Vt.FloatArray.FromNumpy(w.reshape(-1).astype(np.float32)))
    binding.CreateGeomBindTransformAttr().Set(Gf.Matrix4d(1))
    binding.CreateSkinningMethodAttr().Set({"lbs": "classicLinear", "dqs": "dualQuaternion"}[method])
    stage.GetRootLayer().Save()


def timed(fn):
    """(CPU seconds, wall seconds, result) of ``fn()``."""
    c0, w0 = time.process_time(), time.perf_counter()
    result = fn()
    return time.process_time() - c0, time.perf_counter() - w0, result


def bench_blend(cfg, rows):
    points, idx, w, m = make_rig(cfg["vertices"], cfg["influences"], cfg["joints"], cfg["samples"])
    work = cfg["vertices"] * cfg["samples"]
    size = np.ptp(points, axis=0).max()
    for method, naive in (("lbs", numpy_lbs), ("dqs", numpy_dqs)):
        ours = getattr(skin, method)
        for name, base in (("numpy", naive), ("UsdSkel.SkinPoints", lambda *a, mm=method: usd_skin_points(mm, *a))):
            t_k, t_b, agree = [], [], 0.0
            ours(points[:10], idx[:10], w[:10], m[:1]), base(points[:10], idx[:10], w[:10], m[:1])  # warm-up
            for _ in range(cfg["repeat"]):
                *tk, a = timed(lambda: ours(points, idx, w, m))
                *tb, b = timed(lambda: base(points, idx, w, m))
                t_k.append(tk)
                t_b.append(tb)
                agree = max(agree, float(np.abs(a - b).max() / size))
            rows.append(_row(f"{method} vs {name}", work, t_k, t_b, agree))


def bench_bake(cfg, rows):
    from pxr import Usd, UsdGeom, UsdSkel

    from keybake.skin.bake import bake_skinning
    from keybake.skin.write import write_skin_overlay

    points, idx, w, m = make_rig(cfg["vertices"], cfg["influences"], cfg["joints"], cfg["samples"])
    m[:, 0] = np.eye(4)
    work = cfg["vertices"] * cfg["samples"]
    tmp = tempfile.mkdtemp(prefix="keybake-skin-bench-")
    try:
        for method in ("lbs", "dqs"):
            src = os.path.join(tmp, f"rig_{method}.usda")
            make_stage(src, points, idx, w, m, method)
            times = np.arange(cfg["samples"], dtype=np.float64)
            t_k, t_b, agree = [], [], 0.0
            for r in range(cfg["repeat"] + 1):  # the first round warms up (plugins, imports), untimed
                def ours():
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        bake = bake_skinning(src, method="slerp", skinning="source", times=times)
                    write_skin_overlay(bake, os.path.join(tmp, f"ours_{method}.usda"))
                    return bake

                def usd():
                    copy = os.path.join(tmp, f"copy_{method}_{r}.usda")
                    shutil.copy(src, copy)
                    stage = Usd.Stage.Open(copy)
                    UsdSkel.BakeSkinning(stage.Traverse())
                    stage.GetRootLayer().Export(os.path.join(tmp, f"usd_{method}.usda"))
                    return stage

                *tk, bake = timed(ours)
                *tb, stage = timed(usd)
                if r:
                    t_k.append(tk)
                    t_b.append(tb)
                attr = UsdGeom.Mesh(stage.GetPrimAtPath("/Root/Mesh")).GetPointsAttr()
                expected = np.array([np.array(attr.Get(t)) for t in times])
                agree = max(agree, float(np.abs(bake.points["/Root/Mesh"] - expected).max() / np.ptp(points, axis=0).max()))
            rows.append(_row(f"bake {method} vs UsdSkel.BakeSkinning", work, t_k, t_b, agree))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _row(case, work, t_k, t_b, agree):
    """Medians of (CPU, wall) pairs; rates and the ratio from CPU time."""
    tk, tb = statistics.median(c for c, _ in t_k), statistics.median(c for c, _ in t_b)
    return dict(case=case, keybake_s=tk, baseline_s=tb, keybake_vps=work / tk, baseline_vps=work / tb,
                ratio=tb / tk, agree=agree, keybake_wall_s=statistics.median(w for _, w in t_k),
                baseline_wall_s=statistics.median(w for _, w in t_b))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", choices=SIZES, default="small")
    parser.add_argument("--repeat", type=int)
    parser.add_argument("--json")
    args = parser.parse_args(argv)
    cfg = dict(SIZES[args.size])
    if args.repeat:
        cfg["repeat"] = args.repeat
    rows = []
    bench_blend(cfg, rows)
    bench_bake(cfg, rows)
    print(f"{cfg['vertices']} vertices x {cfg['influences']} influences x {cfg['joints']} joints x "
          f"{cfg['samples']} samples, median of {cfg['repeat']}, load average {os.getloadavg()[0]:.2f}")
    print("| case | keybake CPU s | baseline CPU s | keybake vert·samples/CPU s | baseline vert·samples/CPU s "
          "| ratio | keybake wall s | baseline wall s | agree |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['case']} | {r['keybake_s']:.3f} | {r['baseline_s']:.3f} | {r['keybake_vps']:.3g} | "
              f"{r['baseline_vps']:.3g} | {r['ratio']:.2f} | {r['keybake_wall_s']:.3f} | {r['baseline_wall_s']:.3f} "
              f"| {r['agree']:.1e} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(dict(size=args.size, config=cfg, rows=rows), f, indent=2)
    return rows


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
