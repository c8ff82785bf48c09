"""Compatibility: register a plain function as an interpolation method.

The methods themselves are objects in :mod:`keybake.methods`; this module
keeps the older spelling ``register_method(name, fn)`` working, with
``fn(keys, query) -> (translation (m, 3), rotation (m, 4), scale (m, 3),
euler (m, 3) or None)``.
"""
from __future__ import annotations

from typing import Callable

from .methods import METHODS, Keys, Method, Query, build_keys, build_query, get_method
from .methods import register_method as _register

__all__ = ["FunctionMethod", "register_method", "METHODS", "Keys", "Query", "build_keys", "build_query", "get_method"]


class FunctionMethod(Method):
    """A :class:`~keybake.methods.Method` evaluating ``fn(keys, query)``.

    It is given Euler keys (``needs_euler``) and is not ``trusted``: its baked
    tracks go through the validating constructor.  Its Euler output is kept
    only with ``produces_euler=True``.
    """

    needs_euler = True
    trusted = False

    def __init__(self, name: str, fn: Callable, *, summary: str = "", produces_euler: bool = False):
        self.name, self.fn, self.produces_euler = name, fn, produces_euler
        self.summary = summary or (fn.__doc__ or "").strip().split("\n")[0]

    def prepare(self, keys):
        return keys

    def evaluate(self, keys, query, out_t, out_r, out_s, out_e=None):
        t, r, s, e = self.fn(keys, query)
        out_t[...], out_r[...], out_s[...] = t, r, s
        if out_e is not None:
            out_e[...] = e


def register_method(name: str, fn: Callable, *, produces_euler: bool = False) -> Method:
    """Add ``fn(keys, query) -> (t, r, s, euler_or_None)`` as the method ``name``."""
    return _register(FunctionMethod(name, fn, produces_euler=produces_euler))
