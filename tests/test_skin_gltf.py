"""glTF skins in ``keybake skin``: the glTF 2.0 specification's skinning, written out per vertex.

Oracle (nothing from keybake): the container parsed by hand and the
samplers by the specification's Appendix C (:mod:`gltfhelpers`); node
transforms ``T · R · S`` (or ``matrix``) composed from the scene root;
``jointMatrix_j = globalTransform(joint_j) · inverseBindMatrix_j`` and
``p' = Σ_k w_k · jointMatrix_{j_k} · p`` one vertex at a time, the skinned
mesh node's own transform ignored (spec §3.7.3).  Fixtures: our generated
``rig.glb`` (fixtures/gltf/skin/make_skin_fixtures.py), ``skinned.gltf``, and the
Khronos sample SimpleSkin (CC0, fixtures/gltf/khronos/LICENSE.md).
"""
from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
import trimesh

from gltfhelpers import accessor, channel_curves, load_raw, spec_sample
from keybake.errors import KeybakeError
from keybake.skin import dqs
from keybake.skin.gltf import bake_gltf_skinning
from test_skin_cli import run_main

HERE = os.path.dirname(os.path.abspath(__file__))
GLTF = os.path.join(HERE, "..", "fixtures", "gltf")
RIG = os.path.join(GLTF, "skin", "rig.glb")
SIMPLE = os.path.join(GLTF, "khronos", "SimpleSkin.gltf")
RIGGED = os.path.join(GLTF, "khronos", "RiggedSimple.gltf")  # COLLADA2GLTF output, CC BY 4.0 (Cesium)
COLUMN = os.path.join(GLTF, "skinned.gltf")
TCPS = 24.0


# -- the oracle ----------------------------------------------------------------

