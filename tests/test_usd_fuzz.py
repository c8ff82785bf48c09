"""Fuzzing the USD reader with random xformOp stacks (issue 10, item 8).

A hypothesis strategy builds a stage (Usd/Sdf API, in a temporary folder)
whose prim ``/W/P`` has a random ``xformOpOrder``: translate / scale (and
their X/Y/Z forms), rotateX/Y/Z and all six rotate orders, orient,
transform; pivots with their ``!invert!`` partner, suffixes, inverse ops;
value types right and wrong (double/float/half/int/string/float2/float4/
quatf/quath/matrix…); time samples, defaults, value blocks, declared
attributes without a value; an op missing from ``xformOpOrder`` or listed
but never authored; ``!resetXformStack!``.

The property, with OpenUSD as the oracle: ``keybake resample`` with
``--method source`` and with the default method, at the prim's key times,
either

* exits 0 with a bake whose matrices equal ``GetLocalTransformation`` at
  those times (within 1e-9 relative; where OpenUSD's matrix has shear, the
  bake must say "shear dropped" and is compared only where it has none), and
  a ``.usda`` overlay whose composed local and world transforms equal the
  source's (``--precision double``: within 2e-8, OpenUSD's own orient
  evaluation loses smaller rotations; ``float`` or ``source``: 1e-3, as
  OpenUSD evaluates a quatf orient up to 4.9e-4 rad off; or a refusal as
  below), or
* exits 2 with exactly one ``keybake: error: in.usda: /W/P …`` line (no
  traceback, no internal error) naming a bad op when there is one, and no
  output file or temporary left behind; ``inspect`` refuses too.

A refusal is itself a failure when every op is well typed and OpenUSD's
matrices are finite, affine and well conditioned at every key.

The suite runs a bounded, derandomized set (see tests/conftest.py).
Explore with::

    KEYBAKE_HYPOTHESIS_RANDOM=1 KEYBAKE_USD_FUZZ_EXAMPLES=3000 \\
        python -m pytest -q -p no:cacheprovider tests/test_usd_fuzz.py

Cases found that way are kept as ``@example``.  What exploration found
(each fixed or, for OpenUSD's own limits, documented in docs/usd.md):
an ``!invert!`` op OpenUSD cannot invert gave an internal error (now a
refusal naming prim, op and time); a half rotate op baked with
``--precision source`` into a ``quath`` orient that OpenUSD evaluates as no
rotation below 2.5 degrees (now ``quatf``); OpenUSD's orient evaluation
loses rotations below ~3e-8 rad (quatd) and is up to 4.9e-4 rad off
(quatf).  Long runs on the final strategies (all passing)::

    KEYBAKE_HYPOTHESIS_RANDOM=1 KEYBAKE_USD_FUZZ_EXAMPLES=3000 ... -k op_stacks   # commit aa2e25c, 6 min 14 s
    KEYBAKE_HYPOTHESIS_RANDOM=1 KEYBAKE_USD_FUZZ_EXAMPLES=2000 ... -k op_stacks   # with precisions, 3 min 50 s
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdUtils, Vt
from scipy.spatial.transform import Rotation

from errorcases import run_cli, temp_leftovers

EXAMPLES = int(os.environ.get("KEYBAKE_USD_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))

TIMES = (0.0, 1.0, 2.5, 4.0, 10.0)
VEC3 = ("double3", "float3", "half3")
SCALAR = ("double", "float", "half")
RIGHT = {
    **{k: VEC3 for k in ("translate", "scale", "rotateXYZ", "rotateXZY", "rotateYXZ", "rotateYZX", "rotateZXY",
                         "rotateZYX")},
    **{k: SCALAR for k in ("translateX", "translateY", "translateZ", "scaleX", "scaleY", "scaleZ", "rotateX",
                           "rotateY", "rotateZ")},
    "orient": ("quatd", "quatf", "quath"),
    "transform": ("matrix4d",),
}
WRONG = ("int", "string", "token", "bool", "float2", "double2", "float4", "int3", "quatf", "matrix3d", "matrix4d",
         "double", "double3", "quatd", "float[]", "double3[]")
KINDS = tuple(RIGHT) + ("bogus",)
SUFFIXES = ("", "", "pivot", "a", "b:c")


# -- values of every type the strategy authors ----------------------------------------------------------

finite = st.floats(-6.0, 6.0, allow_nan=False, width=32)
angle = st.floats(-400.0, 400.0, allow_nan=False, width=32)
special = st.sampled_from([0.0, 1e-9, -1.0, 1.0, 1e5, float("nan"), float("inf")])


def _number(kind):
    base = angle if kind.startswith("rotate") else finite
    return st.one_of(base, base, base, base, base, base, special)


def _matrix(draw):
    """A row-vector GfMatrix4d: rotation·scale (maybe sheared), translation, rarely projective."""
    rot = Rotation.from_rotvec(np.array(draw(st.tuples(finite, finite, finite)), dtype=float) / 2).as_matrix()
    m = np.eye(4)
    m[:3, :3] = rot * np.array(draw(st.tuples(*[st.sampled_from([1.0, 2.0, -1.0, 0.5, 0.0])] * 3)))
    if draw(st.booleans()):
        m[:3, :3] = m[:3, :3] @ np.array([[1, draw(finite) / 6, 0], [0, 1, 0], [0, 0, 1]])
    m[:3, 3] = draw(st.tuples(finite, finite, finite))
    if draw(st.integers(0, 9)) == 0:
        m[3, :3] = (0.0, 0.5, 0.0)  # projective (column-vector form: last row not 0 0 0 1)
    return Gf.Matrix4d(*m.T.flatten().tolist())


@st.composite
def value_of(draw, type_name: str, kind: str):
    """A Python value OpenUSD accepts for an attribute of ``type_name``."""
    scalar = draw(_number(kind))
    if type_name in ("double", "float", "half"):
        return scalar
    if type_name in ("double3", "float3", "half3"):
        return {"double3": Gf.Vec3d, "float3": Gf.Vec3f, "half3": Gf.Vec3h}[type_name](
            scalar, draw(_number(kind)), draw(_number(kind)))
    if type_name in ("quatd", "quatf", "quath"):
        q = draw(st.tuples(finite, finite, finite, finite))
        if draw(st.integers(0, 12)) == 0:
            q = (0.0, 0.0, 0.0, 0.0)
        return {"quatd": Gf.Quatd, "quatf": Gf.Quatf, "quath": Gf.Quath}[type_name](*q)
    if type_name == "matrix4d":
        return _matrix(draw)
    return {"int": 3, "string": "ten", "token": "x", "bool": True, "float2": Gf.Vec2f(1, 2),
            "double2": Gf.Vec2d(1, 2), "float4": Gf.Vec4f(1, 0, 0, 0), "int3": Gf.Vec3i(1, 2, 3),
            "matrix3d": Gf.Matrix3d(1), "float[]": Vt.FloatArray([1.0, 2.0]),
            "double3[]": Vt.Vec3dArray([Gf.Vec3d(1, 2, 3)])}[type_name]


@dataclass
class Op:
    kind: str
    suffix: str
    type_name: str
    default: object = None
    samples: dict = field(default_factory=dict)  # time -> value, or None for a value block
    authored: bool = True  # False: named in xformOpOrder but no attribute
    listed: bool = True  # False: an attribute that xformOpOrder does not name
    inverse: bool = False
    with_partner: bool = False  # also list the !invert! partner (pivot pattern)

    @property
    def name(self) -> str:
        return f"xformOp:{self.kind}" + (f":{self.suffix}" if self.suffix else "")

    @property
    def well_typed(self) -> bool:
        return self.kind in RIGHT and self.type_name in RIGHT[self.kind]


@st.composite
def ops_strategy(draw):
    kind = draw(st.sampled_from(KINDS))
    right = RIGHT.get(kind, ("double3",))
    type_name = draw(st.sampled_from(right)) if draw(st.integers(0, 5)) else draw(st.sampled_from(WRONG))
    op = Op(kind=kind, suffix=draw(st.sampled_from(SUFFIXES)), type_name=type_name)
    if draw(st.integers(0, 3)) == 0:
        op.default = draw(value_of(type_name, kind))
    for t in draw(st.lists(st.sampled_from(TIMES), unique=True, max_size=4)):
        op.samples[t] = None if draw(st.integers(0, 7)) == 0 else draw(value_of(type_name, kind))
    op.authored = draw(st.integers(0, 15)) > 0
    op.listed = draw(st.integers(0, 15)) > 0
    op.inverse = draw(st.integers(0, 9)) == 0
    op.with_partner = draw(st.integers(0, 5)) == 0
    return op


@dataclass
class Stack:
    ops: list
    reset: int | None  # index in xformOpOrder of !resetXformStack!, or None
    duplicate: bool  # one op listed twice
    precision: str = "double"  # of the .usda overlay written

    def order(self) -> list[str]:
        order = []
        for op in self.ops:
            if op.listed:
                order.append(("!invert!" if op.inverse else "") + op.name)
        for op in self.ops:
            if op.listed and op.with_partner:
                order.append(("" if op.inverse else "!invert!") + op.name)
        if self.duplicate and order:
            order.append(order[0])
        if self.reset is not None:
            order.insert(min(self.reset, len(order)), "!resetXformStack!")
        return order


@st.composite
def stacks(draw):
    ops = draw(st.lists(ops_strategy(), min_size=1, max_size=5, unique_by=lambda o: o.name))
    reset = draw(st.sampled_from([None, None, None, 0, 0, 1, 3]))
    return Stack(ops=ops, reset=reset, duplicate=draw(st.integers(0, 12)) == 0,
                 precision=draw(st.sampled_from(["double", "double", "float", "source"])))


# -- the stage and the oracle ----------------------------------------------------------------------------

def write_stage(stack: Stack, path: str) -> None:
    stage = Usd.Stage.CreateNew(path)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(10)
    parent = UsdGeom.Xform.Define(stage, "/W")
    parent.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    prim = UsdGeom.Xform.Define(stage, "/W/P").GetPrim()
    for op in stack.ops:
        if not op.authored:
            continue
        attr = prim.CreateAttribute(op.name, Sdf.ValueTypeNames.Find(op.type_name))
        if op.default is not None:
            attr.Set(op.default)
        for t, v in op.samples.items():
            attr.Set(Sdf.ValueBlock() if v is None else v, Usd.TimeCode(t))
    prim.CreateAttribute("xformOpOrder", Sdf.ValueTypeNames.TokenArray, variability=Sdf.VariabilityUniform).Set(
        Vt.TokenArray(stack.order()))
    stage.GetRootLayer().Save()


def key_times(stack: Stack) -> list[float]:
    """The union of the sample times of the authored ops that xformOpOrder names after its last
    ``!resetXformStack!`` (OpenUSD ignores the ops before it)."""
    order = stack.order()
    after = order[len(order) - order[::-1].index("!resetXformStack!"):] if "!resetXformStack!" in order else order
    names = {name.replace("!invert!", "") for name in after}
    return sorted({t for op in stack.ops if op.authored and op.name in names for t in op.samples})


def usd_matrices(path, prim_path, times, world=False):
    """OpenUSD's (column-vector) local or world matrices at ``times``, or None if OpenUSD raises an error."""
    delegate = UsdUtils.CoalescingDiagnosticDelegate()  # OpenUSD's warnings are not the oracle's business
    try:
        stage = Usd.Stage.Open(path)
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim_path))
        out = []
        for t in times:
            tc = Usd.TimeCode(t)
            m = xf.ComputeLocalToWorldTransform(tc) if world else xf.GetLocalTransformation(tc)
            out.append(np.array(m, dtype=float).T)
        return out
    except Tf.ErrorException:
        return None
    finally:
        delegate.TakeUncoalescedDiagnostics()


