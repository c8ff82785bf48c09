"""One place that turns library errors and warnings into CLI output.

Every command runs inside :func:`session`: warnings are printed as
``keybake: warning: …`` (or raised under ``--strict``), a
:class:`~keybake.KeybakeError` becomes one ``keybake: error: …`` line and
exit status 2, and tracebacks appear only with ``--debug``.
"""
from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import warnings

import click

import keybake
from keybake.errors import KeybakeError, KeybakeWarning
from keybake.formats import check_output

from .flags import flag_for

EXIT_DIFFERENT = 1
EXIT_ERROR = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report Ctrl-C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as shells report a reader that went away


_GIVEN = (click.core.ParameterSource.COMMANDLINE, click.core.ParameterSource.ENVIRONMENT)


class Session:
    """What a command needs: the flags, and loaders/savers that report errors.

    :meth:`load` and :meth:`save` pass on the reader/writer options of the
    formats (``--usd-ops``…) that the user actually gave, so a default never
    reaches a format that does not take it, and one given for the wrong
    format is refused by the library with the option's name.
    """

    def __init__(self, quiet=False, debug=False, strict=False):
        self.quiet, self.debug, self.strict = quiet, debug, strict
        self.warnings: list[str] = []
        self.ctx = click.get_current_context(silent=True)
        self.flag_for = flag_for(self.ctx)

    def given(self, role: str) -> dict:
        """The format options for ``role`` ("input"/"output") given on the command line."""
        command = self.ctx.command if self.ctx is not None else None
        if command is None or not hasattr(command, "format_option_params"):
            return {}
        return {p.name: self.ctx.params[p.name] for p in command.format_option_params(self.ctx, role)
                if self.ctx.get_parameter_source(p.name) in _GIVEN}

    def load(self, path, *, input_format=None, select=()):
        return keybake.load(path, format=input_format, select=list(select) or None, **self.given("input"))

    def check_output(self, path, *, output_format=None) -> None:
        """Refuse now what :meth:`save` would refuse after the bake (folder, format, options)."""
        check_output(path, output_format, **self.given("output"))

    def save(self, animation, path, *, output_format=None):
        keybake.save(animation, path, format=output_format, **self.given("output"))

    def progress(self, message: str) -> None:
        if not self.quiet and sys.stderr.isatty():
            click.echo(message, err=True)


def _on_warning(session: Session):
    def show(message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, KeybakeWarning):
            # numpy's RuntimeWarnings and the like are not the user's business
            # (results are checked to be finite); show them only with --debug
            if session.debug:
                click.echo(f"keybake: debug: {category.__name__}: {message} ({filename}:{lineno})", err=True)
            return
        text = _one_line(message.render(session.flag_for) if isinstance(message, KeybakeWarning) else str(message))
        session.warnings.append(text)
        if not session.quiet:
            click.echo(f"keybake: warning: {text}", err=True)

    return show


def _terminate(signum, frame):  # let atomic writers clean up on SIGTERM
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def session(quiet=False, debug=False, strict=False, **_):
    """Run a command body; map library errors to exit codes.

    KeybakeError (and a warning under ``--strict``) -> one line, exit 2;
    Ctrl-C -> one line, exit 130; a closed stdout (``| head``) -> silent,
    exit 141; an OSError or any other unexpected exception -> one line,
    exit 2.  ``--debug`` re-raises instead, with the traceback.  Temporary
    output files are removed by the writers' own cleanup before we get here.
    """
    s = Session(quiet, debug, strict)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error" if strict else "always", KeybakeWarning)
            warnings.showwarning = _on_warning(s)
            yield s
    except KeybakeError as e:
        if debug:
            raise
        fail(e.render(s.flag_for))
    except KeybakeWarning as e:
        if debug:
            raise
        fail(f"{e.render(s.flag_for)} (a warning; --strict makes warnings errors)")
    except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
        raise  # usage errors: cli/main.py words them
    except KeyboardInterrupt:
        if debug:
            raise
        fail("interrupted", EXIT_INTERRUPTED)
    except BrokenPipeError:
        silence_stdout()
        sys.exit(EXIT_BROKEN_PIPE)
    except MemoryError:
        if debug:
            raise
        fail("out of memory; expected a smaller job (lower --max-samples or split the input)")
    except OSError as e:
        if debug:
            raise
        if e.errno == errno.EPIPE:
            silence_stdout()
            sys.exit(EXIT_BROKEN_PIPE)
        reason = e.strerror or str(e)
        fail(f"{e.filename}: {reason}" if e.filename is not None else reason)
    except Exception as e:  # a bug: still one line, but say so
        if debug:
            raise
        fail(f"internal error: {type(e).__name__}: {e}; this is a bug in keybake, "
             f"rerun with --debug for a traceback and report it")
    finally:
        signal.signal(signal.SIGTERM, previous)


def fail(text: str, code: int = EXIT_ERROR):
    """Print one ``keybake: error:`` line and exit with ``code``."""
    click.echo(f"keybake: error: {_one_line(text)}", err=True)
    sys.exit(code)


def silence_stdout() -> None:
    """After EPIPE: point stdout at /dev/null so the exit flush cannot fail."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _one_line(text: str) -> str:
    return " ".join(text.split())