def _rotation(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class Spec:
    """A glTF file's skinning evaluated as the specification says, one node, joint and vertex at a time."""

    def __init__(self, path):
        self.doc, self.buffers = load_raw(path)
        self.curves = channel_curves(path)
        self.parent = {c: i for i, n in enumerate(self.doc["nodes"]) for c in n.get("children", [])}

    def local(self, n, seconds):
        node = self.doc["nodes"][n]
        if "matrix" in node:
            return np.array(node["matrix"], dtype=float).reshape(4, 4).T
        trs = {"translation": node.get("translation", [0, 0, 0]), "rotation": node.get("rotation", [0, 0, 0, 1]),
               "scale": node.get("scale", [1, 1, 1])}
        for path in trs:
            if (n, path) in self.curves:
                interp, inputs, outputs = self.curves[(n, path)]
                trs[path] = spec_sample(interp, inputs, outputs, seconds, rotation=path == "rotation")
        m = np.eye(4)
        m[:3, :3] = _rotation(*trs["rotation"]) @ np.diag(trs["scale"])
        m[:3, 3] = trs["translation"]
        return m

    def global_(self, n, seconds):
        m = self.local(n, seconds)
        while n in self.parent:
            n = self.parent[n]
            m = self.local(n, seconds) @ m
        return m

    def skinned_node(self):
        return next(i for i, n in enumerate(self.doc["nodes"]) if "skin" in n and "mesh" in n)

    def joint_matrices(self, seconds):
        skin = self.doc["skins"][self.doc["nodes"][self.skinned_node()]["skin"]]
        ibm = accessor(self.doc, self.buffers, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
        return np.array([self.global_(j, seconds) @ ibm[k] for k, j in enumerate(skin["joints"])])

    def attribute(self, primitive, name):
        prim = self.doc["meshes"][self.doc["nodes"][self.skinned_node()]["mesh"]]["primitives"][primitive]
        index = prim["attributes"].get(name)
        return None if index is None else accessor(self.doc, self.buffers, index)

    def influences(self, primitive):
        joints, weights, n = [], [], 0
        while self.attribute(primitive, f"JOINTS_{n}") is not None:
            joints.append(self.attribute(primitive, f"JOINTS_{n}"))
            weights.append(self.attribute(primitive, f"WEIGHTS_{n}"))
            n += 1
        return np.concatenate(joints, axis=1).astype(int), np.concatenate(weights, axis=1)

    def points(self, primitive, seconds):
        """(V, 3): p' = Σ w · jointMatrix · p, vertex by vertex."""
        mats = self.joint_matrices(seconds)
        joints, weights = self.influences(primitive)
        out = []
        for p, js, ws in zip(self.attribute(primitive, "POSITION"), joints, weights):
            q = np.zeros(4)
            for j, w in zip(js, ws):
                q += w * (mats[j] @ np.append(p, 1.0))
            out.append(q[:3])
        return np.array(out)

    def normals(self, primitive, seconds):
        """unit(Σ w · jointMatrix⁻ᵀ · n): keybake's stated rule for normals (the spec leaves it to viewers)."""
        mats = self.joint_matrices(seconds)
        joints, weights = self.influences(primitive)
        out = []
        for n, js, ws in zip(self.attribute(primitive, "NORMAL"), joints, weights):
            m = sum(w * np.linalg.inv(mats[j][:3, :3]).T for j, w in zip(js, ws))
            v = m @ n
            out.append(v / np.linalg.norm(v))
        return np.array(out)

    def key_seconds(self):
        return np.unique(np.concatenate([inputs for _, inputs, _ in self.curves.values()]))


def _bake(path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SimpleSkin's 0.707 rotations are normalised with a warning
        return bake_gltf_skinning(path, **options)


def _size(points):
    return float(np.ptp(points.reshape(-1, 3), axis=0).max())


def _between_and_at_keys(spec):
    keys = spec.key_seconds()
    mids = (keys[:-1] + keys[1:]) / 2
    return np.unique(np.concatenate([keys, mids, mids + (keys[1:] - keys[:-1]) / 7]))


# -- the tests -------------------------------------------------------------------

@pytest.mark.parametrize("path, prims", [(RIG, ["/World/Body/primitive0", "/World/Body/primitive1"]),
                                         (SIMPLE, ["/node0"]), (RIGGED, ["/node0/node1"]), (COLUMN, ["/Figure"])])
def test_source_lbs_equals_the_specifications_formula(path, prims):
    spec = Spec(path)
    seconds = _between_and_at_keys(spec)
    bake = _bake(path, method="source", times=list(seconds * TCPS))
    assert list(bake.prims) == prims and bake.space == "world"
    for p, name in enumerate(prims):
        got = bake.points[name]
        expected = np.array([spec.points(p, s) for s in seconds])
        # 1e-8: keybake's reader normalises the float32 rotation keys before a CUBICSPLINE Hermite, the
        # specification's formula takes them as stored (|q| = 1 ± 6e-8); observed ≤ 1.1e-9 of the size
        assert np.abs(got - expected).max() <= 1e-8 * _size(expected), name


def test_the_rig_moves_and_its_mesh_nodes_own_transform_is_ignored():
    spec = Spec(RIG)
    bake = _bake(RIG, method="source", times=[0.0, 1.2 * TCPS])
    moved = bake.points["/World/Body/primitive0"]
    rest = spec.attribute(0, "POSITION")
    assert np.abs(moved[0] - rest).max() < 1e-6  # at t = 0 the pose is the bind pose: the points as authored
    assert np.abs(moved[1] - rest).max() > 0.5


@pytest.mark.parametrize("method", ["slerp", "screw", "cubic"])
def test_every_method_hits_the_source_where_every_node_is_at_a_key(method):
    spec = Spec(RIG)
    common = [0.0, 1.5]  # the only times at which every animated node of the rig is at a key (or held)
    bake = _bake(RIG, method=method, times=[t * TCPS for t in common])
    expected = np.array([spec.points(0, s) for s in common])
    assert np.abs(bake.points["/World/Body/primitive0"] - expected).max() <= 1e-8 * _size(expected)
    simple = Spec(SIMPLE)
    keys = simple.key_seconds()
    bake = _bake(SIMPLE, method=method, times=list(keys * TCPS))
    expected = np.array([simple.points(0, s) for s in keys])
    assert np.abs(bake.points["/node0"] - expected).max() <= 1e-8 * _size(expected)


@pytest.mark.parametrize("method", ["slerp", "screw"])
def test_slerp_and_screw_of_a_linear_rotation_are_the_specs_slerp_between_keys(method):
    spec = Spec(SIMPLE)  # one LINEAR rotation channel about a fixed joint: both methods follow its great arc
    seconds = _between_and_at_keys(spec)
    bake = _bake(SIMPLE, method=method, times=list(seconds * TCPS))
    expected = np.array([spec.points(0, s) for s in seconds])
    assert np.abs(bake.points["/node0"] - expected).max() <= 1e-8 * _size(expected)
    rig = _bake(RIG, method=method, times=[0.6 * TCPS])  # and on the rig, where keys interleave, they do not
    assert np.abs(rig.points["/World/Body/primitive0"][0] - Spec(RIG).points(0, 0.6)).max() > 1e-3


@pytest.mark.parametrize("path, prim", [(RIG, "/World/Body/primitive0"), (RIGGED, "/node0/node1")])
def test_normals_follow_the_joints_inverse_transposes(path, prim):
    spec = Spec(path)
    keys = spec.key_seconds()
    seconds = np.linspace(keys[0], keys[-1], 5)
    bake = _bake(path, method="source", times=list(seconds * TCPS))
    expected = np.array([spec.normals(0, s) for s in seconds])
    np.testing.assert_allclose(bake.normals[prim], expected, atol=1e-8)
    assert "/World/Body/primitive1" not in bake.normals  # the fin has no NORMAL


def test_dqs_blends_the_specifications_joint_matrices():
    spec = Spec(RIG)
    seconds = np.array([0.2, 0.9, 1.3])
    bake = _bake(RIG, method="source", skinning="dqs", times=list(seconds * TCPS))
    joints, weights = spec.influences(0)
    mats = np.array([spec.joint_matrices(s) for s in seconds])
    expected = dqs(spec.attribute(0, "POSITION"), joints, weights, mats)
    got = bake.points["/World/Body/primitive0"]
    assert np.abs(got - expected).max() <= 1e-8 * _size(expected)  # the stored CUBICSPLINE keys, as above
    assert bake.skinning["/World/Body/primitive0"] == "dqs"
    lbs = np.array([spec.points(0, s) for s in seconds])
    assert np.abs(got - lbs).max() > 1e-3  # the blends differ where joints bend and scale


def test_skel_space_is_the_skeleton_roots_parents():
    spec = Spec(RIG)
    seconds = np.array([0.1, 0.8, 1.5])
    bake = _bake(RIG, method="source", space="skel", times=list(seconds * TCPS))
    armature = next(i for i, n in enumerate(spec.doc["nodes"]) if n.get("name") == "Armature")
    for k, s in enumerate(seconds):  # the skeleton root is the joint Root; its parent Armature moves (STEP)
        world = np.append(spec.points(0, s), np.ones((len(spec.points(0, s)), 1)), axis=1)
        expected = (np.linalg.inv(spec.global_(armature, s)) @ world.T).T[:, :3]
        assert np.abs(bake.points["/World/Body/primitive0"][k] - expected).max() < 1e-8 * _size(expected)


def test_skel_space_without_a_skeleton_is_the_scene_root():
    spec = Spec(SIMPLE)
    a = _bake(SIMPLE, method="source", space="skel", times=[30.0])
    np.testing.assert_allclose(a.points["/node0"][0], spec.points(0, 30.0 / TCPS), atol=1e-12)


@pytest.mark.parametrize("ext", ["ply", "obj", "glb"])
def test_cli_writes_a_mesh_sequence_of_the_specifications_points(tmp_path, capsys, ext):
    spec = Spec(RIG)
    out = tmp_path / "frames"
    out.mkdir()
    code, err = run_main(capsys, "skin", RIG, "-o", out / f"rig_##.{ext}", "--method", "source", "--fps", "8", "-q")
    assert code == 0, err
    files = sorted(os.listdir(out))
    seconds = np.arange(13) / 8  # the keys run from 0 to 1.5 s
    assert files == [f"rig_{i:02d}.{ext}" for i in range(13)]
    tube, fin = len(spec.attribute(0, "POSITION")), len(spec.attribute(1, "POSITION"))
    for name, s in zip(files, seconds):
        mesh = trimesh.load(str(out / name), process=False, force="mesh")
        expected = np.concatenate([spec.points(0, s), spec.points(1, s)])
        assert np.abs(mesh.vertices - expected).max() < 1e-6 * _size(expected), name
        assert len(mesh.vertices) == tube + fin
    mesh = trimesh.load(str(out / files[0]), process=False, force="mesh")
    strip = spec.attribute(1, "POSITION")
    assert len(mesh.faces) == 6 * 8 * 2 + (len(strip) - 2)  # tube quads as two triangles; the strip's triangles


def test_cli_refuses_an_overlay_for_gltf_input(tmp_path, capsys):
    code, err = run_main(capsys, "skin", RIG, "-o", tmp_path / "x.usda")
    assert code == 2 and "expected a mesh-sequence output" in err and "for a glTF input" in err, err
    assert os.listdir(tmp_path) == []


def test_a_file_without_skins_is_refused():
    with pytest.raises(KeybakeError, match="expected a node with a mesh and a skin"):
        _bake(os.path.join(GLTF, "samplers.gltf"))


def test_overlay_space_is_refused_on_the_command_line(tmp_path, capsys):
    usd = os.path.join(HERE, "..", "fixtures", "usd", "skin", "lbs.usda")
    code, err = run_main(capsys, "skin", usd, "-o", tmp_path / "x.usda", "--space", "skel")
    assert code == 2 and "--space: expected a mesh-sequence output" in err, err
    assert os.listdir(tmp_path) == []


def test_cli_dry_run_reports_a_gltf_bake_and_writes_nothing(tmp_path, capsys):
    import json

    code, err = run_main(capsys, "skin", RIG, "-o", tmp_path / "f_##.ply", "--fps", "8", "--dry-run", "--report",
                         tmp_path / "report.json", "-q")
    assert code == 0, err
    doc = json.loads((tmp_path / "report.json").read_text())
    spec = Spec(RIG)
    assert doc["prims"] == 2 and doc["samples"] == 13
    assert doc["vertices"] == len(spec.attribute(0, "POSITION")) + len(spec.attribute(1, "POSITION"))
    assert sorted(os.listdir(tmp_path)) == ["report.json"]


def test_the_committed_rig_is_what_its_generator_writes(tmp_path):
    import filecmp
    import importlib.util

    script = os.path.join(GLTF, "skin", "make_skin_fixtures.py")
    spec = importlib.util.spec_from_file_location("make_skin_fixtures", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(str(tmp_path))
    assert os.listdir(tmp_path) == ["rig.glb"]
    assert filecmp.cmp(tmp_path / "rig.glb", RIG, shallow=False)


def test_a_joint_scaled_to_zero_skins_to_finite_points_and_normals(tmp_path):
    """Hiding a part by scaling its joint to 0 is common: its inverse transpose does not exist.

    The joint is static here: keybake's tracks refuse a zero scale (the
    reader reports it), so an animated one cannot be baked at all.
    """
    import json

    doc = json.load(open(RIGGED))
    anim = doc["animations"][0]
    keep = [c for c in anim["channels"] if c["target"]["node"] != 3]
    assert len(keep) == len(anim["channels"]) - 3
    anim["channels"] = keep
    doc["nodes"][3]["scale"] = [0.0, 0.0, 0.0]
    path = tmp_path / "hidden.gltf"
    path.write_text(json.dumps(doc))
    spec = Spec(str(path))
    seconds = np.array([0.5, 1.5])
    bake = _bake(str(path), method="source", times=list(seconds * TCPS))
    expected = np.array([spec.points(0, s) for s in seconds])
    assert np.abs(bake.points["/node0/node1"] - expected).max() <= 1e-8 * _size(expected)
    normals = bake.normals["/node0/node1"]
    assert np.isfinite(normals).all()
    length = np.linalg.norm(normals, axis=-1)
    assert np.all((np.abs(length - 1) < 1e-9) | (length == 0))  # unit, or zero where only the hidden joint acts
