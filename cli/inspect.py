"""``keybake inspect``: read -> :func:`keybake.report.inspect_animation` -> print."""
from __future__ import annotations

import json

import click

import keybake
from keybake.fidelity import measure_fidelity
from keybake.report import RunReport, inspect_animation

from .options import FormatCommand, common_options, input_options, json_option, report_option
from .reporting import emit_report
from .session import session


def _print_report(report: dict) -> None:
    click.echo(f"timeCodesPerSecond {report['timeCodesPerSecond']:g}  framesPerSecond {report['framesPerSecond']:g}  "
               f"keys {report['keyRange'][0]:g}..{report['keyRange'][1]:g}  tracks {report['trackCount']}")
    for t in report["tracks"]:
        name = t["name"] + (f"[{t['joint']}]" if t["joint"] else "")
        click.echo(f"{name}: {t['keys']} keys {t['start']:g}..{t['end']:g}  {t['source']}  "
                   f"max step {t['maxAngularStepDeg']:.3f} deg")
        for w in t["warnings"]:
            click.echo(f"  warning: {w}")
    for w in report["warnings"]:
        click.echo(f"warning: {w}")


def _add_fidelity(anim, report: dict) -> None:
    """Per track, how far the default method departs from the source's own interpolation (tracks with an origin)."""
    method = keybake.RESAMPLE_DEFAULTS["method"]
    tol = keybake.RESAMPLE_DEFAULTS["fidelity_tol"]
    figures = {e["track"]: e for e in measure_fidelity(anim.tracks, method, tol=tol)}
    for entry in report["tracks"]:
        label = entry["name"] + (f"[{entry['joint']}]" if entry["joint"] else "")
        fig = figures.get(label)
        entry["sourceFidelity"] = None if fig is None else {"method": method, **fig}
        if fig is not None and fig["exceeds"]:
            entry["warnings"].append(f"{method} departs from the source's own interpolation by "
                                     f"{fig['maxRotDeg']:.4g} deg / {max(fig['maxPos'], fig['maxScale']):.4g} units "
                                     f"near t={fig['time']:g} (--method source follows it)")


@click.command("inspect", cls=FormatCommand, roles=("input",))
@click.argument("input_path", metavar="INPUT")
@json_option
@input_options
@report_option
@common_options
def command(input_path, as_json, input_format, select, report, **kw):
    """List tracks, key counts, time ranges, sources and warnings.

    \b
    Examples:
      keybake inspect shot.usda
      keybake inspect skel.usda --select '/Root/Anim[hip]' --json | jq '.tracks[].keys'
      keybake inspect shot.json --report inspect.json
    """
    with session(**kw) as s:
        anim = s.load(input_path, input_format=input_format, select=select)
        facts = inspect_animation(anim, load_warnings=s.warnings)
        _add_fidelity(anim, facts)
        if report:
            emit_report(RunReport("inspect").set(inputs=[input_path], warnings=list(s.warnings), tracks=facts["tracks"],
                                                 keysIn=sum(t["keys"] for t in facts["tracks"])), report)
            if report == "-":
                return
        report = facts
        if as_json:
            click.echo(json.dumps(report, indent=2))
        else:
            _print_report(report)
