"""Method objects: a method registered at run time is used everywhere, and declared capabilities hold.

The throwaway method (``smoothstep``) is defined here, registered after the
command line was imported, and used through ``keybake.resample``,
``keybake.evaluate``, ``keybake resample --method`` and ``keybake diff
--method``.  Its oracle is independent of keybake: scipy's ``Slerp`` and
``np.interp`` at the eased times the method's definition names.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import keybake
from errorcases import assert_one_error, run_cli
from helpers import R, doc_from_arrays, scipy_from_usd_euler
from keybake.cli.main import cli  # noqa: F401  (imported before the registration, on purpose)
from keybake.methods import METHODS, Method, register_method


def _ease(u):
    return u * u * (3.0 - 2.0 * u)


class Smoothstep(Method):
    """Slerp, lerp and lerp with the local parameter eased: u -> 3u² − 2u³."""

    name = "smoothstep"
    summary = "slerp with an eased parameter (test only)"

    def prepare(self, keys):
        return keys

    def evaluate(self, keys, q, out_t, out_r, out_s, out_e=None):
        w = _ease(q.u)[:, None]
        out_t[...] = keys.translation[q.i0] + w * (keys.translation[q.i1] - keys.translation[q.i0])
        out_s[...] = keys.scale[q.i0] + w * (keys.scale[q.i1] - keys.scale[q.i0])
        out_r[...] = keybake.quat_slerp(keys.rotation[q.i0], keys.rotation[q.i1], _ease(q.u))


@pytest.fixture
def smoothstep():
    method = register_method(Smoothstep())
    yield method
    METHODS.pop(method.name)


def _track_dict(seed, n=5):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(2.0, 6.0, n)) - 2.0
    q = Rotation.random(n, random_state=seed).as_quat(scalar_first=True)
    return dict(times=times, translation=rng.normal(scale=3, size=(n, 3)), rotation=q,
                scale=rng.uniform(0.5, 2.0, (n, 3)))


def _oracle(d, samples):
    """Independent: bracket each sample, ease its local parameter, then scipy Slerp / np.interp at that time."""
    kt = d["times"]
    s = np.clip(samples, kt[0], kt[-1])
    i = np.clip(np.searchsorted(kt, s, side="right") - 1, 0, len(kt) - 2)
    eased = kt[i] + _ease((s - kt[i]) / (kt[i + 1] - kt[i])) * (kt[i + 1] - kt[i])
    rot = Slerp(kt, R(d["rotation"]))(eased)
    trans = np.stack([np.interp(eased, kt, d["translation"][:, c]) for c in range(3)], axis=1)
    scale = np.stack([np.interp(eased, kt, d["scale"][:, c]) for c in range(3)], axis=1)
    return trans, rot, scale


def _assert_matches(d, samples, t, r, s):
    want_t, want_r, want_s = _oracle(d, samples)
    np.testing.assert_allclose(t, want_t, atol=1e-9)
    np.testing.assert_allclose(s, want_s, atol=1e-9)
    assert np.degrees((want_r.inv() * R(r)).magnitude()).max() < 1e-6


def _anim(*dicts):
    return keybake.Animation(tracks=[keybake.Track(name=f"/T{j}", **d) for j, d in enumerate(dicts)])


def test_runtime_method_through_resample(smoothstep):
    dicts = [_track_dict(1), _track_dict(2, 3)]
    baked = keybake.resample(_anim(*dicts), step=0.25, method="smoothstep")
    for d, track in zip(dicts, baked.tracks):
        _assert_matches(d, track.times, track.translation, track.rotation, track.scale)


def test_runtime_method_through_evaluate(smoothstep):
    dicts = [_track_dict(3), _track_dict(4, 2)]
    samples = np.linspace(-3.0, 30.0, 301)  # past both ends: held
    t, r, s, e = keybake.evaluate(_anim(*dicts).tracks, samples, method="smoothstep")
    assert e is None  # produces_euler is False
    for j, d in enumerate(dicts):
        _assert_matches(d, samples, t[j], r[j], s[j])
    # the object itself is accepted as well as its name
    t2, *_ = keybake.evaluate(_anim(*dicts).tracks, samples, method=smoothstep)
    np.testing.assert_array_equal(t2, t)


def test_runtime_method_through_cli_resample(smoothstep, tmp_path):
    d = _track_dict(5)
    src = tmp_path / "in.json"
    src.write_text(json.dumps(doc_from_arrays(d)))
    out = tmp_path / "out.json"
    result = run_cli(["resample", src, "-o", out, "--method", "smoothstep", "--step", "0.5"])
    assert result.code == 0, result.stderr
    baked = json.loads(out.read_text())["tracks"][0]
    _assert_matches(d, np.array(baked["times"]), *(np.array(baked[k]) for k in ("translation", "rotation", "scale")))



def test_runtime_method_through_cli_diff(smoothstep, tmp_path):
    """diff evaluates both sides with --method at the union of key times plus midpoints (its documented times)."""
    a = dict(name="/A", times=np.array([0.0, 24.0]), translation=np.array([[0.0, 0, 0], [24.0, 0, 0]]))
    b = dict(name="/A", times=np.array([0.0, 6.0, 24.0]), translation=np.array([[0.0, 0, 0], [0.0, 0, 0], [24.0, 0, 0]]))
    paths = []
    for name, d in (("a.json", a), ("b.json", b)):
        paths.append(tmp_path / name)
        paths[-1].write_text(json.dumps(doc_from_arrays(d)))
    keys = np.union1d(a["times"], b["times"])
    times = np.union1d(keys, (keys[1:] + keys[:-1]) / 2)

    def x(d, eased):  # the method's definition, evaluated independently with np.interp
        kt = d["times"]
        i = np.clip(np.searchsorted(kt, times, side="right") - 1, 0, len(kt) - 2)
        u = (times - kt[i]) / (kt[i + 1] - kt[i])
        return np.interp(kt[i] + (_ease(u) if eased else u) * (kt[i + 1] - kt[i]), kt, d["translation"][:, 0])

    for method, eased in (("smoothstep", True), ("slerp", False)):
        result = run_cli(["diff", *paths, "--method", method, "--json", "--pos-tol", "100"])
        assert result.code == 0, result.stderr
        got = json.loads(result.stdout)["tracks"][0]["pos"]
        assert got == pytest.approx(np.abs(x(a, eased) - x(b, eased)).max(), abs=1e-9)
    # the two methods really disagree here (4.40625 vs 6), so the check above tells them apart
    assert np.abs(x(a, True) - x(b, True)).max() != pytest.approx(np.abs(x(a, False) - x(b, False)).max())


def test_cli_help_lists_runtime_method_and_refuses_unknown(smoothstep, tmp_path):
    result = run_cli(["resample", "--help"])
    assert "smoothstep: slerp with an eased parameter (test only)" in " ".join(result.stdout.decode().split())
    src = tmp_path / "in.json"
    src.write_text(json.dumps(doc_from_arrays(_track_dict(6))))
    line = assert_one_error(run_cli(["diff", src, src, "--method", "bezier"]), "--method: expected one of")
    assert "smoothstep" in line and "got 'bezier'" in line


def test_unknown_method_in_the_library_names_the_parameter():
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.evaluate(_anim(_track_dict(7)).tracks, [0.0], method="bezier")
    assert e.value.param == "method" and "got 'bezier'" in e.value.what


def test_function_adapter_is_untrusted(recwarn):
    """keybake.interpolate.register_method(name, fn): a fn's non-unit output goes through the checking constructor."""
    def doubled(keys, q):  # twice the keys' quaternion of the interval start: length 2
        i = q.i0
        return keys.translation[i], 2.0 * keys.rotation[i], keys.scale[i], None

    method = keybake.interpolate.register_method("doubled", doubled)
    try:
        assert not method.trusted and method.name in METHODS
        baked = keybake.resample(_anim(_track_dict(8)), step=1.0, method="doubled")
    finally:
        METHODS.pop("doubled")
    np.testing.assert_allclose(np.linalg.norm(baked.tracks[0].rotation, axis=1), 1.0, atol=1e-12)
    assert any("non-unit quaternion" in str(w.message) for w in recwarn)


