"""glTF reading: names, parents, rest channels, clip selection, warnings, errors,
and the source evaluation against the glTF 2.0 specification's formulas."""
from __future__ import annotations

import json
import os
import pickle
import shutil
import warnings

import numpy as np
import pytest

import keybake
from keybake.errors import KeybakeError, KeybakeWarning
from gltfhelpers import channel_curves, fx, load_raw, accessor, same_rotation, spec_sample

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(ROOT, "fixtures", "gltf", "khronos", "AnimatedTriangle.gltf")


def load(path, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        anim = keybake.load(path, **options)
    return anim, [w.message for w in caught if isinstance(w.message, KeybakeWarning)]


def test_sanitised_unique_prim_paths_and_nearest_animated_parent():
    anim, _ = load(fx("hierarchy.glb"))
    tracks = {t.name: t.parent for t in anim.tracks}
    # "Scene Root" and "arm.L" sanitised; two siblings named "twin"; an unnamed static
    # node (index 2) between arm.L and "9 finger", which starts with a digit
    assert tracks == {
        "/Scene_Root/arm_L": None,
        "/Scene_Root/arm_L/twin": "/Scene_Root/arm_L",
        "/Scene_Root/arm_L/twin_1": "/Scene_Root/arm_L",
        "/Scene_Root/arm_L/node2/_9_finger": "/Scene_Root/arm_L",
    }
    nodes = anim.metadata["gltf"]["nodes"]
    assert {k: (v["node"], v["name"]) for k, v in nodes.items()} == {
        "/Scene_Root/arm_L": (1, "arm.L"), "/Scene_Root/arm_L/twin": (3, "twin"),
        "/Scene_Root/arm_L/twin_1": (4, "twin"), "/Scene_Root/arm_L/node2/_9_finger": (5, "9 finger")}
    from pxr import Sdf
    assert all(Sdf.Path.IsValidPathString(t.name) for t in anim.tracks)
    # inspect prints Track.source: the node and its original name
    assert anim.track("/Scene_Root/arm_L/node2/_9_finger").source == "glTF node 5 '9 finger': scale STEP"


def test_rest_channels_union_times_and_tcps():
    anim, _ = load(fx("samplers.gltf"), tcps=30)
    assert anim.time_codes_per_second == 30
    assert anim.metadata["upAxis"] == "Y" and anim.metadata["metersPerUnit"] == 1.0
    partial = anim.track("/Root/Partial")  # only rotation animated; rest T = (1,2,3), S = 2
    np.testing.assert_array_equal(partial.translation, [[1, 2, 3]] * 2)
    np.testing.assert_array_equal(partial.scale, [[2, 2, 2]] * 2)
    linear = anim.track("/Root/Linear")
    # union of translation [0, .5, 1.25, 2], rotation [0, .75, 2], scale [.25, 1, 1.5] seconds
    expected = np.array([0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0]) * 30
    np.testing.assert_allclose(linear.times, expected, rtol=0, atol=1e-12)
    assert anim.start_time_code == 0 and anim.end_time_code == 60


@pytest.mark.parametrize("name", ["samplers.gltf", "hierarchy.glb", "quantized.gltf", "skinned.gltf", "split.gltf"])
@pytest.mark.parametrize("tcps", [24.0, 30.0])
def test_source_evaluation_matches_the_specification(name, tcps):
    """Every sampler (LINEAR/slerp, STEP, CUBICSPLINE; float, int8/int16, sparse) against Appendix C."""
    anim, _ = load(fx(name), tcps=tcps)
    curves = channel_curves(fx(name))
    nodes = {v["node"]: k for k, v in anim.metadata["gltf"]["nodes"].items()}
    checked = set()
    for (node, path), (interp, inputs, outputs) in curves.items():
        track = anim.track(nodes[node])
        seconds = np.unique(np.concatenate([np.linspace(inputs[0] - 0.5, inputs[-1] + 0.5, 397), inputs]))
        t, r, s = track.origin.evaluate(seconds * tcps)
        got = {"translation": t, "rotation": r[:, [1, 2, 3, 0]], "scale": s}[path]
        want = np.array([spec_sample(interp, inputs, outputs, x, rotation=path == "rotation") for x in seconds])
        err = same_rotation(got, want) if path == "rotation" else np.abs(got - want).max(axis=1)
        assert err.max() <= 1e-6, f"{name} node {node} {path} {interp}: {err.max():.3g} at {seconds[np.argmax(err)]} s"
        checked.add(interp)
        # the keys of the track are the evaluation at the union of its channels' times
        kt, kr, ks = track.translation, track.rotation[:, [1, 2, 3, 0]], track.scale
        key_values = {"translation": kt, "rotation": kr, "scale": ks}[path]
        want_keys = np.array([spec_sample(interp, inputs, outputs, x / tcps, rotation=path == "rotation")
                              for x in track.times])
        key_err = same_rotation(key_values, want_keys) if path == "rotation" else np.abs(key_values - want_keys)
        assert key_err.max() <= 1e-6
    if name == "samplers.gltf":
        assert checked == {"LINEAR", "STEP", "CUBICSPLINE"}


def test_quantized_rotations_and_sparse_decoding():
    anim, caught = load(fx("quantized.gltf"))
    assert not caught  # int16/int8 rounding is within the tolerance of the stored type
    doc, buffers = load_raw(fx("quantized.gltf"))
    spin = anim.track("/Spin").rotation
    out = doc["accessors"][doc["animations"][0]["samplers"][0]["output"]]
    raw = np.frombuffer(buffers[0], "<i2", 16, doc["bufferViews"][out["bufferView"]]["byteOffset"])
    xyzw = raw.reshape(4, 4) / 32767.0
    want = xyzw / np.linalg.norm(xyzw, axis=1, keepdims=True)
    assert same_rotation(spin[:, [1, 2, 3, 0]], want).max() < 1e-12
    slide = anim.track("/Slide").translation  # zero base, keys 1 and 3 overridden
    np.testing.assert_array_equal(slide, [[0, 0, 0], [0, 2, 0], [0, 0, 0], [4, 0, 0]])


def test_origin_pickles_and_evaluates_the_same():
    anim, _ = load(fx("samplers.gltf"))
    track = anim.track("/Root/Cubic")
    clone = pickle.loads(pickle.dumps(track.origin))
    times = np.linspace(-3, 60, 101)
    for a, b in zip(track.origin.evaluate(times), clone.evaluate(times)):
        np.testing.assert_array_equal(a, b)


def test_disjoint_clips_are_baked_together():
    anim, caught = load(fx("split.gltf"))
    assert not caught
    assert anim.metadata["gltf"]["baked"] == [0, 1, 2]
    arm = anim.track("/Arm")
    assert "translation LINEAR" in arm.source and "rotation LINEAR" in arm.source
    assert anim.track("/Arm/Hand").parent == "/Arm"


def test_overlapping_clips_bake_the_first_and_warn_naming_the_rest():
    anim, caught = load(fx("two_clips.gltf"))
    assert anim.metadata["gltf"]["baked"] == [0]
    assert anim.track("/Box").times[-1] == 24.0  # Walk: 1 s
    (w,) = caught
    assert "'Run'" in w.what and "skipped" in w.what and w.file == fx("two_clips.gltf")


@pytest.mark.parametrize("choice", ["Run", "1", 1])
def test_animation_option_selects_by_name_or_index(choice):
    anim, caught = load(fx("two_clips.gltf"), animation=choice)
    assert not caught
    box = anim.track("/Box")
    assert box.times[-1] == 12.0 and "rotation" in box.source


def test_unknown_animation_is_an_error_naming_the_choices():
    with pytest.raises(KeybakeError) as e:
        keybake.load(fx("two_clips.gltf"), animation="Jump")
    assert e.value.param == "animation" and "'Walk'" in e.value.what and "'Run'" in e.value.what


def test_morph_weights_warn_and_are_not_dropped_silently():
    anim, caught = load(fx("morph.gltf"))
    assert [t.name for t in anim.tracks] == ["/Blob"]
    (w,) = caught
    assert "weights" in w.what and w.pointer == "/animations/0/channels/0"


def test_animation_pointer_channels_warn(tmp_path):
    doc = json.load(open(fx("morph.gltf")))
    doc["extensionsUsed"] = ["KHR_animation_pointer"]
    doc["animations"][0]["channels"][0]["target"] = {
        "path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/0/weights"}}}
    path = tmp_path / "pointer.gltf"
    path.write_text(json.dumps(doc))
    anim, caught = load(str(path))
    assert [t.name for t in anim.tracks] == ["/Blob"]
    assert any("KHR_animation_pointer" in w.what and "/nodes/0/weights" in w.what for w in caught)