def _sheared(m) -> bool:
    a = m[:3, :3]
    gram = a.T @ a
    off = gram - np.diag(np.diag(gram))
    return bool(np.max(np.abs(off)) > 1e-9 * max(1.0, np.max(np.abs(gram))))


def _nice(m) -> bool:
    """Finite, affine and well conditioned: keybake has no reason to refuse it."""
    if not np.all(np.isfinite(m)) or np.max(np.abs(m[3] - (0, 0, 0, 1))) > 1e-12:
        return False
    s = np.linalg.svd(m[:3, :3], compute_uv=False)
    return bool(s[-1] > 1e-6 * max(1.0, s[0]) and s[0] < 1e6)


def baked_matrices(doc) -> tuple[list, list]:
    (track,) = doc["tracks"]
    assert track["name"] == "/W/P"
    out = []
    for t, r, s in zip(track["translation"], track["rotation"], track["scale"]):
        w, x, y, z = r
        assert abs(math.sqrt(w * w + x * x + y * y + z * z) - 1) < 1e-12
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix() * np.asarray(s, dtype=float)
        m[:3, 3] = t
        out.append(m)
    return track["times"], out


#: OpenUSD turns an orient quaternion into a matrix through the angle 2·acos(w): below ~3e-8 rad a
#: rotation is lost (w rounds to 1), so a written orient is only that close (docs/usd.md, precision limits).
ORIENT_FLOOR = 2e-8


