"""The documentation inside the repository: its example loads and means what
it says, and its links stay inside the repository.

The JSON example of docs/json-format.md is read twice: by keybake, and
independently here with the ``json`` module plus scipy for the rotation
forms (Euler angles, axis-angle, matrices); the two readings must agree.
"""
from __future__ import annotations

import glob
import json
import os
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import keybake

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(REPO, "docs")
PAGES = sorted(glob.glob(os.path.join(DOCS, "*.md")))
README = os.path.join(REPO, "README.md")
EXAMPLE_MARK = "<!-- example: complete"
#: [text](target) — inline Markdown links, not inside code spans
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def example_text() -> str:
    """The ```json block that follows the example marker in docs/json-format.md."""
    text = _read(os.path.join(DOCS, "json-format.md"))
    assert text.count(EXAMPLE_MARK) == 1, "mark exactly one complete example"
    after = text[text.index(EXAMPLE_MARK):]
    m = re.search(r"-->\s*\n```json\n(.*?)\n```", after, re.S)
    assert m, "the example marker must be followed by a ```json block"
    return m.group(1)


# --------------------------------------------------------------------------
# an independent reading of the format, as docs/json-format.md states it
# --------------------------------------------------------------------------

def _rows(raw, key, n, default):
    rows = np.asarray(raw.get(key, [default]), dtype=float)
    assert len(rows) in (1, n), f"{key}: the docs allow 1 or {n} rows"
    return np.broadcast_to(rows, (n, rows.shape[1]))


def _xyzw_to_wxyz(q):
    return np.concatenate([q[:, 3:], q[:, :3]], axis=1)


def expected_track(raw: dict):
    """(translation, rotation w-first, scale) per key from the JSON, without keybake."""
    n = len(raw["times"])
    if "matrix" in raw:
        m = np.broadcast_to(np.asarray(raw["matrix"], dtype=float), (n, 4, 4))
        translation = m[:, :3, 3]  # row-major, column vectors: translation in the last column
        scale = np.linalg.norm(m[:, :3, :3], axis=1)  # column lengths (no mirror in the example)
        rotation = _xyzw_to_wxyz(Rotation.from_matrix(m[:, :3, :3] / scale[:, None, :]).as_quat())
        return translation, rotation, scale
    translation = _rows(raw, "translation", n, [0, 0, 0])
    scale = _rows(raw, "scale", n, [1, 1, 1])
    if "euler" in raw:
        order = raw["euler"]["order"]
        deg = _rows(raw["euler"], "degrees", n, None)  # listed x, y, z
        by_axis = deg[:, ["XYZ".index(a) for a in order]]  # in the order they are applied
        rotation = _xyzw_to_wxyz(Rotation.from_euler(order.lower(), by_axis, degrees=True).as_quat())
    elif "axisAngle" in raw:
        aa = _rows(raw, "axisAngle", n, None)
        axis = aa[:, :3] / np.linalg.norm(aa[:, :3], axis=1, keepdims=True)
        rotation = _xyzw_to_wxyz(Rotation.from_rotvec(axis * np.radians(aa[:, 3:])).as_quat())
    else:
        q = _rows(raw, "rotation", n, [1, 0, 0, 0])
        rotation = q / np.linalg.norm(q, axis=1, keepdims=True)
    return translation, rotation, scale


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    path = tmp_path_factory.mktemp("docs") / "shot.json"
    path.write_text(example_text(), encoding="utf-8")
    return json.loads(example_text()), keybake.load(str(path))


def test_example_uses_every_field_and_every_rotation_form(example):
    doc, _ = example
    schema = json.loads(_read(os.path.join(REPO, "core", "schema", "keybake.schema.json")))
    assert set(doc) == set(schema["properties"])
    used = set().union(*(t.keys() for t in doc["tracks"]))
    assert used == set(schema["$defs"]["track"]["properties"])
    assert any(len(t.get("scale", [])) == 1 and len(t["times"]) > 1 for t in doc["tracks"]), "a constant row"


def test_example_top_level_is_read_as_written(example):
    doc, anim = example
    assert anim.time_codes_per_second == doc["timeCodesPerSecond"]
    assert anim.frames_per_second == doc["framesPerSecond"]
    assert anim.start_time_code == doc["startTimeCode"] and anim.end_time_code == doc["endTimeCode"]
    assert anim.metadata == {"upAxis": doc["upAxis"], "metersPerUnit": doc["metersPerUnit"]}
    assert anim.space == doc["space"]


