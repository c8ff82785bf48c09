"""Shared click options (one definition each, reused by every command)."""
from __future__ import annotations

import click

from keybake.methods import METHODS
from keybake.sampling import EXTRAPOLATIONS, MAX_SAMPLES


def _compose(*decorators):
    def apply(f):
        for d in reversed(decorators):
            f = d(f)
        return f

    return apply


def _float_list(ctx, param, value):
    if value is None:
        return None
    try:
        return [float(x) for x in value.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated numbers, got {value!r}") from None


class MethodType(click.ParamType):
    """A method name, checked against the live ``keybake.methods.METHODS`` when parsed (run-time registrations count)."""

    name = "method"

    def convert(self, value, param, ctx):
        if value not in METHODS:
            self.fail(f"expected one of {', '.join(METHODS)}, got {value!r}", param, ctx)
        return value

    def get_metavar(self, param, ctx=None):
        return "[" + "|".join(METHODS) + "]"


class _MethodOption(click.Option):
    """An option whose help lists the methods registered when the help is shown."""

    def get_help_record(self, ctx):
        listing = "; ".join(f"{m.name}: {m.summary}" for m in METHODS.values())
        self.help = f"{self.lead} ({listing})."
        return super().get_help_record(ctx)


def method_option(lead: str = "Interpolation"):
    """The shared ``--method`` option; ``lead`` starts its help."""
    def apply(f):
        f = click.option("--method", cls=_MethodOption, type=MethodType(), default="slerp", show_default=True)(f)
        next(p for p in f.__click_params__ if p.name == "method").lead = lead
        return f

    return apply


common_options = _compose(
    click.option("-q", "--quiet", is_flag=True, help="Print no warnings or progress."),
    click.option("--debug", is_flag=True, help="Show tracebacks on errors."),
    click.option("--strict", is_flag=True, help="Treat warnings as errors (exit 2, nothing written)."),
)

input_options = _compose(
    click.option("--input-format", type=click.Choice(["json", "usd"]), help="Input format (default: by extension; stdin: json)."),
    click.option("--select", "select", multiple=True, metavar="GLOB", help="Only tracks whose prim path matches GLOB (repeatable)."),
)

output_options = _compose(
    click.option("-o", "--output", metavar="FILE", help="Output file ('-' for stdout)."),
    click.option("--output-format", type=click.Choice(["json", "usd"]), help="Output format (default: by extension; stdout: json)."),
    click.option("--usd-ops", type=click.Choice(["trs", "matrix", "euler"]), default="trs", show_default=True,
                 help="USD ops to author: translate/orient/scale, one transform matrix, or translate/rotate<order>/scale."),
    click.option("--usd-layout", type=click.Choice(["overlay", "flatten", "delta"]), default="overlay", show_default=True,
                 help="USD output: an overlay sublayering the input, one flattened stage, or only the overs."),
    click.option("--precision", type=click.Choice(["double", "float"]), default="double", show_default=True,
                 help="Precision of authored USD values."),
)

sampling_options = _compose(
    click.option("--fps", type=float, help="Samples per second (default: the source's framesPerSecond)."),
    click.option("--step", type=float, help="Time codes between samples (instead of --fps)."),
    click.option("--times", callback=_float_list, metavar="LIST", help="Explicit comma-separated sample times."),
    click.option("--start", type=float, help="First sample time (default: source start, else first key)."),
    click.option("--end", type=float, help="Last sample time (default: source end, else last key)."),
    method_option(),
    click.option("--keep-keys", is_flag=True, help="Also sample at every original key time in range."),
    click.option("--extrapolate", type=click.Choice(list(EXTRAPOLATIONS)), default="hold", show_default=True,
                 help="Outside a track's keys."),
    click.option("--max-samples", type=int, default=MAX_SAMPLES, show_default=True,
                 help="Refuse when samples x tracks exceeds this."),
)
