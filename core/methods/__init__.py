"""Interpolation methods (the spline methods live here until keybake.methods lands)."""
