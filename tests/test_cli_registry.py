"""Formats and commands are registry objects the CLI is built from (issue 8, items 2-3).

A throwaway format and a throwaway command are registered at run time, in
this process, and used through the command line: the format's extension,
``--input-format``/``--output-format`` value and its own reader/writer
options work as flags without any edit to keybake.cli.
"""
from __future__ import annotations

import json
import os

import click
import numpy as np
import pytest

import keybake
from keybake.formats import FORMATS, Format, Option, batch_target, register
from keybake.model import Animation, Track
from keybake.cli.registry import COMMANDS, register_command

from errorcases import GOOD, doc_bytes, run_cli

# -- a throwaway text format: one line per key, written and read independently of keybake's JSON


def _toy_write(animation, tmp_path, *, final_path, toy_header="plain"):
    with open(tmp_path, "w", encoding="utf-8") as f:
        f.write(f"TOY {toy_header} {float(animation.time_codes_per_second)!r}\n")
        for t in animation.tracks:
            f.write(f"track {t.name}\n")
            for row in np.column_stack([t.times, t.translation, t.rotation, t.scale]):
                f.write(" ".join(repr(float(x)) for x in row) + "\n")


def _toy_read(path, *, label=None, toy_units="1"):
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    _, _, tcps = lines[0].split()
    tracks, name, rows = [], None, []
    for line in lines[1:] + ["track -"]:
        if line.startswith("track "):
            if name is not None:
                a = np.array(rows, dtype=float)
                tracks.append(Track(name=name, times=a[:, 0], translation=a[:, 1:4] * float(toy_units),
                                    rotation=a[:, 4:8], scale=a[:, 8:11]))
            name, rows = line[6:], []
        else:
            rows.append([float(x) for x in line.split()])
    return Animation(tracks=tuple(tracks), time_codes_per_second=float(tcps), frames_per_second=float(tcps))


TOY = Format(name="toy", extensions=(".toy",), read=_toy_read, write=_toy_write, stdio_extension=".toy",
             reader_options=(Option("toy_units", default="1", choices=("1", "100"), help="Scale translations by this."),),
             writer_options=(Option("toy_header", default="plain", choices=("plain", "fancy"), help="First word."),))


@pytest.fixture
def toy():
    register(TOY)
    yield TOY
    FORMATS.pop("toy", None)


@pytest.fixture
def arm(tmp_path):
    path = tmp_path / "arm.json"
    path.write_bytes(doc_bytes(GOOD))
    return path


def test_a_format_registered_at_run_time_is_written_and_read_through_the_cli(toy, arm, tmp_path):
    r = run_cli(["convert", arm, "-o", tmp_path / "arm.toy", "--toy-header", "fancy"])
    assert r.code == 0, r.stderr
    text = (tmp_path / "arm.toy").read_text()
    assert text.startswith("TOY fancy 24.0\ntrack /World/Arm\n")
    r = run_cli(["convert", tmp_path / "arm.toy", "-o", tmp_path / "back.json"])
    assert r.code == 0, r.stderr
    (back,) = json.loads((tmp_path / "back.json").read_text())["tracks"]
    (want,) = GOOD["tracks"]
    assert back["times"] == want["times"] and back["translation"] == want["translation"]
    np.testing.assert_allclose(back["rotation"], want["rotation"], atol=0)


def test_its_reader_option_is_a_flag_of_commands_that_read(toy, arm, tmp_path):
    assert run_cli(["convert", arm, "-o", tmp_path / "arm.toy"]).code == 0
    r = run_cli(["convert", tmp_path / "arm.toy", "-o", tmp_path / "cm.json", "--toy-units", "100"])
    assert r.code == 0, r.stderr
    (track,) = json.loads((tmp_path / "cm.json").read_text())["tracks"]
    assert track["translation"] == [[0, 0, 0], [100, 0, 0], [200, 0, 0]]
    r = run_cli(["inspect", tmp_path / "arm.toy", "--toy-units", "100", "--json"])
    assert r.code == 0 and json.loads(r.stdout)["trackCount"] == 1


def test_its_name_is_a_format_choice_for_stdin_and_stdout(toy, arm):
    r = run_cli(["convert", arm, "-o", "-", "--output-format", "toy"])
    assert r.code == 0 and r.stdout.startswith(b"TOY plain ")
    again = run_cli(["inspect", "-", "--input-format", "toy", "--json"], input=r.stdout)
    assert again.code == 0, again.stderr
    assert json.loads(again.stdout)["tracks"][0]["keys"] == 3


def test_its_options_are_listed_in_help_under_the_format(toy):
    help_text = run_cli(["resample", "--help"]).stdout.decode()
    section = help_text.split("TOY output options:")[1]
    assert "--toy-header [plain|fancy]" in section and "[default: plain]" in section
    assert "--toy-units" in help_text.split("TOY input options:")[1]
    assert "--output-format [" in help_text and "|toy]" in help_text  # the registry, in order
    inspect_help = run_cli(["inspect", "--help"]).stdout.decode()
    assert "--toy-units" in inspect_help and "--toy-header" not in inspect_help  # inspect writes nothing


