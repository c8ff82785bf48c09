"""glTF writing: the Khronos validator accepts every output; the source asset is
kept; keys, samplers, round trips and the up-axis / units rule."""
from __future__ import annotations

import json
import os
import shutil
import warnings

import numpy as np
import pytest

import keybake
from keybake.errors import KeybakeError, KeybakeWarning
from gltfhelpers import accessor, accessor_bytes, channel_curves, fx, gltf_validator, load_raw, same_rotation, spec_sample  # noqa: F401

FIXTURES = ["samplers.gltf", "hierarchy.glb", "skinned.gltf", "two_clips.gltf", "split.gltf", "morph.gltf",
            "quantized.gltf", "khronos/AnimatedTriangle.gltf"]


def quiet_load(path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KeybakeWarning)
        return keybake.load(path, **options)


def f32(x):
    return np.asarray(x, dtype=np.float32).astype(np.float64)


@pytest.mark.parametrize("name", FIXTURES)
def test_every_output_passes_the_khronos_validator(tmp_path, gltf_validator, name):
    anim = quiet_load(fx(name))
    baked = keybake.resample(anim, fps=60)
    outputs = []
    for label, a in (("read", anim), ("baked", baked), ("nodes", baked.replace(source_path=None))):
        for interp in ("linear", "step", "cubicspline"):
            for ext in (".gltf", ".glb"):
                out = str(tmp_path / f"{label}_{interp}{ext}")
                keybake.save(a, out, gltf_interpolation=interp)
                outputs.append(out)
    gltf_validator.assert_valid(*outputs)


def _node_channels(path):
    """{(node, path): (interp, inputs, outputs)} of the output's TRS channels, parsed independently."""
    return {k: v for k, v in channel_curves(path).items() if k[1] in ("translation", "rotation", "scale")}


@pytest.mark.parametrize("interp, kind", [("linear", "LINEAR"), ("step", "STEP"), ("cubicspline", "CUBICSPLINE")])
def test_written_samplers_play_the_baked_keys(tmp_path, interp, kind):
    """The spec's evaluation of what was written equals the keys at the key times (float32)."""
    anim = keybake.resample(quiet_load(fx("samplers.gltf")), fps=60)
    out = str(tmp_path / f"out{'.glb' if kind == 'STEP' else '.gltf'}")
    keybake.save(anim, out, gltf_interpolation=interp)
    doc, _ = load_raw(out)
    names = {i: n.get("name") for i, n in enumerate(doc["nodes"])}
    channels = _node_channels(out)
    assert {v[0] for v in channels.values()} == {kind}
    for track in anim.tracks:
        node = [i for i, n in names.items() if n == track.name.rsplit("/", 1)[1]][0]
        seconds = f32(track.times / anim.time_codes_per_second)
        for path, keys in (("translation", track.translation), ("rotation", track.rotation[:, [1, 2, 3, 0]]),
                           ("scale", track.scale)):
            _, inputs, outputs = channels[(node, path)]
            np.testing.assert_array_equal(inputs, seconds)  # times in seconds, not shifted
            got = np.array([spec_sample(kind, inputs, outputs, t, rotation=path == "rotation") for t in seconds])
            err = same_rotation(got, keys) if path == "rotation" else np.abs(got - keys).max(axis=1)
            assert err.max() <= 1e-6 * max(1.0, np.abs(keys).max())
            if kind == "STEP":  # holds the previous key until the next
                mid = (inputs[:-1] + inputs[1:]) / 2
                held = np.array([spec_sample(kind, inputs, outputs, t, rotation=path == "rotation") for t in mid])
                np.testing.assert_array_equal(held, got[:-1])


