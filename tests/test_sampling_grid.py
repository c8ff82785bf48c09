"""Sample grids: exact ``start + k·Δ`` rounded once, and the range's end always baked (issue 9 §7).

The oracle is ``fractions.Fraction`` arithmetic written here.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from keybake.errors import KeybakeError
from keybake.sampling import grid_times, sample_times


def fraction_grid(start, end, step: Fraction):
    s, e = Fraction(repr(float(start))), Fraction(repr(float(end)))
    times = [float(s + k * step) for k in range(int((e - s) // step) + 1)]
    if times[-1] < float(e):
        times.append(float(e))
    return times


def test_three_steps_of_24_over_60_are_1_2():
    times = sample_times(start=0.0, end=3.0, rate=(24.0, 60.0))
    assert times[3] == 1.2 and times[6] == 2.4
    assert times.tolist() == [0.0, 0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 2.8, 3.0]


def test_the_end_is_sampled_when_the_grid_misses_it():
    assert sample_times(start=0.0, end=10.0, step=3.0).tolist() == [0.0, 3.0, 6.0, 9.0, 10.0]
    assert sample_times(start=0.0, end=9.0, step=3.0).tolist() == [0.0, 3.0, 6.0, 9.0]


@settings(max_examples=300, deadline=None)
@given(start=st.integers(-10_000, 10_000), span=st.integers(0, 60),
       tcps=st.sampled_from([1, 12, 24, 25, 30, 48, 60, 120, 240, 1000]),
       fps=st.sampled_from([1, 7, 12, 23, 24, 25, 29, 30, 48, 50, 59, 60, 90, 120, 144, 1000]))
def test_fps_grid_is_the_correctly_rounded_exact_ratio(start, span, tcps, fps):
    got = grid_times(float(start), float(start + span), rate=(float(tcps), float(fps)))
    assert got.tolist() == fraction_grid(start, start + span, Fraction(tcps, fps))


@settings(max_examples=300, deadline=None)
@given(start=st.decimals(-1000, 1000, places=3), span=st.decimals(0, 200, places=2),
       step=st.decimals("0.01", "10", places=2))
def test_decimal_steps_are_the_decimals_typed(start, span, step):
    start, end, step = float(start), float(start + span), float(step)
    got = grid_times(start, end, step)
    assert got.tolist() == fraction_grid(start, end, Fraction(repr(step)))
    assert np.all(np.diff(got) > 0)


def test_a_step_below_the_time_resolution_is_refused():
    with pytest.raises(KeybakeError) as e:
        sample_times(start=1e15, end=1e15 + 100, step=0.024)
    assert e.value.param == "step"
