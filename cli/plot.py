"""``keybake plot``: read one or two animations -> :func:`keybake.plot.plot_animations` -> an image."""
from __future__ import annotations

import os

import click

from keybake.formats import check_side_file
from keybake.report import RunReport

from .options import FormatCommand, common_options, input_options, method_option, report_option
from .reporting import check_report, emit_report, make_parents
from .session import session


def _channels(ctx, param, value):
    return tuple(c.strip() for c in value.split(",") if c.strip())


@click.command("plot", cls=FormatCommand, roles=("input",))
@click.argument("inputs", nargs=-1, required=True, metavar="IN [IN2]")
@click.option("-o", "--output", metavar="FILE", required=True, help="Image to write: .png, .svg or .pdf.")
@click.option("--channels", default="translate,rotate,scale,speed", show_default=True, callback=_channels,
              help="Rows to draw, comma-separated: translate, rotate (Euler, the track's order), scale, speed.")
@method_option("How curves are evaluated between keys", "slerp")
@click.option("--compare-method", type=str, metavar="M",
              help="Overlay IN evaluated with method M too, and the deviation (without IN2).")
@click.option("--fps", type=float, help="Curve samples per second (default: 400 per track, plus the keys).")
@click.option("--parents", is_flag=True, help="Create missing parent folders of -o FILE.")
@input_options
@report_option
@common_options
def command(inputs, output, channels, method, compare_method, fps, parents, input_format, select, report, **kw):
    """Draw graph-editor curves of IN (and IN2 overlaid, with their deviation).

    One column per track (the first 6), one row per channel: translation
    x/y/z, rotation as Euler angles (degrees, the track's order, filtered
    to stay continuous), scale, linear and angular speed; key markers on
    IN's curves; a shared time axis in seconds. With IN2 or
    --compare-method, the second curves are dashed and a last row shows
    the deviation (rotation angle in degrees, position distance in units).
    Needs matplotlib: pip install "keybake[plot]".

    \b
    Examples:
      keybake plot shot.json -o curves.png
      keybake plot shot.json baked.json -o compare.svg --channels rotate,speed
      keybake plot shot.json -o methods.pdf --compare-method screw --select '/World/Arm'
    """
    from keybake.methods import METHODS
    from keybake.plot import plot_animations

    with session(**kw) as s:
        if len(inputs) > 2:
            raise click.UsageError(f"expected one or two inputs, got {len(inputs)}")
        if compare_method is not None and compare_method not in METHODS:
            raise click.UsageError(f"--compare-method: expected one of {', '.join(METHODS)}, got {compare_method!r}")
        if len(inputs) == 2 and compare_method:
            raise click.UsageError("IN2 and --compare-method are exclusive; expected one way to compare")
        check_report(report, [output], inputs)
        check_side_file(output, inputs=inputs, param="output", what="the plot")
        if parents:
            make_parents(output)
        anims = [s.load(p, input_format=input_format, select=select) for p in inputs]
        if compare_method:
            labels = (f"{os.path.basename(inputs[0])} ({method})", f"{compare_method}")
        else:
            labels = tuple(os.path.basename(p) for p in inputs) + ("",)
        plot_animations(output, anims[0], anims[1] if len(anims) > 1 else None, labels=labels[:2],
                        channels=channels, method=method, second_method=compare_method, fps=fps)
        if report:
            emit_report(RunReport("plot").set(inputs=list(inputs), outputs=[output], warnings=list(s.warnings),
                                              tracks=sum(len(a.tracks) for a in anims[:1])), report)