def test_source_asset_is_kept_byte_for_byte(tmp_path, gltf_validator):
    src = fx("skinned.gltf")
    anim = keybake.resample(quiet_load(src), fps=60)
    out = str(tmp_path / "baked.glb")
    keybake.save(anim, out)
    gltf_validator.assert_valid(out)
    sdoc, sbuf = load_raw(src)
    odoc, obuf = load_raw(out)
    for key in ("meshes", "skins", "materials", "scenes", "scene"):
        assert odoc[key] == sdoc[key], key
    prim = sdoc["meshes"][0]["primitives"][0]
    for acc in list(prim["attributes"].values()) + [prim["indices"], sdoc["skins"][0]["inverseBindMatrices"]]:
        assert accessor_bytes(odoc, obuf, acc) == accessor_bytes(sdoc, sbuf, acc)
        assert odoc["accessors"][acc] == sdoc["accessors"][acc]
    assert [a.get("name") for a in odoc["animations"]] == ["Wiggle"]
    assert len(odoc["animations"][0]["channels"]) == 3 * len(anim.tracks)
    # the baked clip plays the 60 fps samples
    baked = quiet_load(out)
    for t in anim.tracks:
        np.testing.assert_allclose(baked.track(t.name).times, t.times, rtol=1e-6)


def test_baked_skinned_asset_loads_in_trimesh_with_mesh_and_skin(tmp_path, gltf_validator):
    trimesh = pytest.importorskip("trimesh")
    src = fx("skinned.gltf")
    out = str(tmp_path / "baked.glb")
    keybake.save(keybake.resample(quiet_load(src), fps=30, method="screw"), out)
    before, after = trimesh.load(src), trimesh.load(out)
    (gb,), (ga,) = before.geometry.values(), after.geometry.values()
    np.testing.assert_array_equal(ga.vertices, gb.vertices)
    np.testing.assert_array_equal(ga.faces, gb.faces)
    assert list(after.geometry) == ["Column"] and after.graph.nodes_geometry == before.graph.nodes_geometry
    # trimesh does not read skins: check the skin, its joints and weights in the file itself
    sdoc, sbuf = load_raw(src)
    odoc, obuf = load_raw(out)
    assert odoc["skins"] == sdoc["skins"] and odoc["nodes"][0] == sdoc["nodes"][0]
    for attr in ("JOINTS_0", "WEIGHTS_0"):
        i = sdoc["meshes"][0]["primitives"][0]["attributes"][attr]
        np.testing.assert_array_equal(accessor(odoc, obuf, i), accessor(sdoc, sbuf, i))
    ibm = sdoc["skins"][0]["inverseBindMatrices"]
    np.testing.assert_array_equal(accessor(odoc, obuf, ibm), accessor(sdoc, sbuf, ibm))
    gltf_validator.assert_valid(out)


def test_unbaked_morph_weights_are_carried_over(tmp_path, gltf_validator):
    out = str(tmp_path / "morph.gltf")
    keybake.save(quiet_load(fx("morph.gltf")), out)
    gltf_validator.assert_valid(out)
    src, out_curves = channel_curves(fx("morph.gltf")), channel_curves(out)
    interp, inputs, outputs = out_curves[(0, "weights")]
    assert interp == src[(0, "weights")][0]
    np.testing.assert_array_equal(inputs, src[(0, "weights")][1])
    np.testing.assert_array_equal(outputs, src[(0, "weights")][2])


def test_other_clips_are_kept_and_the_chosen_one_replaced(tmp_path, gltf_validator):
    src = fx("two_clips.gltf")
    out = str(tmp_path / "run.glb")
    keybake.save(keybake.resample(quiet_load(src, animation="Run"), fps=48), out)
    gltf_validator.assert_valid(out)
    sdoc, sbuf = load_raw(src)
    odoc, obuf = load_raw(out)
    assert [a["name"] for a in odoc["animations"]] == ["Walk", "Run"]
    walk_s, walk_o = sdoc["animations"][0], odoc["animations"][0]
    assert walk_o == walk_s
    for s in walk_s["samplers"]:
        for acc in (s["input"], s["output"]):
            np.testing.assert_array_equal(accessor(odoc, obuf, acc), accessor(sdoc, sbuf, acc))
    run = quiet_load(out, animation="Run").track("/Box")
    assert run.key_count == 25  # 0.5 s at 48 fps


