"""Reader/writer options only for the format that declares them; ``--select`` judged in one place;
JSON errors located by structured fields (issue 8, items 2 and 4)."""
from __future__ import annotations

import pytest

import keybake
from keybake.errors import KeybakeError, KeybakeWarning
from keybake.formats.json_format import loads_json

from errorcases import GOOD, assert_one_error, assert_untouched, doc_bytes, good, run_cli, snapshot
from usdhelpers import fx

# -- a writer option for a format that does not take it: refused, nothing written --------------

WRONG_FORMAT = {
    "usd-ops-json": (["resample", "in.json", "-o", "out.json", "--usd-ops", "matrix"],
                     "keybake: error: --usd-ops: only for USD output, got JSON output out.json"),
    "usd-layout-json": (["resample", "in.json", "-o", "out.json", "--usd-layout", "delta"],
                        "keybake: error: --usd-layout: only for USD output, got JSON output out.json"),
    "precision-json": (["convert", "in.json", "-o", "out.json", "--precision", "float"],
                       "keybake: error: --precision: only for USD output, got JSON output out.json"),
    "default-value-given": (["convert", "in.json", "-o", "out.json", "--usd-ops", "trs"],
                            "keybake: error: --usd-ops: only for USD output, got JSON output out.json"),
    "stdout": (["resample", "in.json", "-o", "-", "--usd-ops", "euler"],
               "keybake: error: --usd-ops: only for USD output, got JSON output -"),
    "batch": (["resample", "in.json", "--out-dir", ".", "--output-format", "json", "--usd-layout", "flatten"],
              "keybake: error: --usd-layout: only for USD output, got JSON output "),
}


@pytest.mark.parametrize("args, message", WRONG_FORMAT.values(), ids=WRONG_FORMAT.keys())
def test_writer_option_for_another_format_is_refused(tmp_path, args, message):
    (tmp_path / "in.json").write_bytes(doc_bytes(GOOD))
    out = snapshot(tmp_path)
    line = assert_one_error(run_cli(args, cwd=str(tmp_path)), message)
    assert line.startswith(message)
    assert_untouched(out)


def test_defaults_of_writer_options_never_reach_a_format_without_them(tmp_path):
    (tmp_path / "in.json").write_bytes(doc_bytes(GOOD))
    for command in (["resample", "in.json", "-o", "a.json"], ["convert", "in.json", "-o", "b.json"]):
        r = run_cli(command, cwd=str(tmp_path))
        assert (r.code, r.stderr) == (0, "")


def test_library_refuses_an_option_the_format_does_not_declare(tmp_path):
    anim = loads_json(doc_bytes(GOOD), "in.json")
    target = tmp_path / "baked.json"
    with pytest.raises(KeybakeError) as e:
        keybake.save(anim, str(target), usd_ops="matrix")
    assert (e.value.param, e.value.file) == ("usd_ops", None)
    assert str(e.value) == f"usd_ops: only for USD output, got JSON output {target}"
    assert not target.exists()
    with pytest.raises(KeybakeError) as e:
        keybake.save(anim, str(tmp_path / "x.usda"), usd_ops="quaternion")
    assert e.value.param == "usd_ops" and e.value.what == "expected one of trs, matrix, euler, got 'quaternion'"
    with pytest.raises(KeybakeError) as e:
        keybake.save(anim, str(tmp_path / "x.json"), colour="red")
    assert e.value.param == "colour" and "got 'colour'" in e.value.what
    with pytest.raises(KeybakeError) as e:
        keybake.load(fx("trs.usda"), usd_ops="matrix")
    assert e.value.param == "usd_ops" and e.value.what.startswith("expected one of no options for USD input")


def test_an_option_the_format_declares_is_used(tmp_path):
    from pxr import Usd, UsdGeom

    anim = loads_json(doc_bytes(GOOD), "in.json")
    keybake.save(anim, str(tmp_path / "m.usda"), usd_ops="matrix")
    stage = Usd.Stage.Open(str(tmp_path / "m.usda"))
    ops = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Arm")).GetOrderedXformOps()
    assert [op.GetOpName() for op in ops] == ["xformOp:transform"]


# -- --select: one decision for every format --------------------------------------------------

@pytest.mark.parametrize("source", ["in.json", fx("trs.usda")], ids=["json", "usd"])
def test_a_selection_matching_nothing_warns_the_same_for_every_format(tmp_path, source):
    (tmp_path / "in.json").write_bytes(doc_bytes(GOOD))
    r = run_cli(["inspect", source, "--select", "/Nope*", "--json"], cwd=str(tmp_path))
    assert r.code == 0
    assert r.stderr == f"keybake: warning: {source}: --select: /Nope* matched no track\n"
    r = run_cli(["inspect", source, "--select", "/Nope*", "--strict"], cwd=str(tmp_path))
    assert_one_error(r, f"keybake: error: {source}: --select: /Nope* matched no track", "--strict")


def test_a_selection_keeps_only_matching_tracks_in_the_library(tmp_path):
    doc = good()
    doc["tracks"].append(dict(doc["tracks"][0], name="/World/Leg"))
    (tmp_path / "two.json").write_bytes(doc_bytes(doc))
    anim = keybake.load(str(tmp_path / "two.json"), select=["/World/L*"])
    assert [t.name for t in anim.tracks] == ["/World/Leg"]
    with pytest.warns(KeybakeWarning) as caught:
        assert keybake.load(str(tmp_path / "two.json"), select=["/x"]).tracks == ()
    (w,) = caught
    assert (w.message.param, w.message.file) == ("select", str(tmp_path / "two.json"))


# -- JSON locations are fields, not text -------------------------------------------------------

def _error(doc) -> KeybakeError:
    with pytest.raises(KeybakeError) as e:
        loads_json(doc_bytes(doc), "in.json")
    return e.value


def test_json_errors_carry_a_pointer_field():
    doc = good()
    doc["tracks"][0]["rotation"][1] = [0, 0, 0, 0]
    e = _error(doc)
    assert (e.file, e.pointer, e.where) == ("in.json", "/tracks/0/rotation/1", None)
    doc = good()
    doc["tracks"][0]["translation"][2] = [1, 2]
    e = _error(doc)
    assert e.pointer == "/tracks/0/translation/2" and e.where is None
    doc = good()
    del doc["tracks"][0]["rotation"]
    doc["tracks"][0]["euler"] = {"order": "XYZ", "degrees": [[0, 0, 0], [0, 1], [0, 0, 0]]}
    e = _error(doc)
    assert e.pointer == "/tracks/0/euler/degrees/1"
    doc = good()
    doc["tracks"].append(dict(doc["tracks"][0]))
    assert _error(doc).pointer == "/tracks/1/name"
    doc = good()
    doc["tracks"][0]["colour"] = "red"
    e = _error(doc)
    assert (e.pointer, e.what) == ("/tracks/0", "unexpected field(s): 'colour' was unexpected")


def test_json_matrix_errors_keep_the_models_key_and_add_the_pointer():
    doc = good()
    del doc["tracks"][0]["rotation"], doc["tracks"][0]["translation"], doc["tracks"][0]["scale"]
    eye = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    singular = [[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    doc["tracks"][0]["matrix"] = [eye, singular, eye]
    e = _error(doc)
    assert (e.pointer, e.key) == ("/tracks/0/matrix/1", 1)


def test_the_wrong_format_option_is_refused_before_the_input_is_read(tmp_path):
    r = run_cli(["resample", "missing.json", "-o", "out.json", "--usd-ops", "matrix"], cwd=str(tmp_path))
    assert_one_error(r, "keybake: error: --usd-ops: only for USD output, got JSON output out.json")
