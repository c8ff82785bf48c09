"""USD read from standard input: relative asset paths resolve against the current folder.

stdin data is copied to a temporary file for OpenUSD; a relative sublayer
(``@./base.usda@``) used to resolve against that temporary folder, so an
overlay piped in could not be read.  keybake now resolves it as if the data
were a file in the current working directory (docs/usd.md).  OpenUSD,
opening the same layer from a real file in that folder, is the oracle.
"""
from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom
from scipy.spatial.transform import Rotation

from errorcases import assert_one_error, run_cli

GLTF = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "gltf")

BASE = """#usda 1.0
(
    startTimeCode = 0
    endTimeCode = 10
)
def Xform "W"
{
    double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 10: (10, 2, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""

OVER = """#usda 1.0
(
    subLayers = [@SUBLAYER@]
)
over "W"
{
    double xformOp:rotateZ.timeSamples = { 0: 0, 4: 30, 10: 90 }
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]
}
"""


def _scene(folder, sublayer="./base.usda", sub_folder=""):
    base_dir = folder / sub_folder if sub_folder else folder
    base_dir.mkdir(parents=True, exist_ok=True)
    (base_dir / "base.usda").write_text(BASE)
    (folder / "over.usda").write_text(OVER.replace("SUBLAYER", sublayer))
    return str(folder / "over.usda")


def _oracle(path, t):
    stage = Usd.Stage.Open(path)
    return np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/W")).GetLocalTransformation(Usd.TimeCode(t))).T


def _matrices(doc):
    (track,) = doc["tracks"]
    out = []
    for t, r, s in zip(track["translation"], track["rotation"], track["scale"]):
        m = np.eye(4)
        w, x, y, z = r
        m[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix() * np.asarray(s)
        m[:3, 3] = t
        out.append(m)
    return track["times"], out


@pytest.mark.parametrize("sublayer, sub_folder", [("./base.usda", ""), ("base.usda", ""),
                                                  ("./lib/base.usda", "lib"), ("lib/base.usda", "lib")])
@pytest.mark.parametrize("crate", [False, True], ids=["usda", "usdc"])
def test_an_overlay_on_stdin_resolves_its_relative_sublayer_in_the_current_folder(tmp_path, sublayer, sub_folder,
                                                                                   crate):
    over = _scene(tmp_path, sublayer, sub_folder)
    if crate:
        Sdf.Layer.FindOrOpen(over).Export(str(tmp_path / "over.usdc"))
        over = str(tmp_path / "over.usdc")
    with open(over, "rb") as f:
        data = f.read()
    result = run_cli(["resample", "-", "--input-format", "usd", "-o", "-", "--times", "0,3,4,7,10",
                      "--method", "source"], input=data, cwd=str(tmp_path))
    assert result.code == 0 and result.stderr == "", result.stderr
    times, got = _matrices(json.loads(result.stdout))
    assert times == [0, 3, 4, 7, 10]
    for t, m in zip(times, got):
        np.testing.assert_allclose(m, _oracle(over, t), rtol=0, atol=1e-12)


def test_stdin_sublayer_missing_from_the_current_folder_is_named_there(tmp_path):
    over = _scene(tmp_path / "scene")
    (tmp_path / "elsewhere").mkdir()
    with open(over, "rb") as f:
        result = run_cli(["inspect", "-", "--input-format", "usd"], input=f.read(), cwd=str(tmp_path / "elsewhere"))
    line = assert_one_error(result, "keybake: error: -: ", os.path.join(str(tmp_path / "elsewhere"), "base.usda"))
    assert "keybake-" not in line  # not the temporary folder stdin was copied to


def test_stdin_parse_error_names_stdin_not_the_temporary_copy(tmp_path):
    result = run_cli(["inspect", "-", "--input-format", "usd"], input=b'#usda 1.0\ndef X "A" { foo }\n',
                     cwd=str(tmp_path))
    line = assert_one_error(result, "keybake: error: -: ", "-:2:")
    assert "keybake-" not in line and "stdin.usda" not in line


@pytest.mark.parametrize("name, text", [
    ("empty.usda", '#usda 1.0\ndef Xform "A"\n{\n}\n'),
    ("empty.json", '{"format": "keybake", "version": 1, "tracks": []}'),
])
def test_an_empty_bake_names_the_file_as_typed(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    result = run_cli(["resample", name, "-o", "out.json"], cwd=str(tmp_path))
    line = assert_one_error(result, f"keybake: error: {name}: ", "at least one animated track")
    assert str(tmp_path) not in line


def test_a_usd_syntax_error_names_the_file_as_typed(tmp_path):
    (tmp_path / "bad.usda").write_text('#usda 1.0\ndef Xform "A" { foo }\n')
    result = run_cli(["inspect", "bad.usda"], cwd=str(tmp_path))
    line = assert_one_error(result, "keybake: error: bad.usda: ", "bad.usda:2:")
    assert str(tmp_path) not in line


def test_gltf_on_stdin_reads_its_external_buffer_from_the_current_folder(tmp_path):
    """``skinned.gltf`` keeps its keys in ``skinned.bin`` beside it; piped in, the .bin is found in the cwd."""
    import keybake

    for name in ("skinned.gltf", "skinned.bin"):
        shutil.copy(os.path.join(GLTF, name), tmp_path / name)
    with open(tmp_path / "skinned.gltf", "rb") as f:
        result = run_cli(["resample", "-", "--input-format", "gltf", "-o", "-", "--method", "source",
                          "--times", "0,5,24"], input=f.read(), cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    piped = {t["name"]: t for t in json.loads(result.stdout)["tracks"]}
    by_path = keybake.resample(keybake.load(str(tmp_path / "skinned.gltf")), times=[0, 5, 24], method="source")
    assert set(piped) == {t.name for t in by_path.tracks}
    for track in by_path.tracks:
        np.testing.assert_array_equal(piped[track.name]["rotation"], track.rotation)
        np.testing.assert_array_equal(piped[track.name]["translation"], track.translation)


MESH_OVER = """#usda 1.0
(
    subLayers = [@./base.usda@]
)
over "W"
{
    def Mesh "Geo"
    {
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
    }
}
"""


@pytest.mark.parametrize("out", ["flat.usda", "flat.usdc"])
def test_flatten_from_stdin_keeps_the_whole_stage(tmp_path, out):
    """Found: ``cat scene.usda | keybake resample - -o flat.usda --usd-layout flatten`` dropped the mesh (exit 0)."""
    (tmp_path / "base.usda").write_text(BASE)
    (tmp_path / "scene.usda").write_text(MESH_OVER)
    result = run_cli(["resample", "-", "--input-format", "usd", "-o", out, "--usd-layout", "flatten",
                      "--times", "0,5,10", "--method", "source"], input=MESH_OVER.encode(), cwd=str(tmp_path))
    assert result.code == 0 and result.stderr == "", result.stderr
    flat, src = Usd.Stage.Open(str(tmp_path / out)), Usd.Stage.Open(str(tmp_path / "scene.usda"))
    assert [str(p.GetPath()) for p in flat.Traverse()] == [str(p.GetPath()) for p in src.Traverse()]
    assert list(flat.GetPrimAtPath("/W/Geo").GetAttribute("points").Get()) == \
        list(src.GetPrimAtPath("/W/Geo").GetAttribute("points").Get())
    for t in (0, 5, 10):
        np.testing.assert_allclose(_oracle(str(tmp_path / out), t), _oracle(str(tmp_path / "scene.usda"), t),
                                   rtol=0, atol=1e-12)


def test_an_overlay_from_stdin_says_it_holds_only_the_baked_prims(tmp_path):
    (tmp_path / "base.usda").write_text(BASE)
    result = run_cli(["resample", "-", "--input-format", "usd", "-o", "over.usda", "--times", "0,10"],
                     input=MESH_OVER.encode(), cwd=str(tmp_path))
    assert result.code == 0
    assert result.stderr.splitlines() == [
        "keybake: warning: over.usda: the input came from standard input, which a USD overlay cannot sublayer: "
        "the output holds only the baked prims (use --usd-layout flatten to keep the whole stage, or read the "
        "input by its path)"]
    assert Usd.Stage.Open(str(tmp_path / "over.usda")).GetPrimAtPath("/W")


def test_a_gltf_from_stdin_says_its_meshes_are_not_in_the_output(tmp_path):
    for name in ("skinned.gltf", "skinned.bin"):
        shutil.copy(os.path.join(GLTF, name), tmp_path / name)
    with open(tmp_path / "skinned.gltf", "rb") as f:
        result = run_cli(["resample", "-", "--input-format", "gltf", "-o", "out.glb"], input=f.read(),
                         cwd=str(tmp_path))
    assert result.code == 0
    (line,) = result.stderr.splitlines()
    assert line.startswith("keybake: warning: out.glb: ") and "without its meshes, skins or materials" in line


@pytest.mark.parametrize("name, what", [("hierarchy.glb", "got binary glTF (.glb) data"),
                                        ("skinned.gltf", 'got glTF JSON (an "asset" object, no "format")')])
def test_gltf_on_stdin_without_input_format_is_named(tmp_path, name, what):
    """Found: a .glb piped in without --input-format gave 'str is not valid UTF-8: surrogates not allowed'."""
    with open(os.path.join(GLTF, name), "rb") as f:
        result = run_cli(["inspect", "-"], input=f.read(), cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: -: --input-format: expected keybake JSON, " + what)
