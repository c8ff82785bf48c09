"""``.usdc`` output is built through the Sdf API (:mod:`keybake.formats.usd.layer`), ``.usda`` is text.

The two routes must hold the same layer.  OpenUSD is the judge: it parses
the ``.usda`` text (whose bytes the goldens pin, and whose values
tests/test_usd_e2e.py checks against OpenUSD's evaluation of the inputs)
and exports it as crate itself (the route before, and the floor of
bench/usd_write.py); keybake's ``.usdc`` must print (OpenUSD's own
``ExportToString``) exactly as that crate does.  Not the text itself:
OpenUSD's crate writer shares one stored value between samples that compare
equal, so a ``-0`` can come back as ``0`` (or the reverse) whichever route
built the layer.  Values are also checked against numpy's rounding to each
precision (float32, float16).
"""
from __future__ import annotations

import importlib
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pxr import Sdf, Usd

import keybake
from goldens import bake_usd_case
from helpers import tracks_strategy
from usdhelpers import GOLDEN, fx, load_cases

_write = importlib.import_module("keybake.formats.usd.write")
CASES = load_cases()


def printed(path) -> str:
    """OpenUSD's own ``.usda`` printout of the layer at ``path``."""
    return Sdf.Layer.OpenAsAnonymous(str(path)).ExportToString()


def openusd_crate(usda, tmp) -> str:
    """:func:`printed` of the crate OpenUSD itself exports from the ``.usda`` text at ``usda``."""
    out = os.path.join(str(tmp), "openusd-" + os.path.basename(str(usda))[:-5] + ".usdc")
    assert Sdf.Layer.OpenAsAnonymous(str(usda)).Export(out, args={"format": "usdc"})
    return printed(out)


@pytest.mark.parametrize("case", sorted(CASES))
def test_usdc_of_every_golden_case_holds_what_openusd_parses_from_the_golden_text(tmp_path, case):
    out = tmp_path / f"{case}.usdc"
    bake_usd_case(case, str(out))
    assert open(out, "rb").read(8) == b"PXR-USDC"
    assert printed(out) == openusd_crate(os.path.join(GOLDEN, f"{case}.usda"), tmp_path)


def _anim(tracks):
    return keybake.Animation(tracks=[keybake.Track(name=f"/World/T{i}", times=d["times"], translation=d["translation"],
                                                   rotation=d["rotation"], scale=d["scale"])
                                     for i, d in enumerate(tracks)])


@settings(max_examples=25, deadline=None)
@given(tracks=st.lists(tracks_strategy(min_keys=1, max_keys=5), min_size=1, max_size=3),
       ops=st.sampled_from(["trs", "matrix", "euler"]), precision=st.sampled_from(["double", "float"]),
       sparse=st.booleans(), constant=st.booleans())
def test_usdc_and_usda_hold_the_same_layer(tmp_path_factory, tracks, ops, precision, sparse, constant):
    if constant:  # a sparse bake then writes defaults, or one sample per op
        for d in tracks:
            for k in ("translation", "rotation", "scale"):
                d[k] = np.repeat(d[k][:1], len(d["times"]), axis=0)
    anim = _anim(tracks)
    tmp = tmp_path_factory.mktemp("routes")
    options = dict(usd_ops=ops, precision=precision, sparse=sparse)
    keybake.save(anim, str(tmp / "a.usda"), **options)
    keybake.save(anim, str(tmp / "a.usdc"), **options)
    assert printed(tmp / "a.usdc") == openusd_crate(tmp / "a.usda", tmp)
    if ops == "trs":  # the values themselves, rounded by numpy
        layer = Sdf.Layer.OpenAsAnonymous(str(tmp / "a.usdc"))
        dtype = np.float32 if precision == "float" else np.float64
        for track in anim.tracks:
            spec = layer.GetAttributeAtPath(f"{track.name}.xformOp:translate")
            got = [spec.default] if spec.HasInfo("default") else [layer.QueryTimeSample(spec.path, t)
                                                                  for t in layer.ListTimeSamplesForPath(spec.path)]
            want = track.translation.astype(dtype)[: len(got)]
            np.testing.assert_array_equal(np.array(got, dtype=dtype), want)


HALF_SOURCE = """#usda 1.0
(
    timeCodesPerSecond = 24
    framesPerSecond = 24
)
def Xform "World"
{
    def Xform "Box"
    {
        half3 xformOp:translate.timeSamples = {0: (0, 0, 0), 24: (1.5, -2, 0.333)}
        quath xformOp:orient.timeSamples = {0: (1, 0, 0, 0), 24: (0.7071, 0, 0.7071, 0)}
        half3 xformOp:scale.timeSamples = {0: (1, 1, 1), 24: (2, 0.5, 0.001)}
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:orient", "xformOp:scale"]
    }
}
"""


def test_half_ops_of_the_source_hold_the_same_halves_in_both_routes(tmp_path):
    src = tmp_path / "half.usda"
    src.write_text(HALF_SOURCE)
    baked = keybake.resample(keybake.load(str(src)), fps=48, method="source")
    for ext in (".usda", ".usdc"):
        keybake.save(baked, str(tmp_path / f"h{ext}"), usd_layout="delta")
    assert printed(tmp_path / "h.usdc") == openusd_crate(tmp_path / "h.usda", tmp_path)
    layer = Sdf.Layer.OpenAsAnonymous(str(tmp_path / "h.usdc"))
    spec = layer.GetAttributeAtPath("/World/Box.xformOp:scale")
    assert str(spec.typeName) == "half3"
    track = baked.tracks[0]
    got = np.array([layer.QueryTimeSample(spec.path, t) for t in track.times.tolist()], dtype=np.float64)
    np.testing.assert_array_equal(got, track.scale.astype(np.float16).astype(np.float64))


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
@pytest.mark.parametrize("name", ["trs.usda", "skel.usda", "nested.usda"])
def test_flatten_equals_openusd_flattening_the_bake_text_over_the_source(tmp_path, name, ext):
    """The flatten's session layer is built through the Sdf API; OpenUSD flattening the text route must agree."""
    anim = keybake.resample(keybake.load(fx(name)), fps=30, method="source")
    out = tmp_path / f"flat{ext}"
    keybake.save(anim, str(out), usd_layout="flatten")
    src = _write._source_stage(anim)
    text = b"".join(_write._layer_text(anim, src, "flatten", "trs", "source", None, False, 1e-12)).decode()
    session = Sdf.Layer.CreateAnonymous(".usda")
    assert session.ImportFromString(text)
    want = tmp_path / f"openusd{ext}"
    assert Usd.Stage.Open(src.GetRootLayer(), session).Flatten().Export(str(want))
    assert printed(out) == printed(want)


def test_dot_usd_output_is_crate_and_holds_what_openusd_exports(tmp_path):
    baked = keybake.resample(keybake.load(fx("trs.usda")), fps=30, method="source")
    keybake.save(baked, str(tmp_path / "b.usd"))
    keybake.save(baked, str(tmp_path / "b.usda"))
    assert open(tmp_path / "b.usd", "rb").read(8) == b"PXR-USDC"
    assert printed(tmp_path / "b.usd") == openusd_crate(tmp_path / "b.usda", tmp_path)