@pytest.mark.parametrize("name", ["samplers.gltf", "hierarchy.glb", "skinned.gltf"])
@pytest.mark.parametrize("via", [".json", ".usda"])
def test_round_trip_through_json_and_usd_keeps_keys(tmp_path, gltf_validator, name, via):
    anim = quiet_load(fx(name))
    middle = str(tmp_path / f"middle{via}")
    keybake.save(anim, middle)
    back = str(tmp_path / "back.glb")
    keybake.save(quiet_load(middle), back)
    gltf_validator.assert_valid(back)
    again = quiet_load(back)
    assert again.metadata["upAxis"] == "Y" and again.metadata["metersPerUnit"] == 1.0
    assert [(t.name, t.parent) for t in again.tracks] == [(t.name, t.parent) for t in anim.tracks]
    for a, b in zip(anim.tracks, again.tracks):
        np.testing.assert_allclose(b.times, a.times, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(b.translation, a.translation, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(b.scale, a.scale, rtol=1e-6, atol=1e-6)
        assert same_rotation(b.rotation, a.rotation).max() <= 1e-6
    if via == ".usda":
        from pxr import Usd, UsdGeom
        stage = Usd.Stage.Open(middle)
        assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0


def _world(doc, buffers, node, seconds):
    """World matrix of ``node`` at ``seconds``: the hierarchy's local TRS composed (spec evaluation)."""
    curves = {}
    for anim in doc.get("animations", []):
        for ch in anim["channels"]:
            s = anim["samplers"][ch["sampler"]]
            curves[(ch["target"]["node"], ch["target"]["path"])] = (
                s.get("interpolation", "LINEAR"), accessor(doc, buffers, s["input"])[:, 0], accessor(doc, buffers, s["output"]))
    parents = {c: i for i, n in enumerate(doc["nodes"]) for c in n.get("children", [])}
    from scipy.spatial.transform import Rotation
    m = np.eye(4)
    while node is not None:
        n = doc["nodes"][node]
        trs = {"translation": n.get("translation", [0, 0, 0]), "rotation": n.get("rotation", [0, 0, 0, 1]),
               "scale": n.get("scale", [1, 1, 1])}
        for path in trs:
            if (node, path) in curves:
                kind, inputs, outputs = curves[(node, path)]
                trs[path] = spec_sample(kind, inputs, outputs, seconds, rotation=path == "rotation")
        local = np.eye(4)
        local[:3, :3] = Rotation.from_quat(trs["rotation"]).as_matrix() * np.asarray(trs["scale"])
        local[:3, 3] = trs["translation"]
        m = local @ m
        node = parents.get(node)
    return m


def test_z_up_centimetre_usd_is_converted_to_y_up_metres(tmp_path, gltf_validator):
    """World transforms from OpenUSD, mapped by the stated rule p_gltf = m · R_x(-90°) · p_usd."""
    from pxr import Gf, Usd, UsdGeom
    src = str(tmp_path / "zup.usda")
    stage = Usd.Stage.CreateNew(src)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(24)
    arm = UsdGeom.Xform.Define(stage, "/World/Arm")
    hand = UsdGeom.Xform.Define(stage, "/World/Arm/Hand")
    for xf, moves in ((arm, [(0, (0, 0, 0), 0), (12, (10, 20, 30), 40), (24, (50, -20, 100), 170)]),
                      (hand, [(0, (0, 0, 15), 0), (12, (2, 1, 15), -20), (24, (5, 0, 15), -60)])):
        t_op, r_op, s_op = xf.AddTranslateOp(), xf.AddRotateXYZOp(), xf.AddScaleOp()
        for time, t, angle in moves:
            t_op.Set(Gf.Vec3d(*t), time)
            r_op.Set(Gf.Vec3f(angle, angle / 2, -angle / 3), time)
            s_op.Set(Gf.Vec3f(1, 2, 3), time)
    stage.GetRootLayer().Save()
    out = str(tmp_path / "yup.gltf")
    keybake.save(quiet_load(src), out)
    gltf_validator.assert_valid(out)
    doc, buffers = load_raw(out)
    node = next(i for i, n in enumerate(doc["nodes"]) if n.get("name") == "Hand")
    c = np.diag([0.01, 0.01, 0.01, 1.0]) @ np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])
    prim = stage.GetPrimAtPath("/World/Arm/Hand")
    for time in (0, 12, 24):  # the keys: between them USD lerps Euler angles, glTF slerps
        usd = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)).T  # row-vector -> column
        want = c @ usd @ np.linalg.inv(c)
        got = _world(doc, buffers, node, time / 24)
        np.testing.assert_allclose(got, want, atol=2e-6)