def assert_close(got, want, what, tol=1e-9):
    scale = max(1.0, float(np.max(np.abs(want))))
    err = float(np.max(np.abs(got - want)))
    assert err <= tol * scale, f"{what}: bake departs from OpenUSD by {err:g}\n{got}\n{want}"


def bad_ops(stack: Stack) -> list[str]:
    """Ops xformOpOrder names whose type OpenUSD does not know, or whose attribute has a wrong value type."""
    return [op.name for op in stack.ops
            if op.listed and (op.kind not in RIGHT or (op.authored and not op.well_typed))]


def assert_refusal(result, stack: Stack, out_dir: str, out: str) -> str:
    assert "Traceback" not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("keybake: error:")]
    others = [line for line in result.stderr.splitlines() if not line.startswith(("keybake: error:",
                                                                                   "keybake: warning:"))]
    assert len(errors) == 1 and not others, result.stderr
    line = errors[0]
    assert "internal error" not in line, line
    assert line.startswith("keybake: error: in.usda: "), line
    assert "/W/P" in line, line
    bad = bad_ops(stack)
    if bad:
        assert any(name in line for name in bad), line
    assert not os.path.exists(os.path.join(out_dir, out)), f"{out} written by a failed run"
    assert temp_leftovers(out_dir) == []
    return line


