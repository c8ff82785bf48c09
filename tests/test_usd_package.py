"""The keybake.formats.usd package: a cheap declaration, one text emitter for every value type.

Oracles: OpenUSD's own ``.usda`` parser (``Sdf.Layer.ImportFromString``)
for the emitted text, numpy's own float32/float16 rounding for the values it
must parse back to, and ``inspect`` of the writer for the declared options.
"""
from __future__ import annotations

import inspect
import subprocess
import sys

import numpy as np
import pytest
from pxr import Gf, Sdf

from keybake.errors import KeybakeError
from keybake.formats import FORMATS, format_for
from keybake.formats.usd import FORMAT, PRECISIONS, USD_LAYOUTS, USD_OPS
from keybake.formats.usd.text import time_samples
from keybake.formats.usd.write import write_usd
from keybake.model import Animation, Track


def parse(block: str, kind: str = "Xform") -> Sdf.Layer:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(f'#usda 1.0\n\ndef {kind} "P"\n{{\n{block}}}\n'), block[:300]
    return layer


def samples(layer, name):
    path = Sdf.Path("/P").AppendProperty(name)
    return {t: layer.QueryTimeSample(path, t) for t in layer.ListTimeSamplesForPath(path)}


def _values(rng, shape):
    return rng.normal(size=shape) * 10.0 ** rng.integers(-3, 3, shape)


def test_importing_keybake_does_not_import_pxr():
    code = "import sys, keybake, keybake.formats.usd; keybake.formats.format_for('a.usdc'); print('pxr' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_usd_is_registered_once_with_its_declared_options():
    assert FORMATS["usd"] is FORMAT and format_for("x.usdz") is FORMAT and format_for("x.json").name == "json"
    declared = {o.name: (o.default, o.choices) for o in FORMAT.writer_options}
    assert declared == {"usd_layout": ("overlay", USD_LAYOUTS), "usd_ops": ("trs", USD_OPS),
                        "precision": ("source", PRECISIONS), "sparse": (False, None),
                        "constant_tol": (1e-12, None)}
    params = inspect.signature(write_usd).parameters
    keyword = {n: p.default for n, p in params.items() if p.kind is p.KEYWORD_ONLY and n != "final_path"}
    assert keyword == {n: d for n, (d, _) in declared.items()}
    assert not any(p.kind is p.VAR_KEYWORD for p in params.values())


def test_writer_refuses_options_it_does_not_declare(tmp_path):
    anim = Animation(tracks=[Track("/A", [0.0, 1.0])])
    with pytest.raises(TypeError, match="gltf_embed"):
        FORMAT.write(anim, str(tmp_path / "a.usda"), final_path=str(tmp_path / "a.usda"), gltf_embed=True)
    with pytest.raises(KeybakeError, match="expected one of trs, matrix, euler, got 'quat'") as e:
        FORMAT.write(anim, str(tmp_path / "a.usda"), final_path=str(tmp_path / "a.usda"), usd_ops="quat")
    assert e.value.param == "usd_ops"  # a library parameter; the CLI prints it as --usd-ops


@pytest.mark.parametrize("kind,precision,dtype,width", [
    ("float3", "float", np.float32, 3), ("quatf", "float", np.float32, 4), ("float", "float", np.float32, 1),
    ("half3", "half", np.float16, 3), ("double3", "double", np.float64, 3)])
def test_tuples_parse_back_as_the_rounded_values(kind, precision, dtype, width):
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(-10, 1000, 30))
    values = _values(rng, (30, width))
    if width == 1:
        values = values[:, 0]
    got = samples(parse(time_samples(kind, "v", times, values, "    ", precision)), "v")
    assert sorted(got) == times.tolist()
    expected = values.astype(dtype).astype(np.float64)
    for t, row in zip(times.tolist(), expected.tolist()):
        v = got[t]
        if kind.startswith("quat"):
            assert [v.GetReal(), *v.GetImaginary()] == row
        elif width == 1:
            assert v == row
        else:
            assert list(v) == row


def test_matrix_parses_back_exactly_row_by_row():
    rng = np.random.default_rng(4)
    times = np.arange(6.0) * 0.4
    m = _values(rng, (6, 4, 4))
    got = samples(parse(time_samples("matrix4d", "xformOp:transform", times, m, "    ")), "xformOp:transform")
    for t, mat in zip(times.tolist(), m):
        assert isinstance(got[t], Gf.Matrix4d)
        assert np.array(got[t]).tolist() == mat.tolist()  # Gf rows are the text's rows


@pytest.mark.parametrize("kind,precision,dtype,width", [
    ("float3[]", "float", np.float32, 3), ("quatf[]", "float", np.float32, 4), ("half3[]", "half", np.float16, 3)])
def test_arrays_of_tuples_parse_back(kind, precision, dtype, width):
    rng = np.random.default_rng(5)
    times = np.array([0.0, 0.5, 7.25])
    values = _values(rng, (3, 5, width))
    got = samples(parse(time_samples(kind, "a", times, values, "    ", precision), "SkelAnimation"), "a")
    expected = values.astype(dtype).astype(np.float64)
    for t, arr in zip(times.tolist(), expected):
        if kind.startswith("quat"):
            assert [[q.GetReal(), *q.GetImaginary()] for q in got[t]] == arr.tolist()
        else:
            assert [list(v) for v in got[t]] == arr.tolist()


def test_one_joint_array_and_bad_shapes():
    got = samples(parse(time_samples("float3[]", "a", [2.0], [[[1.0, 2.0, 3.0]]], "", "float"), "SkelAnimation"), "a")
    assert [list(v) for v in got[2.0]] == [[1.0, 2.0, 3.0]]
    with pytest.raises(KeybakeError):
        time_samples("float3[]", "a", [0.0], [[1.0, 2.0, 3.0]], "", "float")  # an array type needs (n, J, k)
    with pytest.raises(KeybakeError):
        time_samples("half3[]", "a", [0.0], [[[np.inf, 0.0, 0.0]]], "", "half")
    with pytest.raises(KeybakeError, match="half can hold"):
        time_samples("half3[]", "a", [0.0], [[[1e6, 0.0, 0.0]]], "", "half")  # would overflow to inf