def test_without_the_registration_the_cli_does_not_know_it(arm, tmp_path):
    assert "toy" not in FORMATS
    r = run_cli(["convert", arm, "-o", tmp_path / "x.toy"])
    assert r.code == 2 and "unsupported extension '.toy'" in r.stderr
    r = run_cli(["convert", arm, "-o", tmp_path / "x.json", "--toy-header", "fancy"])
    assert r.code == 2 and "No such option" in r.stderr


# -- commands ------------------------------------------------------------------


@pytest.fixture
def hello():
    @click.command("hello")
    @click.argument("who")
    def command(who):
        """Say hello (a throwaway command)."""
        click.echo(f"hello {who}")

    register_command(command)
    yield command
    COMMANDS.pop("hello", None)


def test_a_command_registered_at_run_time_is_listed_and_runs(hello):
    assert "Say hello" in run_cli(["--help"]).stdout.decode()
    r = run_cli(["hello", "world"])
    assert (r.code, r.stdout) == (0, b"hello world\n")
    r = run_cli(["hello"])
    assert r.code == 2 and r.stderr.startswith("keybake: error: hello: Missing argument 'WHO'")


def test_schema_prints_the_shipped_json_schema_which_accepts_a_keybake_document():
    import jsonschema

    r = run_cli(["schema"])
    assert r.code == 0
    schema = json.loads(r.stdout)
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(GOOD)
    bad = dict(GOOD, version=2)
    assert list(jsonschema.Draft202012Validator(schema).iter_errors(bad))


# -- where a batch writes --------------------------------------------------------


@pytest.mark.parametrize("path, output_format, expected", [
    ("shots/a.json", None, "a.json"),
    ("shots/a.usdc", None, "a.usdc"),        # USD writes .usdc: kept
    ("shots/a.json", "usd", "a.usda"),       # JSON's extension is not USD's: USD's first
    ("shots/a.usdz", None, "a.usda"),        # .usdz is read only
    ("shots/a.usda", "json", "a.json"),
    ("-", None, "stdin.json"),
])
def test_batch_target_keeps_an_extension_the_output_format_writes(path, output_format, expected):
    assert batch_target(path, "out", output_format=output_format) == os.path.join("out", expected)


def test_batch_target_asks_a_format_registered_at_run_time(toy):
    assert batch_target("a.json", "out", output_format="toy") == os.path.join("out", "a.toy")
    assert batch_target("-", "out", input_format="toy") == os.path.join("out", "stdin.toy")


def test_an_option_name_means_one_thing_across_formats(toy):
    from keybake.formats import FORMATS as registry

    clash = Format(name="clash", extensions=(".clash",), read=_toy_read, write=_toy_write,
                   writer_options=(Option("toy_units", default="1"),))
    with pytest.raises(ValueError, match="'toy_units' is an input option of toy"):
        register(clash)
    with pytest.raises(ValueError, match="reserved"):
        register(Format(name="bad", extensions=(".bad",), read=_toy_read, write=_toy_write,
                        reader_options=(Option("select"),)))
    assert "clash" not in registry and "bad" not in registry


def test_its_reader_option_for_another_format_is_refused(toy, arm):
    from errorcases import assert_one_error

    r = run_cli(["inspect", arm, "--toy-units", "100"])
    line = assert_one_error(r, "keybake: error: --toy-units: only for TOY input, got JSON input ")
    assert line.endswith("arm.json")


# -- one style of usage errors (issue 10): ``COMMAND: WHAT (see keybake COMMAND --help)`` ------

@pytest.mark.parametrize("args, line", [
    (["resample"], "keybake: error: resample: Missing argument 'INPUT...'. (see keybake resample --help)"),
    (["convert", "a.json", "--qqq", "1"], "keybake: error: convert: No such option '--qqq'. (see keybake convert --help)"),
    (["resample", "a.json", "b.json", "-o", "x.json"],
     "keybake: error: resample: expected one INPUT with -o, got 2 (use --out-dir for a batch) (see keybake resample --help)"),
    (["diff", "a.json", "b.json", "--rot-tol", "x"],
     "keybake: error: --rot-tol: expected a number, got 'x' (see keybake diff --help)"),
    (["frobnicate"], "keybake: error: No such command 'frobnicate'. (see keybake --help)"),
], ids=["missing-argument", "no-such-option", "own-usage-error", "bad-value", "no-such-command"])
def test_usage_errors_name_the_command_once(args, line):
    assert run_cli(args).stderr == line + "\n"


def test_help_shows_the_librarys_defaults():
    from keybake.compare import DIFF_DEFAULTS

    resample_help = " ".join(run_cli(["resample", "--help"]).stdout.decode().split())
    assert f"[default: {keybake.RESAMPLE_DEFAULTS['max_samples']}]" in resample_help
    assert f"[default: {keybake.RESAMPLE_DEFAULTS['extrapolate']}]" in resample_help
    diff_help = " ".join(run_cli(["diff", "--help"]).stdout.decode().split())
    assert f"Degrees. [default: {DIFF_DEFAULTS['rot_tol']}]" in diff_help