# -- declared capabilities of every registered method -------------------------

class Spy(Method):
    """Delegates to ``inner`` with its declarations, recording what it is handed."""

    def __init__(self, inner):
        self.inner, self.seen = inner, []
        for attr in ("name", "summary", "needs_euler", "produces_euler", "trusted", "continuity"):
            setattr(self, attr, getattr(inner, attr))

    def prepare(self, keys):
        self.keys = keys
        return self.inner.prepare(keys)

    def evaluate(self, state, query, out_t, out_r, out_s, out_e=None):
        self.seen.append(out_e)
        self.inner.evaluate(state, query, out_t, out_r, out_s, out_e)


def _quaternion_tracks():
    """Tracks without authored Euler angles: any Euler keys a method sees were derived."""
    return _anim(_track_dict(9), _track_dict(10, 4)).tracks


def _authored_euler_track():
    deg = np.array([[0.0, 10.0, 20.0], [90.0, -30.0, 400.0], [-170.0, 60.0, 725.0]])
    q = scipy_from_usd_euler(deg, "ZXY").as_quat(scalar_first=True)
    return keybake.Track(name="/E", times=[0.0, 4.0, 9.0], rotation=q, euler=deg, euler_order="ZXY")


@pytest.mark.parametrize("name", sorted(set(METHODS) - {"source"}))
def test_declared_euler_capabilities_hold(name):
    spy = Spy(METHODS[name])
    tracks = _quaternion_tracks()
    samples = np.linspace(-1.0, 25.0, 40)
    t, r, s, e = keybake.evaluate(tracks, samples, method=spy)
    keys = spy.keys
    if spy.needs_euler:
        # derived Euler keys describe the same rotations (scipy's reading of USD's XYZ order)
        got = scipy_from_usd_euler(keys.euler, "XYZ")
        assert np.degrees((got.inv() * R(keys.rotation)).magnitude()).max() < 1e-9
        assert set(keys.order) == {"XYZ"}
    else:
        assert not keys.euler.any()  # build_keys skipped them
    assert all((out_e is not None) == spy.produces_euler for out_e in spy.seen)
    assert (e is not None) == spy.produces_euler
    if spy.trusted:
        np.testing.assert_allclose(np.linalg.norm(r, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(n for n, m in METHODS.items() if m.produces_euler))
def test_produced_euler_angles_are_the_rotation_in_the_tracks_order(name):
    """out_e is filled with angles (authored order kept) that give the output rotation, and baked tracks keep them."""
    track = _authored_euler_track()
    samples = np.linspace(0.0, 9.0, 37)
    _, r, _, e = keybake.evaluate([track], samples, method=name)
    got = scipy_from_usd_euler(e[0], "ZXY")
    assert np.degrees((got.inv() * R(r[0])).magnitude()).max() < 1e-6
    baked = keybake.resample(keybake.Animation(tracks=[track]), times=samples, method=name).tracks[0]
    assert baked.euler_order == "ZXY"
    np.testing.assert_array_equal(baked.euler, e[0])


def test_track_euler_authored_or_derived():
    authored = _authored_euler_track()
    deg, order = keybake.track_euler(authored)
    assert order == "ZXY" and deg is authored.euler
    spin = keybake.Track(name="/S", times=[0, 1, 2, 3],
                         rotation=Rotation.from_euler("z", [[0], [170], [340], [510]], degrees=True).as_quat(scalar_first=True))
    deg, order = keybake.track_euler(spin)
    assert order == "XYZ"
    np.testing.assert_allclose(deg[:, 2], [0, 170, 340, 510], atol=1e-9)  # unwrapped, not folded into (-180, 180]