def test_example_tracks_are_read_as_the_docs_say(example):
    doc, anim = example
    assert [(t.name, t.joint, t.parent) for t in anim.tracks] == \
        [(r["name"], r.get("joint"), r.get("parent")) for r in doc["tracks"]]
    for raw, track in zip(doc["tracks"], anim.tracks):
        translation, rotation, scale = expected_track(raw)
        np.testing.assert_array_equal(track.times, raw["times"])
        np.testing.assert_allclose(track.translation, translation, atol=1e-12, err_msg=raw["name"])
        np.testing.assert_allclose(track.scale, scale, atol=1e-12, err_msg=raw["name"])
        same = np.abs(np.sum(track.rotation * rotation, axis=1))  # q and -q are one rotation
        np.testing.assert_allclose(same, 1.0, atol=1e-12, err_msg=raw["name"])
        if "euler" in raw:  # authored angles are kept, spins included
            np.testing.assert_array_equal(track.euler, raw["euler"]["degrees"])
            assert track.euler_order == raw["euler"]["order"]


def test_example_prose_door_key(example):
    """The prose: at 48 the door is turned 90 degrees about z, scaled by 2 and moved to (3, 0, 5)."""
    _, anim = example
    door = next(t for t in anim.tracks if t.name == "/World/Door")
    np.testing.assert_allclose(door.translation[1], [3, 0, 5], atol=1e-12)
    np.testing.assert_allclose(door.scale[1], [2, 2, 2], atol=1e-12)
    rotvec = Rotation.from_quat(np.r_[door.rotation[1][1:], door.rotation[1][0]]).as_rotvec(degrees=True)
    np.testing.assert_allclose(rotvec, [0, 0, 90], atol=1e-9)


def test_example_bakes_through_the_cli(example, tmp_path):
    from click.testing import CliRunner

    from keybake.cli.main import cli

    src = tmp_path / "shot.json"
    src.write_text(example_text(), encoding="utf-8")
    result = CliRunner().invoke(cli, ["resample", str(src), "-o", str(tmp_path / "baked.json"), "--fps", "60"])
    assert result.exit_code == 0, result.output
    baked = json.loads((tmp_path / "baked.json").read_text())
    assert len(baked["tracks"]) == 5 and len(baked["tracks"][0]["times"]) == 121  # 0..48 by 0.4


# --------------------------------------------------------------------------
# links
# --------------------------------------------------------------------------

def _links(path):
    text = re.sub(r"```.*?```", "", _read(path), flags=re.S)  # code blocks are not links
    text = re.sub(r"`[^`\n]*`", "", text)
    return LINK.findall(text)


def bad_links(page, root=REPO) -> list:
    """Links of ``page`` that are neither web URLs nor relative paths to existing files under ``root``."""
    bad = []
    for target in _links(page):
        if re.match(r"https?://", target) or target.startswith("#"):
            continue
        path = os.path.normpath(os.path.join(os.path.dirname(page), target.split("#")[0]))
        inside = os.path.commonpath([path, root]) == root
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or not inside or not os.path.exists(path):
            bad.append(target)
    return bad


@pytest.mark.parametrize("page", [README] + PAGES, ids=lambda p: os.path.relpath(p, REPO))
def test_every_relative_link_points_to_an_existing_file_in_the_repository(page):
    bad = bad_links(page)
    assert not bad, f"{os.path.relpath(page, REPO)}: links outside the repository or to missing files: {bad}"


def test_readme_links_only_into_the_repository_or_to_web_urls():
    for target in _links(README):
        assert re.match(r"https?://", target) or not re.match(r"[a-z][a-z0-9+.-]*:|/|\.\./", target), target


@pytest.mark.parametrize("page", [README] + PAGES, ids=lambda p: os.path.relpath(p, REPO))
def test_documentation_does_not_refer_to_internal_files(page):
    text = _read(page)
    assert not re.search(r"shared/|SPEC", text), f"{page} refers to something users do not have"


def test_index_lists_every_page():
    index = _read(os.path.join(DOCS, "index.md"))
    listed = {os.path.basename(t) for t in _links(os.path.join(DOCS, "index.md"))}
    missing = [os.path.basename(p) for p in PAGES if os.path.basename(p) not in listed | {"index.md"}]
    assert not missing and index, f"docs/index.md does not link {missing}"


def test_link_checker_catches_a_broken_and_an_outside_link(tmp_path):
    root = tmp_path / "repo"
    (root / "docs").mkdir(parents=True)
    (root / "docs" / "there.md").write_text("x")
    (tmp_path / "outside.md").write_text("x")
    page = root / "docs" / "page.md"
    page.write_text("[a](missing.md) [b](../../outside.md) [c](https://example.org) [d](there.md#part) "
                    "[e](file:///etc/passwd) `[f](code.md)`\n")
    assert bad_links(str(page), root=str(root)) == ["missing.md", "../../outside.md", "file:///etc/passwd"]


