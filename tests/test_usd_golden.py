"""Golden baked USD outputs: re-bake every case of fixtures/usd/golden/cases.json
and compare with the checked-in golden BYTE FOR BYTE; on a difference, the
readable report comes from a numeric comparison of both layers parsed with pxr.

Regenerate every golden file, JSON and USD, with ``python -m pytest --update-golden``
(tests/goldens.py builds them).
The same cases are checked against OpenUSD's own evaluation of the inputs in
tests/test_usd_e2e.py (``test_golden_case_matches_oracle``), so a wrong
golden cannot pass here silently.
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from pxr import Gf, Sdf

from goldens import bake_usd_case, platform_differences
from usdhelpers import GOLDEN, load_cases

CASES = load_cases()
#: Absolute tolerance by scalar type of the authored value.
TOL = {"double": 1e-9, "float": 1e-6, "half": 1e-3}
_SCALAR = {"double": "double", "float": "float", "half": "half", "matrix4d": "double", "quatd": "double",
           "quatf": "float", "quath": "half"}
LAYER_FIELDS = ("timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode", "defaultPrim",
                "upAxis", "metersPerUnit")


def _scalar_type(type_name) -> str:
    base = str(type_name.scalarType).rstrip("[]")
    return _SCALAR.get(base.rstrip("0123456789"), "double")


def _numeric(value) -> np.ndarray:
    """Any Vt/Gf value (array, vector, quaternion, matrix, scalar) as a flat float array, real first for quats."""
    if isinstance(value, (Gf.Quatd, Gf.Quatf, Gf.Quath)):
        return np.array([value.GetReal(), *value.GetImaginary()], dtype=float)
    try:
        if len(value) and isinstance(value[0], (Gf.Quatd, Gf.Quatf, Gf.Quath)):
            return np.concatenate([_numeric(q) for q in value])
    except TypeError:
        pass
    return np.asarray(value, dtype=float).reshape(-1)


def _collect(layer: Sdf.Layer) -> dict:
    """{(prim path, attribute name): spec} for every attribute spec of the layer."""
    out = {}

    def visit(path):
        if path.IsPropertyPath():
            spec = layer.GetPropertyAtPath(path)
            if isinstance(spec, Sdf.AttributeSpec):
                out[(str(path.GetPrimPath()), path.name)] = spec

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return out


def _prims(layer: Sdf.Layer) -> dict:
    out = {}
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: out.__setitem__(str(p), layer.GetPrimAtPath(p)) if p.IsPrimPath() else None)
    return {k: (v.specifier, v.typeName) for k, v in out.items()}


def compare_layers(expected_path: str, got_path: str) -> list:
    """Readable differences between two baked layers (empty = same within tolerance)."""
    exp, got = Sdf.Layer.FindOrOpen(expected_path), Sdf.Layer.FindOrOpen(got_path)
    diffs = []
    for field in LAYER_FIELDS:
        a, b = exp.pseudoRoot.GetInfo(field), got.pseudoRoot.GetInfo(field)
        if a != b:
            diffs.append(f"layer metadata {field}: expected {a!r}, got {b!r}")
    if list(exp.subLayerPaths) != list(got.subLayerPaths):
        diffs.append(f"subLayers: expected {list(exp.subLayerPaths)}, got {list(got.subLayerPaths)}")
    pe, pg = _prims(exp), _prims(got)
    for path in sorted(set(pe) | set(pg)):
        if pe.get(path) != pg.get(path):
            diffs.append(f"prim {path}: expected {pe.get(path)}, got {pg.get(path)}")
    ae, ag = _collect(exp), _collect(got)
    for key in sorted(set(ae) | set(ag)):
        prim, name = key
        if key not in ag or key not in ae:
            diffs.append(f"{prim} {name}: {'missing' if key not in ag else 'unexpected'}")
            continue
        a, b = ae[key], ag[key]
        if a.typeName != b.typeName:
            diffs.append(f"{prim} {name}: type expected {a.typeName}, got {b.typeName}")
            continue
        if a.HasDefaultValue() or b.HasDefaultValue():
            da, db = a.default, b.default
            if str(a.typeName).startswith(("token", "string")):
                if list(da) != list(db):
                    diffs.append(f"{prim} {name}: default expected {list(da)}, got {list(db)}")
            elif not np.allclose(_numeric(da), _numeric(db), rtol=0, atol=TOL[_scalar_type(a.typeName)]):
                diffs.append(f"{prim} {name}: default expected {da}, got {db}")
        te, tg = exp.ListTimeSamplesForPath(a.path), got.ListTimeSamplesForPath(b.path)
        if list(te) != list(tg):
            only_e = sorted(set(te) - set(tg))[:5]
            only_g = sorted(set(tg) - set(te))[:5]
            diffs.append(f"{prim} {name}: sample times differ ({len(te)} expected, {len(tg)} got; "
                         f"only expected {only_e}, only got {only_g})")
            continue
        tol = TOL[_scalar_type(a.typeName)]
        bad = 0
        for t in te:
            ve = _numeric(exp.QueryTimeSample(a.path, t))
            vg = _numeric(got.QueryTimeSample(b.path, t))
            if ve.shape != vg.shape or not np.allclose(ve, vg, rtol=0, atol=tol):
                bad += 1
                if bad <= 3:
                    err = np.max(np.abs(ve - vg)) if ve.shape == vg.shape else "shape"
                    diffs.append(f"{prim} {name} t={t!r}: expected {ve.tolist()}, got {vg.tolist()} "
                                 f"(max error {err}, tol {tol:g})")
        if bad > 3:
            diffs.append(f"{prim} {name}: ... {bad} samples differ in all")
    return diffs


@pytest.mark.parametrize("case", sorted(CASES))
def test_rebake_matches_golden(tmp_path, case):
    golden = os.path.join(GOLDEN, f"{case}.usda")
    assert os.path.exists(golden), f"missing golden {golden}: run python -m pytest --update-golden"
    out = tmp_path / f"{case}.usda"
    bake_usd_case(case, out)
    got, expected = out.read_bytes(), open(golden, "rb").read()
    if got == expected:
        return
    diffs = compare_layers(golden, str(out))
    if platform_differences() and not diffs:
        pytest.skip(f"{case}: same values within tolerance but not the same last digits on this platform "
                    f"({'; '.join(platform_differences())}); see fixtures/golden/platform.json")
    raise AssertionError(f"{case} differs from its committed golden bytes (python -m pytest --update-golden "
                         "regenerates; read the diff):\n" + "\n".join(diffs or ["(values agree within the tolerances; only last digits or spelling differ)"]))


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_is_portable(case):
    """Goldens are delta layers: no sublayer, no absolute path of the machine that made them."""
    layer = Sdf.Layer.FindOrOpen(os.path.join(GOLDEN, f"{case}.usda"))
    assert list(layer.subLayerPaths) == []
    text = layer.ExportToString()
    assert "/work/" not in text and "/tmp/" not in text and "/home/" not in text


def test_compare_layers_reports_a_perturbed_sample(tmp_path):
    """The comparison itself catches a tiny numeric change and names prim, attribute and time."""
    golden = os.path.join(GOLDEN, "pivot.usda")
    layer = Sdf.Layer.FindOrOpen(golden)
    copy = Sdf.Layer.CreateAnonymous(".usda")
    copy.TransferContent(layer)
    path = Sdf.Path("/World/Door.xformOp:translate")
    v = copy.QueryTimeSample(path, 12.0)
    copy.SetTimeSample(path, 12.0, Gf.Vec3d(v[0] + 1e-7, v[1], v[2]))
    out = str(tmp_path / "perturbed.usda")
    copy.Export(out)
    diffs = compare_layers(golden, out)
    assert len(diffs) == 1 and "/World/Door xformOp:translate t=12.0" in diffs[0], diffs
    assert compare_layers(golden, golden) == []
