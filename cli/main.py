"""The ``keybake`` command group and its entry point."""
from __future__ import annotations

import sys

import click

import keybake

from . import convert, diff, inspect, plot, reduce, resample, schema, skin
from .flags import flag_of
from .options import global_options
from .registry import RegistryGroup, register_command
from .session import EXIT_BROKEN_PIPE, EXIT_ERROR, EXIT_INTERRUPTED, fail, silence_stdout


@click.group(cls=RegistryGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(keybake.__version__, prog_name="keybake")
@global_options
def cli(quiet, debug, strict):
    """Resample keyframed 3D transforms with rotation-correct interpolation.

    Reads and writes every registered format (keybake JSON, OpenUSD: see
    --input-format/--output-format of each command). '-' is stdin/stdout
    (JSON unless --input-format/--output-format). -q, --debug and --strict
    may come before the command (keybake -q resample ...) or after it.

    \b
    Examples:
      keybake resample shot.json -o baked.json --fps 60 --method screw
      keybake -q resample shots/ --out-dir baked --jobs 0 --report -
      keybake diff baked.json other.json --rot-tol 0.01
      keybake plot shot.json baked.json -o curves.png
    Shell completion (bash): eval "$(_KEYBAKE_COMPLETE=bash_source keybake)"
    """


# The built-in commands: one registration line each.
register_command(resample.command)
register_command(convert.command)
register_command(inspect.command)
register_command(diff.command)
register_command(reduce.command)
register_command(schema.command)
register_command(skin.command)
register_command(plot.command)


def _bad_parameter(e: click.BadParameter) -> str:
    """``--method: expected one of slerp, …, got 'foo'`` from click's wording."""
    where = flag_of(e.param) or (e.param_hint if isinstance(e.param_hint, str) else "")
    what = " ".join(str(e.message).split())
    ptype = getattr(e.param, "type", None)
    if isinstance(ptype, click.Choice) and " is not one of " in what:
        got = what.split(" is not one of ")[0]
        what = f"expected one of {', '.join(map(str, ptype.choices))}, got {got}"
    elif isinstance(ptype, (click.types.FloatParamType, click.types.IntParamType)) and " is not a valid " in what:
        got, kind = what.split(" is not a valid ")
        what = f"expected {'a number' if kind.startswith('float') else 'a whole number'}, got {got}"
    return f"{where}: {what}" if where else what


def _command(ctx) -> str:
    """The subcommand's name as typed (``resample``), or "" for the group itself."""
    names = []
    while ctx is not None and ctx.parent is not None:
        names.append(ctx.info_name)
        ctx = ctx.parent
    return " ".join(reversed(names))


def _usage(e: click.UsageError, what: str, *, where: str | None = None) -> str:
    """The one style of usage errors: ``COMMAND: WHAT (see keybake COMMAND --help)``.

    WHERE is the flag for a bad value (``--fps: expected a number, got 'x'``),
    else the subcommand; errors of the group itself have none.
    """
    command = _command(e.ctx)
    where = where if where is not None else command
    hint = f"(see keybake {command + ' ' if command else ''}--help)"
    return f"{where}: {what} {hint}" if where else f"{what} {hint}"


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
    except click.MissingParameter as e:  # a BadParameter, but worded by click as a whole sentence
        fail(_usage(e, e.format_message()))
    except click.BadParameter as e:
        fail(_usage(e, _bad_parameter(e), where=""))
    except click.UsageError as e:  # MissingParameter, NoSuchOption, our own UsageErrors
        fail(_usage(e, e.format_message()))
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
