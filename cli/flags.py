"""The one place that maps library parameter names to the flags users type.

Core errors and warnings name a parameter (``param="usd_ops"``); the command
line prints the flag of that parameter in the running command
(``--usd-ops``): its first long spelling, as click declared it.
"""
from __future__ import annotations

import click

__all__ = ["flag_of", "flag_for"]


def flag_of(param) -> str:
    """An option as users type it (its first long spelling), or an argument's metavar."""
    if isinstance(param, click.Option):  # the first long spelling: an alias (--sample-by for --step) is not named
        return next((o for o in param.opts if o.startswith("--")), max(param.opts, key=len))
    return param.human_readable_name if param is not None else ""


def flag_for(ctx: click.Context | None):
    """``param name -> flag`` for the command of ``ctx``; a name it lacks is printed as given."""
    flags = {p.name: flag_of(p) for p in ctx.command.get_params(ctx)} if ctx is not None else {}
    return lambda name: flags.get(name, name)