def test_track_not_in_the_source_asset_fails_and_leaves_the_output(tmp_path):
    anim = quiet_load(fx("split.gltf"))
    renamed = anim.replace(tracks=[t.with_keys(t.times, t.translation, t.rotation, t.scale) for t in anim.tracks])
    bad = renamed.replace(tracks=[renamed.tracks[0].__class__(name="/Elsewhere", times=[0.0])] + list(renamed.tracks))
    out = tmp_path / "out.glb"
    out.write_bytes(b"previous")
    with pytest.raises(KeybakeError) as e:
        keybake.save(bad, str(out))
    assert e.value.track == "/Elsewhere" and "split.gltf" in e.value.what
    assert out.read_bytes() == b"previous" and os.listdir(tmp_path) == ["out.glb"]


def test_negative_times_are_shifted_with_a_warning(tmp_path, gltf_validator):
    anim = quiet_load(fx("two_clips.gltf"))
    moved = anim.replace(tracks=[t.with_keys(t.times - 12, t.translation, t.rotation, t.scale) for t in anim.tracks],
                         source_path=None)
    out = str(tmp_path / "shifted.gltf")
    with pytest.warns(KeybakeWarning, match="shifted by 0.5 s"):
        keybake.save(moved, out)
    gltf_validator.assert_valid(out)
    (_, inputs, _), = [v for k, v in channel_curves(out).items() if k[1] == "translation"]
    assert inputs.tolist() == [0.0, 1.0]


def test_unknown_interpolation_is_an_error(tmp_path):
    with pytest.raises(KeybakeError) as e:
        keybake.save(quiet_load(fx("split.gltf")), str(tmp_path / "x.gltf"), gltf_interpolation="smooth")
    assert e.value.param == "gltf_interpolation" and "cubicspline" in e.value.what


def test_external_buffer_source_written_elsewhere(tmp_path, gltf_validator):
    folder = tmp_path / "src"
    folder.mkdir()
    for f in ("skinned.gltf", "skinned.bin"):
        shutil.copy(fx(f), folder / f)
    out = tmp_path / "elsewhere" / "out.gltf"
    out.parent.mkdir()
    keybake.save(quiet_load(str(folder / "skinned.gltf")), str(out))
    doc = json.loads(out.read_text())
    assert len(doc["buffers"]) == 1 and doc["buffers"][0]["uri"].startswith("data:")
    gltf_validator.assert_valid(str(out))


def test_selected_tracks_leave_the_other_nodes_channels_in_the_clip(tmp_path, gltf_validator):
    out = str(tmp_path / "hips.glb")
    keybake.save(quiet_load(fx("skinned.gltf"), select=["/Hips"]), out)
    gltf_validator.assert_valid(out)
    src, got = channel_curves(fx("skinned.gltf")), channel_curves(out)
    assert set(got) == {(1, "translation"), (1, "rotation"), (1, "scale"), (2, "rotation"), (3, "rotation")}
    for key in ((2, "rotation"), (3, "rotation")):  # Spine and Head: the source's channels, unchanged
        np.testing.assert_array_equal(got[key][1], src[key][1])
        np.testing.assert_array_equal(got[key][2], src[key][2])


