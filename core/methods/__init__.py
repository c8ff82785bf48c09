"""Interpolation methods as objects, and their registry.

:data:`METHODS` maps a name to a :class:`~keybake.methods.base.Method`
instance; it is live: a method added with :func:`register_method` is
accepted at once by ``keybake.evaluate``, ``keybake.resample``,
``keybake.compare.diff_animations`` and the command line's ``--method``.

Adding a method is one new module holding a ``Method`` subclass, plus one
registration line below (or a :func:`register_method` call at run time).
"""
from __future__ import annotations

from ..errors import KeybakeError
from .base import Keys, Method, Query, build_keys, build_query
from .linear import Euler, Nlerp, Slerp, Step
from .screw import Dlb, Screw
from .cubic import Cubic
from .squad import Squad
from .screw_spline import ScrewSpline
from .source import Source

__all__ = ["METHODS", "Method", "Keys", "Query", "register_method", "get_method", "build_keys", "build_query"]

#: name -> Method, in the order ``--help`` lists them.
METHODS: dict[str, Method] = {}


def register_method(method: Method) -> Method:
    """Make ``method`` available under ``method.name`` (replacing one of that name); returns it."""
    if not isinstance(method, Method) or not method.name:
        raise TypeError(f"expected a Method instance with a name, got {method!r}")
    METHODS[method.name] = method
    return method


def get_method(name) -> Method:
    """The registered method called ``name`` (a Method instance is returned as it is).

    Raises
    ------
    KeybakeError
        With ``param="method"`` when no method has that name.
    """
    if isinstance(name, Method):
        return name
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise KeybakeError(f"expected one of {', '.join(METHODS)}, got {name!r}", param="method") from None


for _method in (Slerp(), Nlerp(), Screw(), Dlb(), Euler(), Step()):
    register_method(_method)
register_method(Cubic())
register_method(Squad())
register_method(ScrewSpline())
register_method(Source())
