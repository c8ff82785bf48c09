"""``keybake diff``: read A and B -> :func:`keybake.compare.diff_animations` -> print; exit 1 if different."""
from __future__ import annotations

import json

import click

from keybake.compare import DIFF_MEASURES, diff_animations, mesh_hull_points
from keybake.report import RunReport

from .options import FormatCommand, common_options, diff_options, input_options, json_option, report_option
from .reporting import emit_report
from .session import EXIT_DIFFERENT, session

#: How each measure is printed: its word and unit.
_UNITS = {"rot_deg": ("rot", " deg"), "pos": ("pos", ""), "scale": ("scale", ""), "shell": ("shell", ""),
          "mesh": ("mesh", "")}


def _format_diff(d) -> str:
    if d.missing:
        return f"{d.label}: {d.missing}"
    parts = [f"{_UNITS[m][0]} {getattr(d, m):.6g}{_UNITS[m][1]}" for m in DIFF_MEASURES
             if getattr(d, m) is not None or m in ("rot_deg", "pos", "scale")]
    return f"{d.label}: " + "  ".join(parts)


def _format_failure(d, f, flag_for) -> str:
    """``  rot 2.5 deg > --rot-tol 0.01 by 2.49 at t=12``: which tolerance failed, by how much, and when."""
    word, unit = _UNITS[f.measure]
    value = "not finite" if f.value is None else f"{f.value:.6g}{unit}"
    by = "" if f.excess is None else f" by {f.excess:.6g}"
    when = "" if f.time is None else f" at t={f.time:g}"
    return f"  {word} {value} > {flag_for(f.param)} {f.tolerance:g}{by}{when}"


@click.command("diff", cls=FormatCommand, roles=("input",))
@click.argument("a", metavar="A")
@click.argument("b", metavar="B")
@diff_options
@json_option
@input_options
@report_option
@common_options
def command(a, b, method, rot_tol, pos_tol, scale_tol, shell, mesh, dist_tol, as_json, input_format, select,
            report, **kw):
    """Compare B with A at both files' key times and midpoints; exit 1 beyond tolerance.

    Per track, the worst over those times of: rot, the angle (degrees) of
    the rotation taking A's to B's; pos, the distance between the
    translations (scene units); scale, the largest absolute difference of a
    scale component; shell (--shell R), the largest displacement of the
    six points at distance R on each axis; mesh (--mesh FILE), the same
    for that mesh's vertices. Each value beyond its tolerance is printed
    with the tolerance, by how much, and the time of the worst sample.
    -q prints only the verdict; --json the same as JSON.

    \b
    Examples:
      keybake diff source.json baked.json
      keybake diff a.usda b.usda --rot-tol 0.01 --pos-tol 1e-4 --select '/World/*'
      keybake -q diff a.json b.json || echo "bakes differ"
      keybake diff a.json b.json --shell 10 --dist-tol 1e-3 --json | jq '.tracks[].failed'
    """
    with session(**kw) as s:
        anim_a = s.load(a, input_format=input_format, select=select)
        anim_b = s.load(b, input_format=input_format, select=select)
        points = mesh_hull_points(mesh) if mesh else None
        diffs = diff_animations(anim_a, anim_b, method=method, rot_tol=rot_tol, pos_tol=pos_tol,
                                scale_tol=scale_tol, dist_tol=dist_tol, shell=shell, mesh_points=points)
        different = any(d.different for d in diffs)
        if report:
            emit_report(RunReport("diff").set(inputs=[a, b], different=different, warnings=list(s.warnings),
                                              tracks=[d.as_dict() for d in diffs],
                                              keysIn=sum(d.keys_a for d in diffs), keysOut=sum(d.keys_b for d in diffs),
                                              samples=max((d.samples for d in diffs), default=0)), report)
        if report == "-":
            pass  # stdout holds the report
        elif as_json:
            click.echo(json.dumps({"different": different, "tracks": [d.as_dict() for d in diffs]}, indent=2))
        else:
            if not s.quiet:
                for d in diffs:
                    click.echo(_format_diff(d))
                    for f in d.failures:
                        click.echo(_format_failure(d, f, s.flag_for))
            click.echo("different" if different else "same within tolerance")
    if different:
        raise click.exceptions.Exit(EXIT_DIFFERENT)
