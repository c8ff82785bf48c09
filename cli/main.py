"""The ``keybake`` command group and its entry point."""
from __future__ import annotations

import sys

import click

import keybake

from .commands import convert, diff, inspect_cmd, resample
from .session import EXIT_BROKEN_PIPE, EXIT_ERROR, EXIT_INTERRUPTED, fail, silence_stdout


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(keybake.__version__, prog_name="keybake")
def cli():
    """Resample keyframed 3D transforms with rotation-correct interpolation.

    Reads and writes keybake JSON and OpenUSD (.usda/.usdc/.usd; .usdz read
    only). '-' is stdin/stdout (JSON unless --input-format/--output-format).
    """


for command in (resample, convert, inspect_cmd, diff):
    cli.add_command(command)


def _flag(param) -> str:
    """An option as users type it (its longest spelling), or an argument's metavar."""
    if isinstance(param, click.Option):
        return max(param.opts, key=len)
    return param.human_readable_name if param is not None else ""


def _bad_parameter(e: click.BadParameter) -> str:
    """``--method: expected one of slerp, …, got 'foo'`` from click's wording."""
    where = _flag(e.param) or (e.param_hint if isinstance(e.param_hint, str) else "")
    what = " ".join(str(e.message).split())
    ptype = getattr(e.param, "type", None)
    if isinstance(ptype, click.Choice) and " is not one of " in what:
        got = what.split(" is not one of ")[0]
        what = f"expected one of {', '.join(map(str, ptype.choices))}, got {got}"
    elif isinstance(ptype, (click.types.FloatParamType, click.types.IntParamType)) and " is not a valid " in what:
        got, kind = what.split(" is not a valid ")
        what = f"expected {'a number' if kind.startswith('float') else 'a whole number'}, got {got}"
    return f"{where}: {what}" if where else what


def main(argv=None):
    """Console entry point: every refusal is one ``keybake: error:`` line.

    Exit status: 0 success, 1 ``diff`` found a difference, 2 the job could not
    be done, 130 interrupted (Ctrl-C), 141 stdout closed early (``| head``).
    """
    try:
        rv = cli.main(args=argv, prog_name="keybake", standalone_mode=False)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except click.Abort as e:  # click turns Ctrl-C outside a session into Abort
        if isinstance(e.__context__, KeyboardInterrupt):
            fail("interrupted", EXIT_INTERRUPTED)
        fail("aborted")
    except click.exceptions.NoArgsIsHelpError as e:  # plain `keybake`: the help, as click shows it
        click.echo(e.ctx.get_help(), err=True)
        sys.exit(EXIT_ERROR)
    except click.MissingParameter as e:
        fail(f"{e.ctx.command_path if e.ctx else 'keybake'}: {e.format_message()} (see --help)")
    except click.BadParameter as e:
        fail(f"{_bad_parameter(e)} (see {e.ctx.command_path if e.ctx else 'keybake'} --help)")
    except click.UsageError as e:
        where = e.ctx.command_path if e.ctx else "keybake"
        fail(f"{where}: {e.format_message()} (see --help)")
    except click.ClickException as e:
        fail(e.format_message())
    except KeyboardInterrupt:
        fail("interrupted", EXIT_INTERRUPTED)
    except BrokenPipeError:
        silence_stdout()
        sys.exit(EXIT_BROKEN_PIPE)
    try:
        if sys.stdout is not None:  # None when started with stdout closed (>&-)
            sys.stdout.flush()
    except BrokenPipeError:
        silence_stdout()
        sys.exit(EXIT_BROKEN_PIPE)
    sys.exit(rv or 0)


if __name__ == "__main__":  # pragma: no cover
    main()