def test_non_unit_rotation_keys_are_normalised_with_a_warning(tmp_path):
    doc, buffers = load_raw(fx("hierarchy.glb"))
    anim_doc = doc["animations"][0]
    out = anim_doc["samplers"][0]["output"]  # arm.L rotation, float32
    view = doc["bufferViews"][doc["accessors"][out]["bufferView"]]
    data = bytearray(buffers[0])
    q = np.frombuffer(bytes(data), "<f4", 12, view["byteOffset"]).copy()
    q[4:8] *= 1.01
    data[view["byteOffset"]:view["byteOffset"] + 48] = q.astype("<f4").tobytes()
    import base64
    doc["buffers"] = [{"byteLength": len(data), "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(data)).decode()}]
    path = tmp_path / "scaled.gltf"
    path.write_text(json.dumps(doc))
    anim, caught = load(str(path))
    (w,) = caught
    assert w.pointer == "/animations/0/samplers/0/output" and w.key == 1 and "key 1 (length 1.00999" in w.what
    np.testing.assert_allclose(np.linalg.norm(anim.track("/Scene_Root/arm_L").rotation, axis=1), 1.0, atol=1e-12)


def _broken(tmp_path, change):
    doc = json.load(open(fx("two_clips.gltf")))
    change(doc)
    path = tmp_path / "broken.gltf"
    path.write_text(json.dumps(doc))
    return str(path)


@pytest.mark.parametrize("change, pointer, words", [
    (lambda d: d["animations"][0]["samplers"][0].update(interpolation="SMOOTH"),
     "/animations/0/samplers/0/interpolation", "SMOOTH"),
    (lambda d: d["animations"][0]["samplers"][0].update(output=d["animations"][1]["samplers"][1]["output"]),
     "/animations/0/samplers/0/output", "expected 2 x 3 translation values"),
    (lambda d: d["animations"][0]["channels"][0].update(sampler=7), "/animations/0/channels/0/sampler", "sampler index"),
    (lambda d: d["accessors"][0].update(count=9), "/accessors/0", "bytes inside bufferView"),
    (lambda d: d["asset"].update(version="1.0"), "/asset/version", "2.x"),
])
def test_errors_carry_file_and_pointer(tmp_path, change, pointer, words):
    path = _broken(tmp_path, change)
    with pytest.raises(KeybakeError) as e:
        keybake.load(path, animation=0)
    assert e.value.file == path and e.value.pointer == pointer and words in e.value.what


def test_decreasing_input_times_are_an_error(tmp_path):
    import base64
    doc, buffers = load_raw(fx("two_clips.gltf"))
    sampler = doc["animations"][0]["samplers"][0]
    view = doc["bufferViews"][doc["accessors"][sampler["input"]]["bufferView"]]
    data = bytearray(buffers[0])
    data[view["byteOffset"]:view["byteOffset"] + 8] = np.array([1.0, 0.5], "<f4").tobytes()
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(data)).decode()
    path = str(tmp_path / "reversed.gltf")
    with open(path, "w") as f:
        json.dump(doc, f)
    with pytest.raises(KeybakeError) as e:
        keybake.load(path, animation=0)
    assert e.value.pointer == "/animations/0/samplers/0/input" and "strictly increasing" in e.value.what


def test_not_a_gltf_file(tmp_path):
    path = tmp_path / "junk.glb"
    path.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(KeybakeError) as e:
        keybake.load(str(path))
    assert e.value.file == str(path) and "does not parse" in e.value.what


def test_external_buffer_resolved_next_to_the_file(tmp_path):
    for f in ("skinned.gltf", "skinned.bin"):
        shutil.copy(fx(f), tmp_path / f)
    anim, _ = load(str(tmp_path / "skinned.gltf"))
    assert [t.name for t in anim.tracks] == ["/Hips", "/Hips/Spine", "/Hips/Spine/Head"]
    os.remove(tmp_path / "skinned.bin")
    with pytest.raises(KeybakeError) as e:
        keybake.load(str(tmp_path / "skinned.gltf"))
    assert e.value.pointer == "/buffers/0/uri" and "skinned.bin" in e.value.what


def test_khronos_animated_triangle_sample():
    """Real data nobody here wrote (Khronos AnimatedTriangle, CC0): a LINEAR rotation
    through a sign flip, keys stored with 3 decimals (so normalised with a warning)."""
    anim, caught = load(SAMPLE)
    assert [t.name for t in anim.tracks] == ["/node0"]
    assert any("non-unit rotation key" in w.what and w.pointer == "/animations/0/samplers/0/output" for w in caught)
    ((node, path), (interp, inputs, outputs)), = channel_curves(SAMPLE).items()
    assert (node, path, interp) == (0, "rotation", "LINEAR")
    seconds = np.linspace(-0.2, 1.2, 281)
    _, r, _ = anim.tracks[0].origin.evaluate(seconds * 24)
    want = np.array([spec_sample(interp, inputs, outputs, x, rotation=True) for x in seconds])
    assert same_rotation(r[:, [1, 2, 3, 0]], want).max() <= 1e-6


def test_meshopt_compressed_animation_data_is_refused(tmp_path):
    def compress(doc):
        doc["extensionsUsed"] = ["EXT_meshopt_compression"]
        out = doc["accessors"][doc["animations"][0]["samplers"][0]["output"]]
        doc["bufferViews"][out["bufferView"]]["extensions"] = {
            "EXT_meshopt_compression": {"buffer": 0, "byteLength": 24, "byteStride": 12, "count": 2, "mode": "ATTRIBUTES"}}
    path = _broken(tmp_path, compress)
    with pytest.raises(KeybakeError) as e:
        keybake.load(path, animation=0)
    assert "EXT_meshopt_compression" in e.value.what and e.value.pointer.startswith("/accessors/")


def test_zero_scale_key_is_an_error_at_its_sampler_and_time(tmp_path):
    import base64
    doc, buffers = load_raw(fx("split.gltf"))
    sampler = doc["animations"][2]["samplers"][0]  # Hand scale, STEP, keys at 0.5 s and 1.5 s
    view = doc["bufferViews"][doc["accessors"][sampler["output"]]["bufferView"]]
    data = bytearray(buffers[0])
    data[view["byteOffset"] + 12:view["byteOffset"] + 24] = np.zeros(3, "<f4").tobytes()
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(data)).decode()
    path = str(tmp_path / "flat.gltf")
    with open(path, "w") as f:
        json.dump(doc, f)
    with pytest.raises(KeybakeError) as e:
        keybake.load(path)
    assert e.value.file == path and e.value.pointer == "/animations/2/samplers/0/output"
    assert e.value.time == 36.0 and "non-zero scale" in e.value.what


def test_method_source_bakes_the_samplers_as_the_specification_plays_them():
    """keybake.resample(..., method="source") of a glTF file: every sample equals Appendix C's formulas."""
    anim, _ = load(fx("samplers.gltf"))
    baked = keybake.resample(anim, fps=60, method="source", fidelity_tol=None)
    curves = channel_curves(fx("samplers.gltf"))
    nodes = {v["node"]: k for k, v in anim.metadata["gltf"]["nodes"].items()}
    for (node, path), (interp, inputs, outputs) in curves.items():
        track = baked.track(nodes[node])
        seconds = track.times / anim.time_codes_per_second
        got = {"translation": track.translation, "rotation": track.rotation[:, [1, 2, 3, 0]], "scale": track.scale}[path]
        want = np.array([spec_sample(interp, inputs, outputs, x, rotation=path == "rotation") for x in seconds])
        err = same_rotation(got, want) if path == "rotation" else np.abs(got - want).max(axis=1)
        assert err.max() <= 1e-6, f"node {node} {path} {interp}: {err.max():.3g}"
