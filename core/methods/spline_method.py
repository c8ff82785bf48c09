"""The shared shape of the spline methods (cubic, squad, screw-spline): three functions of their module."""
from __future__ import annotations

from .base import Method, keys_at_ends
from .spline_support import warn_unconverged

__all__ = ["SplineMethod"]


class SplineMethod(Method):
    """A spline method built from three functions of its module (cubic, squad, screw-spline).

    ``prepare_tables(keys)`` returns the state dict (with ``"unconverged"``
    tracks, warned about, where the rotation solve fell back);
    ``evaluate_tables(state, query, out_t, out_r, out_s)`` fills the buffers
    (then every sample at u = 1 gets its key bit for bit: polynomials reach
    the last key only up to rounding); ``derivative_tables(state, query, order)``.
    """

    prepare_tables = evaluate_tables = derivative_tables = None

    def prepare(self, keys):
        state = self.prepare_tables(keys)
        if "unconverged" in state:
            warn_unconverged(keys, state["unconverged"], self.name)
        state["keys"] = keys
        return state

    def evaluate(self, state, query, out_t, out_r, out_s, out_e=None):
        self.evaluate_tables(state, query, out_t, out_r, out_s)
        keys_at_ends(state["keys"], query, out_t, out_r, out_s)

    def derivative(self, state, query, order):
        return self.derivative_tables(state, query, order)
