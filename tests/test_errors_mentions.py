"""WHAT can name parameters as ``{name}`` placeholders: the library prints names, the CLI its flags."""
from __future__ import annotations

from click.testing import CliRunner

from keybake.errors import KeybakeError, KeybakeWarning


def test_library_spelling_is_the_parameter_name():
    e = KeybakeError("expected one of {fps} and {step}, got both", param="step", mentions=("fps", "step"))
    assert e.what == "expected one of fps and step, got both"
    assert str(e) == "step: expected one of fps and step, got both"


def test_a_flag_mapping_spells_every_mention_and_the_where():
    e = KeybakeWarning("raise the limit with {max_samples}", param="max_samples", mentions=("max_samples",))
    flag = {"max_samples": "--max-samples"}.get
    assert e.render(flag) == "--max-samples: raise the limit with --max-samples"


def test_braces_in_data_are_not_placeholders():
    e = KeybakeError("input /a/{x}/b.usda: use {usd_layout} flatten", mentions=("usd_layout",))
    assert e.render(lambda p: "--usd-layout") == "input /a/{x}/b.usda: use --usd-layout flatten"


def test_the_cli_prints_flags_inside_what(tmp_path):
    from keybake.cli.main import cli

    src = tmp_path / "in.usda"
    src.write_text('#usda 1.0\n(\n    startTimeCode = 0\n    endTimeCode = 1\n)\n'
                   'def Xform "A"\n{\n    double3 xformOp:translate.timeSamples = {0: (0, 0, 0), 1: (1, 0, 0)}\n'
                   '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    before = src.read_bytes()
    r = CliRunner().invoke(cli, ["resample", str(src), "-o", str(src), "--usd-layout", "delta"])
    assert r.exit_code == 2
    assert "(or --usd-layout flatten to replace the input)" in r.stderr, r.stderr
    assert src.read_bytes() == before
