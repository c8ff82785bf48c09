"""One place that turns library errors and warnings into CLI output.

Every command runs inside :func:`session`: warnings are printed as
``keybake: warning: …`` (or raised under ``--strict``), a
:class:`~keybake.KeybakeError` becomes one ``keybake: error: …`` line and
exit status 2, and tracebacks appear only with ``--debug``.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import warnings

import click

import keybake
from keybake.errors import KeybakeError, KeybakeWarning

EXIT_DIFFERENT = 1
EXIT_ERROR = 2


class Session:
    """What a command needs: the flags, and loaders/savers that report errors."""

    def __init__(self, quiet=False, debug=False, strict=False):
        self.quiet, self.debug, self.strict = quiet, debug, strict
        self.warnings: list[str] = []

    def load(self, path, *, input_format=None, select=()):
        options = {"select": list(select)} if select else {}
        return keybake.load(path, format=input_format, **options)

    def save(self, animation, path, *, output_format=None, **usd_options):
        keybake.save(animation, path, format=output_format, **usd_options)

    def progress(self, message: str) -> None:
        if not self.quiet and sys.stderr.isatty():
            click.echo(message, err=True)


def _on_warning(session: Session):
    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        session.warnings.append(text)
        if not session.quiet:
            click.echo(f"keybake: warning: {text}", err=True)

    return show


def _terminate(signum, frame):  # let atomic writers clean up on SIGTERM
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def session(quiet=False, debug=False, strict=False, **_):
    """Run a command body; map library errors to exit codes."""
    s = Session(quiet, debug, strict)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error" if strict else "always", KeybakeWarning)
            warnings.showwarning = _on_warning(s)
            yield s
    except (KeybakeError, KeybakeWarning) as e:
        if debug:
            raise
        prefix = "" if isinstance(e, KeybakeError) else "(--strict) "
        click.echo(f"keybake: error: {prefix}{_one_line(str(e))}", err=True)
        sys.exit(EXIT_ERROR)
    except MemoryError:
        if debug:
            raise
        click.echo("keybake: error: out of memory; expected a smaller job (lower --max-samples or split the input)", err=True)
        sys.exit(EXIT_ERROR)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _one_line(text: str) -> str:
    return " ".join(text.split())