# --------------------------------------------------------------------------
# the messages quoted in docs/errors.md are real
# --------------------------------------------------------------------------

ERROR_INPUTS = os.path.join(REPO, "fixtures", "docs", "errors")


def console_examples(page) -> list:
    """[(command, [expected stderr lines])] of the ```console blocks of ``page``."""
    out = []
    for block in re.findall(r"```console\n(.*?)```", _read(page), re.S):
        for chunk in re.split(r"^\$ ", block, flags=re.M)[1:]:
            command, *lines = chunk.rstrip("\n").split("\n")
            out.append((command, lines))
    return out


ERROR_EXAMPLES = console_examples(os.path.join(DOCS, "errors.md"))
#: docs/usd.md quotes the writer's refusals, run in the same folder; checked the same way
USD_REFUSALS = [(c, lines) for c, lines in console_examples(os.path.join(DOCS, "usd.md"))
                if c.startswith("keybake ") and lines and all(x.startswith("keybake: ") for x in lines)]


def test_errors_page_quotes_enough_examples():
    assert len(ERROR_EXAMPLES) >= 20
    assert all(c.startswith("keybake ") for c, _ in ERROR_EXAMPLES)


def test_usd_page_quotes_the_writer_refusals():
    assert len(USD_REFUSALS) >= 4


#: Runs each command through keybake's console entry point in ONE process (one start-up for all);
#: prints [[stderr, exit status], ...] as JSON.
_DRIVER = """
import contextlib, io, json, shlex, sys
from keybake.cli.main import main
out = []
for command in json.load(sys.stdin):
    err = io.StringIO()
    code = 0
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            main(shlex.split(command)[1:])
        except SystemExit as e:
            code = e.code or 0
    out.append([err.getvalue(), code])
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def error_runs(tmp_path_factory):
    """{command: (stderr lines, exit status)} for every example, run in a copy of fixtures/docs/errors/."""
    import shutil
    import subprocess
    import sys

    work = tmp_path_factory.mktemp("docs") / "errors"
    shutil.copytree(ERROR_INPUTS, work)
    (work / "fixtures").symlink_to(os.path.join(REPO, "fixtures"), target_is_directory=True)
    commands = list(dict.fromkeys(c for c, _ in ERROR_EXAMPLES + USD_REFUSALS))
    proc = subprocess.run([sys.executable, "-c", _DRIVER], input=json.dumps(commands), cwd=work,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    runs = {}
    for command, (err, code) in zip(commands, json.loads(proc.stdout)):
        for prefix in {os.path.realpath(work) + os.sep, str(work) + os.sep}:
            err = err.replace(prefix, "/path/to/")
        runs[command] = (err.splitlines(), code)
    return runs


@pytest.mark.parametrize("command, expected", ERROR_EXAMPLES, ids=[c for c, _ in ERROR_EXAMPLES])
def test_errors_page_example_prints_what_the_page_says(command, expected, error_runs):
    lines, code = error_runs[command]
    assert lines == expected
    assert code == (2 if any(line.startswith("keybake: error:") for line in expected) else 0)


@pytest.mark.parametrize("command, expected", USD_REFUSALS, ids=[c for c, _ in USD_REFUSALS])
def test_usd_page_refusal_prints_what_the_page_says(command, expected, error_runs):
    lines, code = error_runs[command]
    assert (lines, code) == (expected, 2)


def test_schema_command_prints_the_shipped_schema():
    """docs/json-format.md says `keybake schema` prints keybake/schema/keybake.schema.json."""
    from click.testing import CliRunner

    from keybake.cli.main import cli

    result = CliRunner().invoke(cli, ["schema"])
    assert result.exit_code == 0, result.output
    shipped = json.loads(_read(os.path.join(REPO, "core", "schema", "keybake.schema.json")))
    assert json.loads(result.stdout) == shipped


def test_methods_page_example_registers_a_method_the_cli_uses(tmp_path):
    """docs/methods.md: the Halfway example, saved as halfway.py, bakes through --method halfway."""
    import subprocess
    import sys

    text = _read(os.path.join(DOCS, "methods.md"))
    code = re.search(r"## Adding a method.*?```python\n(.*?)```", text, re.S).group(1)
    script = tmp_path / "halfway.py"
    script.write_text(code, encoding="utf-8")
    proc = subprocess.run([sys.executable, str(script), "resample", "fixtures/examples/arm.json", "-o", "-",
                           "--step", "6", "--method", "halfway"], cwd=REPO, capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode()
    track = json.loads(proc.stdout)["tracks"][0]
    assert track["times"] == [0, 6, 12, 18, 24]
    assert [row[0] for row in track["translation"]] == [0, 1, 1, 2, 2]  # as the page says
