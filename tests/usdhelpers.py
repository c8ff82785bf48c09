"""Shared helpers for the end-to-end USD tests (OpenUSD is the oracle).

Nothing here computes an expected value with keybake: expected values come
from ``pxr`` (``GetLocalTransformation``, ``Get``, ``GetTimeSamples``) and
from scipy; keybake only produces the values under test (the CLI's output).
"""
from __future__ import annotations

import json
import os

import numpy as np
from click.testing import CliRunner
from pxr import Sdf, Usd, UsdGeom, UsdUtils
from scipy.spatial.transform import Rotation

from keybake.cli.main import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIXTURES = os.path.join(ROOT, "fixtures", "usd")
GOLDEN = os.path.join(FIXTURES, "golden")

#: Float ops: 2e-4 degrees and 2e-4 units (SPEC, issue 3 "Done means").
ROT_TOL_DEG = 2e-4
POS_TOL = 2e-4


def fx(name: str) -> str:
    return os.path.join(FIXTURES, name)


def load_cases() -> dict:
    with open(os.path.join(GOLDEN, "cases.json"), encoding="utf-8") as f:
        return json.load(f)


def run(*args, expect: int = 0):
    """Run ``keybake ARGS`` in-process; assert the exit code; return the result."""
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert result.exit_code == expect, (
        f"keybake {' '.join(map(str, args))} exited {result.exit_code}, expected {expect}\n"
        f"{result.output}")
    return result


def bake_json(src: str, out: str, args) -> dict:
    """``keybake resample SRC -o OUT.json ARGS``, parsed, without USD's writer flags (refused for JSON output)."""
    from keybake.formats import format_for

    usd_flags = {"--" + o.name.replace("_", "-") for o in format_for("x.usda", role="output").writer_options}
    args = [str(a) for a in args]
    kept = [a for i, a in enumerate(args) if a not in usd_flags and (i == 0 or args[i - 1] not in usd_flags)]
    run("resample", src, "-o", out, *kept)
    with open(out, encoding="utf-8") as f:
        return json.load(f)


def tracks_by_key(doc: dict) -> dict:
    return {(t["name"], t.get("joint")): t for t in doc["tracks"]}


# --------------------------------------------------------------------------
# matrices (column-vector convention, like keybake's JSON)
# --------------------------------------------------------------------------

def usd_local(stage: Usd.Stage, path: str, times) -> np.ndarray:
    """(n, 4, 4) column-vector local matrices that OpenUSD evaluates at ``times``."""
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    assert xf, f"no xformable prim at {path}"
    return np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(float(t)))).T for t in times])


def usd_key_times(stage: Usd.Stage, path: str) -> list:
    """Union of the prim's xformOps' time samples, as OpenUSD reports them (stage time)."""
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    return sorted(set().union(*(op.GetTimeSamples() for op in xf.GetOrderedXformOps())))


def trs_matrices(track: dict) -> np.ndarray:
    """(n, 4, 4) T·R·S of a JSON track, built with scipy (independent of keybake)."""
    n = len(track["times"])
    t = np.broadcast_to(np.asarray(track["translation"], float), (n, 3))
    q = np.broadcast_to(np.asarray(track["rotation"], float), (n, 4))
    s = np.broadcast_to(np.asarray(track["scale"], float), (n, 3))
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix() * s[:, None, :]
    m[:, :3, 3] = t
    return m


def split(m: np.ndarray):
    """(translation, rotation matrices, scale) of T·R·S matrices without shear or mirror."""
    scale = np.linalg.norm(m[:, :3, :3], axis=1)
    return m[:, :3, 3], m[:, :3, :3] / scale[:, None, :], scale


def rot_err_deg(ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """Angle (degrees) between rotation matrices, accurate for tiny angles."""
    rel = np.einsum("nji,njk->nik", ra, rb)  # Ra^T Rb
    return np.degrees(Rotation.from_matrix(rel).magnitude())


def transform_errors(got: np.ndarray, want: np.ndarray):
    """(max rotation error deg, max translation error, max scale error) between matrix stacks."""
    tg, rg, sg = split(got)
    tw, rw, sw = split(want)
    return (float(np.max(rot_err_deg(rg, rw))), float(np.max(np.abs(tg - tw))), float(np.max(np.abs(sg - sw))))


def assert_transforms_close(got, want, *, rot_deg=ROT_TOL_DEG, pos=POS_TOL, scale=POS_TOL, label=""):
    r, p, s = transform_errors(np.asarray(got), np.asarray(want))
    assert r <= rot_deg and p <= pos and s <= scale, (
        f"{label}: rotation {r:.3g} deg (tol {rot_deg:g}), translation {p:.3g} (tol {pos:g}), "
        f"scale {s:.3g} (tol {scale:g})")


# --------------------------------------------------------------------------
# stages
# --------------------------------------------------------------------------

def composed_delta(delta: str, source: str) -> Usd.Stage:
    """A delta layer layered above its source, as a user would layer it."""
    root = Sdf.Layer.CreateAnonymous(".usda")
    src_layer = Sdf.Layer.FindOrOpen(source)
    root.timeCodesPerSecond = src_layer.timeCodesPerSecond  # else USD rescales the sublayers' times
    root.framesPerSecond = src_layer.framesPerSecond
    root.subLayerPaths = [os.path.abspath(delta), os.path.abspath(source)]
    return Usd.Stage.Open(root)


def open_baked(path: str, source: str, args) -> Usd.Stage:
    """The stage a user sees for a bake made with ``args`` (a delta is layered over its source)."""
    args = list(args)
    if "--usd-layout" in args and args[args.index("--usd-layout") + 1] == "delta":
        return composed_delta(path, source)
    return Usd.Stage.Open(path)


def validation_errors(path: str) -> list:
    """OpenUSD validation findings (``[(type, message), ...]``) for the stage at ``path``.

    Uses ``UsdUtils.ComplianceChecker`` where the installed OpenUSD still has
    it, else every registered ``UsdValidation`` validator (26.x replaced the
    checker with that framework).
    """
    checker = getattr(UsdUtils, "ComplianceChecker", None)
    if checker is not None:  # pragma: no cover - older usd-core
        c = checker()
        c.CheckCompliance(str(path))
        return [("Error", e) for e in c.GetErrors()] + [("Failed", e) for e in c.GetFailedChecks()]
    from pxr import UsdValidation
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    stage = Usd.Stage.Open(str(path))
    found = UsdValidation.ValidationContext(validators).Validate(stage)
    return [(str(e.GetType()), e.GetMessage()) for e in found]