def check_stack(stack: Stack) -> None:
    folder = tempfile.mkdtemp(prefix="keybake-usd-fuzz-")
    try:
        _check_stack(stack, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _check_stack(stack: Stack, folder: str) -> None:
    src = os.path.join(folder, "in.usda")
    write_stage(stack, src)
    times = key_times(stack)
    sample_at = ",".join(repr(t) for t in (times or [0.0]))
    want = usd_matrices(src, "/W/P", times)  # None: OpenUSD itself raises an error
    typed = not bad_ops(stack)
    # OpenUSD may fail between keys only (a lerped matrix under !invert! passing through singular): the fidelity
    # check of inspect and of the default method evaluates there and refuses, naming prim, op and time
    between = [(a + b) / 2 for a, b in zip(times, times[1:])]
    playable = usd_matrices(src, "/W/P", between) is not None
    inspect = run_cli(["inspect", "in.usda"], cwd=folder)
    if inspect.code != 0 and want is not None and not playable:
        assert_refusal(inspect, stack, folder, "out.json")
        return
    for method in ("source", None):
        extra = ["--method", method] if method else []
        result = run_cli(["resample", "in.usda", "-o", "out.json", "--times", sample_at, "--allow-empty", *extra],
                         cwd=folder)
        if result.code != 0:
            line = assert_refusal(result, stack, folder, "out.json")
            assert inspect.code == 2, f"resample refused ({line}) but inspect exited {inspect.code}"
            good = typed and times and want is not None and playable and all(_nice(m) for m in want)
            assert not good, f"refused a good stack: {line}"
            return
        assert want is not None, "baked a stack OpenUSD cannot evaluate"
        assert inspect.code == 0, inspect.stderr
        with open(os.path.join(folder, "out.json"), encoding="utf-8") as f:
            doc = json.load(f)
        if not times:
            assert doc["tracks"] == [], doc["tracks"]
            return
        got_times, got = baked_matrices(doc)
        assert got_times == times
        sheared = [_sheared(m) for m in want]
        if any(sheared):
            assert "shear dropped" in result.stderr and "/W/P" in result.stderr, result.stderr
        for t, g, w, s in zip(times, got, want, sheared):
            if not s:
                assert_close(g, w, f"--method {method or 'default'} at {t}")
        os.remove(os.path.join(folder, "out.json"))
    if any(_sheared(m) for m in want):
        return
    result = run_cli(["resample", "in.usda", "-o", "out.usda", "--times", sample_at, "--method", "source",
                      "--precision", stack.precision], cwd=folder)
    if result.code != 0 and stack.precision != "double":  # e.g. a value beyond float
        assert_refusal(result, stack, folder, "out.usda")
        return
    assert result.code == 0, result.stderr
    out = os.path.join(folder, "out.usda")
    # double: OpenUSD's orient evaluation (ORIENT_FLOOR); float: a quatf orient is evaluated through the float
    # real part, up to 4.9e-4 rad off near identity (docs/usd.md; found by this test at 0.0625 degrees)
    tol = ORIENT_FLOOR if stack.precision == "double" else 1e-3
    for world in (False, True):
        for t, g, w in zip(times, usd_matrices(out, "/W/P", times, world), usd_matrices(src, "/W/P", times, world)):
            assert_close(g, w, f"the .usda overlay's {'world' if world else 'local'} transform at {t}", tol)


@FUZZ
@given(stack=stacks())
# found by exploration: a 1e-9 rad rotation, which OpenUSD's orient evaluation of the overlay drops
@example(stack=Stack(ops=[Op(kind="rotateX", suffix="", type_name="double", default=0.0,
                             samples={0.0: 5.960464477539063e-08}, inverse=True, with_partner=True)],
                     reset=None, duplicate=True))
# found by exploration: every op before a trailing !resetXformStack!, so nothing is animated
@example(stack=Stack(ops=[Op(kind="translate", suffix="", type_name="double3", default=Gf.Vec3d(0, 0, 0),
                             samples={0.0: None}, inverse=True, with_partner=True)], reset=3, duplicate=True))
# a quatf orient under float evaluation, an op listed but never authored, a wrong type
@example(stack=Stack(ops=[Op(kind="rotateXYZ", suffix="", type_name="float3", samples={0.0: Gf.Vec3f(0, 0, 1)},
                             inverse=True, with_partner=True)], reset=None, duplicate=True))
@example(stack=Stack(ops=[Op(kind="rotateYZX", suffix="", type_name="float3", authored=False),
                          Op(kind="scale", suffix="pivot", type_name="int", samples={1.0: 3}, with_partner=True)],
                     reset=0, duplicate=False))
# found by exploration: a singular matrix under its !invert! partner gave an internal error (OpenUSD raises)
@example(stack=Stack(ops=[Op(kind="orient", suffix="", type_name="quatd", samples={4.0: None}, with_partner=True),
                          Op(kind="transform", suffix="", type_name="matrix4d", with_partner=True,
                             samples={0.0: Gf.Matrix4d(-0.98, 0.17, -0.13, 0, -0.07, 0.3, -0.98, 0, 0, 0, 0, 0,
                                                       0, 4.37, 4.85, 1)})],
                     reset=0, duplicate=False))
# found by exploration: an unknown op type listed but never authored is refused by its name
@example(stack=Stack(ops=[Op(kind="translate", suffix="", type_name="int", default=3, authored=False, listed=False,
                             inverse=True, with_partner=True),
                          Op(kind="bogus", suffix="", type_name="double3", authored=False, inverse=True)],
                     reset=None, duplicate=False))
# found by exploration: 0.0625 degrees written as a quatf orient, which OpenUSD evaluates as 0.056
@example(stack=Stack(ops=[Op(kind="rotateX", suffix="", type_name="double", default=0.0, samples={0.0: 0.0625},
                             inverse=True, with_partner=True)], reset=None, duplicate=True, precision="float"))
# found by exploration: a half rotateX of 1 degree written (precision source) as a quath orient: identity
@example(stack=Stack(ops=[Op(kind="rotateX", suffix="", type_name="half", samples={0.0: -1.0}, inverse=True,
                             with_partner=True)], reset=None, duplicate=True, precision="source"))
# found by exploration: an inverted matrix lerped through singular between keys (only there)
@example(stack=Stack(ops=[Op(kind="translate", suffix="", type_name="int", authored=False, inverse=True,
                             with_partner=True),
                          Op(kind="transform", suffix="", type_name="matrix4d", inverse=True, with_partner=True,
                             samples={0.0: None, 1.0: Gf.Matrix4d(1, 0, 0, 0, 0, 1, 0, 0.5, 0, 0, 1, 0, 0, 0, 0, 1),
                                      2.5: Gf.Matrix4d(1, 0, 0, 0, 0, 1, 0, 0.5, 0, 0, -1, 0, 0, 0, 0, 1)})],
                     reset=None, duplicate=True))
# found by exploration after usdread's numpy composer landed: T(NaN)^-1, an unauthored op, T(NaN) baked as
# identity (OpenUSD pairs op and inverse by their places in xformOpOrder, so its matrix is NaN: refused)
@example(stack=Stack(ops=[Op(kind="scale", suffix="", type_name="int", default=3, authored=False, inverse=True,
                             with_partner=True),
                          Op(kind="translate", suffix="", type_name="double3", default=Gf.Vec3d(0, 0, 0),
                             samples={0.0: Gf.Vec3d(0, 0, float("nan"))}, inverse=True, with_partner=True)],
                     reset=None, duplicate=True))
def test_fuzz_usd_op_stacks(stack):
    check_stack(stack)


_INVERTED = """#usda 1.0
def Xform "W"
{
    def Xform "P"
    {
        matrix4d xformOp:transform.timeSamples = {
            0: ( (A, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 4, 4, 1) ),
            10: ( (-1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 4, 4, 1) ) }
        uniform token[] xformOpOrder = ["!invert!xformOp:transform"]
    }
}
"""


def test_an_inverted_op_singular_at_a_key_is_refused_with_prim_op_and_time(tmp_path):
    """Found by the fuzz test: OpenUSD raises for it, which was an internal error."""
    from errorcases import assert_one_error

    (tmp_path / "in.usda").write_text(_INVERTED.replace("A", "0"))
    for args in (["inspect", "in.usda"], ["resample", "in.usda", "-o", "out.json"]):
        assert_one_error(run_cli(args, cwd=str(tmp_path)),
                         "keybake: error: in.usda: /W/P: !invert!xformOp:transform t=0: expected an invertible value")
    assert not os.path.exists(tmp_path / "out.json")


def test_an_inverted_op_singular_between_keys_is_refused_by_the_source_method(tmp_path):
    """1 -> -1 on x: OpenUSD's own lerp of the matrix is singular at t = 5, where --method source evaluates."""
    from errorcases import assert_one_error

    (tmp_path / "in.usda").write_text(_INVERTED.replace("A", "1"))
    ok = run_cli(["resample", "in.usda", "-o", "keys.json", "--times", "0,10", "--method", "source"],
                 cwd=str(tmp_path))
    assert ok.code == 0, ok.stderr
    result = run_cli(["resample", "in.usda", "-o", "out.json", "--times", "0,5,10", "--method", "source"],
                     cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: in.usda: /W/P: !invert!xformOp:transform t=5: ")
    assert not os.path.exists(tmp_path / "out.json")


def test_half_angles_are_not_written_as_a_quath_orient(tmp_path):
    """Found by the fuzz test: ``half xformOp:rotateX`` at 1 degree baked (``--precision source``, the default)
    into a ``quath`` orient, which OpenUSD evaluates as no rotation at all (20 degrees as 19.96)."""
    (tmp_path / "in.usda").write_text("""#usda 1.0
def Xform "W"
{
    def Xform "P"
    {
        half xformOp:rotateX.timeSamples = { 0: 1, 10: 20 }
        uniform token[] xformOpOrder = ["xformOp:rotateX", "xformOp:translate"]
        double3 xformOp:translate = (1, 0, 0)
    }
}
""")
    result = run_cli(["resample", "in.usda", "-o", "out.usda", "--times", "0,10"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    src, out = str(tmp_path / "in.usda"), str(tmp_path / "out.usda")
    for got, want in zip(usd_matrices(out, "/W/P", [0, 10]), usd_matrices(src, "/W/P", [0, 10])):
        assert_close(got, want, "the overlay of a half rotateX", 1e-5)  # quatf: OpenUSD's float evaluation