def test_usd_and_json_fixtures_written_as_gltf_pass_the_validator(tmp_path, gltf_validator):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sources = sorted(os.path.join(root, "fixtures", "usd", f) for f in os.listdir(os.path.join(root, "fixtures", "usd"))
                     if f.endswith(".usda")) + [os.path.join(root, "fixtures", "examples", "arm.json")]
    outputs = []
    for i, src in enumerate(sources):
        anim = keybake.resample(quiet_load(src))
        for interp, ext in (("linear", ".glb"), ("cubicspline", ".gltf")):
            outputs.append(str(tmp_path / f"{i}_{os.path.basename(src)}{ext}"))
            keybake.save(anim, outputs[-1], gltf_interpolation=interp)
        again = quiet_load(outputs[-2])
        assert len(again.tracks) == len(anim.tracks)
    gltf_validator.assert_valid(*outputs)


def test_writing_onto_a_meshopt_source_is_refused_and_harms_nothing(tmp_path):
    doc = json.load(open(fx("two_clips.gltf")))
    doc["extensionsUsed"] = ["EXT_meshopt_compression"]
    src = tmp_path / "packed.gltf"
    src.write_text(json.dumps(doc))
    anim = quiet_load(str(src))
    out = tmp_path / "out.glb"
    with pytest.raises(KeybakeError) as e:
        keybake.save(anim, str(out))
    assert "EXT_meshopt_compression" in e.value.what and not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["packed.gltf"]


def test_cubicspline_tangents_reproduce_constant_velocity_between_samples(tmp_path):
    """Walk moves 1 unit in x over 1 s at constant speed: the written Hermite spline must too."""
    anim = keybake.resample(quiet_load(fx("two_clips.gltf")), fps=30).replace(source_path=None)  # Walk alone
    out = str(tmp_path / "walk.gltf")
    keybake.save(anim, out, gltf_interpolation="cubicspline")
    (interp, inputs, outputs), = [v for k, v in channel_curves(out).items() if k[1] == "translation"]
    assert interp == "CUBICSPLINE"
    seconds = np.linspace(0, 1, 1001)
    got = np.array([spec_sample(interp, inputs, outputs, t) for t in seconds])
    np.testing.assert_allclose(got[:, 0], seconds, atol=1e-6)
    np.testing.assert_allclose(got[:, 1:], 0, atol=1e-12)


def test_tracks_that_would_share_a_node_get_their_own(tmp_path, gltf_validator):
    """/A/X is not parented to /A (USD resetXformStack) so it becomes a root node X, beside /X."""
    tracks = [keybake.Track(name="/A", times=[0.0, 1.0]), keybake.Track(name="/A/X", times=[0.0, 1.0]),
              keybake.Track(name="/X", times=[0.0, 2.0], translation=[[0, 0, 0], [1, 0, 0]]),
              keybake.Track(name="/P", parent="/Q", times=[0.0]), keybake.Track(name="/Q", parent="/P", times=[0.0])]
    out = str(tmp_path / "shared.glb")
    keybake.save(keybake.Animation(tracks=tracks), out)
    gltf_validator.assert_valid(out)
    back = quiet_load(out)
    # the parent cycle P -> Q -> P is cut where it closes: Q becomes a root, P its child
    assert sorted(t.name for t in back.tracks) == ["/A", "/Q", "/Q/P", "/X", "/X_1"]


def test_the_validator_does_catch_a_broken_output(tmp_path, gltf_validator):
    """The oracle can fail: a written file with a wrong sampler-input max is reported."""
    out = tmp_path / "good.gltf"
    keybake.save(quiet_load(fx("split.gltf")).replace(source_path=None), str(out))
    gltf_validator.assert_valid(str(out))
    doc = json.loads(out.read_text())
    doc["accessors"][doc["animations"][0]["samplers"][0]["input"]]["max"] = [99.0]
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(doc))
    errors = gltf_validator.errors(str(bad))
    assert errors and any("ACCESSOR_MAX_MISMATCH" in e for e in errors)
