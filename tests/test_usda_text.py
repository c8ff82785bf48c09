"""The bulk .usda time-sample emitter: exact round trip through OpenUSD's parser."""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf

from keybake.errors import KeybakeError
from keybake.formats.usd.text import format_doubles, time_samples

SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 0.1, 1 / 3, 1e-7, 1e16, 1e300, -1e-300, 5e-324, 2.0**53, 123456789.0,
                    np.nextafter(1.0, 2.0), np.pi])


def parse(block: str) -> Sdf.Layer:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(f'#usda 1.0\n\ndef Xform "P"\n{{\n{block}}}\n')
    return layer


def samples(layer, name):
    path = Sdf.Path("/P").AppendProperty(name)
    return {t: layer.QueryTimeSample(path, t) for t in layer.ListTimeSamplesForPath(path)}


def test_format_doubles_round_trips_with_repr_digits():
    rng = np.random.default_rng(0)
    values = np.concatenate([SPECIAL, rng.normal(size=500) * 10.0 ** rng.integers(-30, 30, 500)])
    texts = format_doubles(values)
    assert [float(t) for t in texts] == values.tolist()
    digits = lambda text: text.lstrip(b"-").split(b"e")[0].replace(b".", b"").strip(b"0")  # noqa: E731
    # the shortest digits (repr's), whatever the notation
    assert all(digits(t) == digits(repr(v).encode()) for t, v in zip(texts, values.tolist()))


@pytest.mark.parametrize("kind", ["double3", "quatd", "double"])
def test_time_samples_parse_back_exactly(kind):
    rng = np.random.default_rng(1)
    n = 40
    times = np.concatenate([[-2.5, 0.0], np.sort(rng.uniform(0.1, 1e4, n - 2))])
    width = {"double3": 3, "quatd": 4, "double": 1}[kind]
    values = rng.normal(size=(n, width)) * 10.0 ** rng.integers(-8, 8, (n, width))
    values.flat[: len(SPECIAL)] = SPECIAL
    if kind == "double":
        values = values[:, 0]
    layer = parse(time_samples(kind, "v", times, values, indent="    "))
    got = samples(layer, "v")
    assert sorted(got) == times.tolist()
    for t, row in zip(times.tolist(), values.tolist()):
        v = got[t]
        if kind == "quatd":
            assert isinstance(v, Gf.Quatd)
            assert [v.GetReal(), *v.GetImaginary()] == row  # .usda quaternions are real first
        elif kind == "double3":
            assert list(v) == row
        else:
            assert v == row


def test_same_samples_as_repr_text():
    times = np.arange(5.0)
    values = np.random.default_rng(2).normal(size=(5, 3))
    rows = "".join(f"        {t!r}: ({', '.join(map(repr, v))}),\n" for t, v in zip(times.tolist(), values.tolist()))
    ref = parse(f"    double3 v.timeSamples = {{\n{rows}    }}\n")
    ours = parse(time_samples("double3", "v", times, values, indent="    "))
    assert samples(ref, "v") == samples(ours, "v")


def test_one_and_zero_samples_and_errors():
    assert samples(parse(time_samples("double3", "v", [3.0], [[1.0, 2.0, 3.0]])), "v") == {3.0: Gf.Vec3d(1, 2, 3)}
    parse(time_samples("double3", "v", [], np.zeros((0, 3))))
    with pytest.raises(KeybakeError):
        time_samples("double3", "v", [0.0], [[np.nan, 0.0, 0.0]])
    with pytest.raises(KeybakeError):
        time_samples("double3", "v", [0.0, 1.0], [[0.0, 0.0, 0.0]])
