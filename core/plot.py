"""Graph-editor curves of animations: translation, Euler rotation, scale, speed, and the deviation of a comparison.

matplotlib is an optional dependency (``pip install "keybake[plot]"``),
imported only when a figure is drawn.  One column per track, one row per
channel, a shared time axis (seconds); key markers on every curve.  With a
second animation (or a second method) both are overlaid and a last row
shows their deviation: the rotation angle between them (degrees) and the
distance between their translations (scene units).
"""
from __future__ import annotations

import os

import numpy as np

from .errors import KeybakeError
from .euler import euler_from_quat_filtered
from .model import Animation, Track, track_euler
from .quaternion import quat_angle
from .resample import evaluate

__all__ = ["plot_animations", "curves", "CHANNELS", "DEFAULT_CHANNELS", "PLOT_EXTENSIONS", "MAX_TRACKS"]

#: The rows a figure may have, in order.
CHANNELS = ("translate", "rotate", "scale", "speed")
DEFAULT_CHANNELS = CHANNELS
#: What matplotlib writes that we offer (by extension).
PLOT_EXTENSIONS = (".png", ".svg", ".pdf")
#: More tracks than this make unreadable columns: the first ones are drawn, a warning names the rest.
MAX_TRACKS = 6
#: Curve samples per track when no --fps is given (plus every key time).
DENSE_SAMPLES = 400


def _matplotlib():
    try:
        import matplotlib
    except ImportError:
        raise KeybakeError('plotting needs matplotlib; expected it installed: pip install "keybake[plot]"') from None
    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    return plt


def _times(track: Track, animation: Animation, fps) -> np.ndarray:
    first, last = float(track.times[0]), float(track.times[-1])
    if fps:
        step = animation.time_codes_per_second / float(fps)
        dense = np.arange(first, last + step * 0.5, step)
    else:
        dense = np.linspace(first, last, DENSE_SAMPLES)
    return np.union1d(dense, track.times)


def curves(track: Track, animation: Animation, *, method: str = "slerp", times=None, fps=None) -> dict:
    """The curves of one track, as plotted.

    Returns
    -------
    dict
        ``t`` (m,) time codes and ``seconds`` (m,); ``translate`` (m, 3);
        ``rotate`` (m, 3) Euler degrees in ``order`` (filtered: no jumps of a
        full turn, continuous through gimbal lock); ``scale`` (m, 3);
        ``linear_speed`` (m,) scene units/s and ``angular_speed`` (m,) deg/s
        (finite differences, the last sample repeats the one before);
        ``rotation`` (m, 4) w-first; ``keys`` (K,) indices of the key times
        in ``t``; ``order``.
    """
    t = _times(track, animation, fps) if times is None else np.asarray(times, dtype=np.float64)
    tr, rot, sc, _ = evaluate([track], t, method=method)
    tr, rot, sc = tr[0], rot[0], sc[0]
    reference, order = track_euler(track)
    euler = euler_from_quat_filtered(rot, order, reference=reference[0])
    seconds = t / animation.time_codes_per_second
    dt = np.diff(seconds)
    dt[dt == 0] = np.inf
    linear = np.linalg.norm(np.diff(tr, axis=0), axis=1) / dt
    angular = np.degrees(quat_angle(rot[:-1], rot[1:])) / dt
    linear, angular = (np.append(a, a[-1:]) if a.size else np.zeros(t.size) for a in (linear, angular))
    keys = np.searchsorted(t, track.times)
    return dict(t=t, seconds=seconds, translate=tr, rotate=euler, scale=sc, rotation=rot, linear_speed=linear,
                angular_speed=angular, keys=np.clip(keys, 0, t.size - 1), order=order)


def _pairs(first: Animation, second: Animation | None):
    """(track, its counterpart in ``second`` by label, or None) for the first :data:`MAX_TRACKS` tracks."""
    others = {t.label: t for t in second.tracks} if second is not None else {}
    return [(t, others.get(t.label)) for t in first.tracks[:MAX_TRACKS]]


def _draw_vectors(ax, c, key: str, labels, style: dict, name: str, show_keys: bool) -> None:
    for i, axis in enumerate(labels):
        line, = ax.plot(c["seconds"], c[key][:, i], label=f"{name} {axis}", **style)
        if show_keys:
            ax.plot(c["seconds"][c["keys"]], c[key][c["keys"], i], "o", ms=4, color=line.get_color(),
                    mfc="white" if style.get("ls") == "--" else line.get_color())


def _draw_speed(ax, c, style: dict, name: str) -> None:
    ax.plot(c["seconds"], c["linear_speed"], color="tab:blue", label=f"{name} linear (units/s)", **style)
    twin = getattr(ax, "_keybake_twin", None) or ax.twinx()
    ax._keybake_twin = twin
    twin.plot(c["seconds"], c["angular_speed"], color="tab:red", label=f"{name} angular (deg/s)", **style)
    twin.set_ylabel("deg/s", color="tab:red")


def plot_animations(path: str, first: Animation, second: Animation | None = None, *,
                    labels=("A", "B"), channels=DEFAULT_CHANNELS, method: str = "slerp",
                    second_method: str | None = None, fps=None, title: str | None = None) -> str:
    """Draw the curves of ``first`` (and overlay ``second``) to ``path`` (.png, .svg or .pdf); return ``path``.

    Parameters
    ----------
    first, second : Animation
        ``second`` (optional) is overlaid dashed, its tracks matched by label.
    labels : (str, str)
        Legend names of the two curves.
    channels : sequence of str
        Rows, from :data:`CHANNELS`.
    method, second_method : str
        How ``first`` and ``second`` are evaluated between keys;
        ``second_method`` without ``second`` overlays ``first`` evaluated
        with it (slerp vs screw).
    fps : float, optional
        Curve samples per second (default: :data:`DENSE_SAMPLES` per track).
    """
    unknown = [c for c in channels if c not in CHANNELS]
    if unknown or not channels:
        raise KeybakeError(f"expected channels among {', '.join(CHANNELS)}, got {','.join(channels) or 'none'}",
                           param="channels")
    ext = os.path.splitext(str(path))[1].lower()
    if ext not in PLOT_EXTENSIONS:
        raise KeybakeError(f"expected an image extension ({', '.join(PLOT_EXTENSIONS)}), got {ext or 'none'!r}",
                           file=str(path))
    if not first.tracks:
        raise KeybakeError("expected at least one track to plot, got none", file=first.source_path)
    if second is None and second_method:
        second = first
    plt = _matplotlib()
    pairs = _pairs(first, second)
    rows = list(channels) + (["deviation"] if second is not None else [])
    fig, axes = plt.subplots(len(rows), len(pairs), sharex="col", squeeze=False,
                             figsize=(5.5 * len(pairs) + 1, 2.3 * len(rows) + 0.8))
    solid, dashed = dict(lw=1.6), dict(lw=1.2, ls="--")
    for col, (track, other) in enumerate(pairs):
        a = curves(track, first, method=method, fps=fps)
        b = curves(other, second, method=second_method or method, times=a["t"]) if other is not None else None
        for row, channel in enumerate(rows):
            ax = axes[row][col]
            _draw_row(ax, channel, a, b, labels, solid, dashed, track, first)
        axes[-1][col].set_xlabel("time (s)")
        axes[0][col].set_title(f"{track.label}\n" + axes[0][col].get_title(), fontsize=10)
    for ax in fig.axes:
        _calm(ax)
    fig.suptitle(title or f"{labels[0]}" + (f" vs {labels[1]}" if second is not None else ""), fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def _calm(ax) -> None:
    """A flat curve with round-off wiggles (1e-14) is drawn flat, not as noise on an offset axis."""
    ys = [y for line in ax.get_lines() for y in np.asarray(line.get_ydata(), dtype=float).ravel()]
    ys = np.asarray([y for y in ys if np.isfinite(y)])
    if ys.size == 0:
        return
    low, high = ys.min(), ys.max()
    centre = 0.5 * (low + high)
    if high - low <= 1e-9 * max(1.0, abs(centre)):
        half = max(0.05 * abs(centre), 1e-3)
        ax.set_ylim(centre - half, centre + half)
    ax.ticklabel_format(axis="y", useOffset=False)


_ROWS = {
    "translate": ("translate", ("x", "y", "z"), "translation (scene units)"),
    "scale": ("scale", ("x", "y", "z"), "scale"),
}


def _draw_row(ax, channel, a, b, labels, solid, dashed, track, animation) -> None:
    if channel in _ROWS or channel == "rotate":
        key, axes, what = _ROWS.get(channel, ("rotate", ("x", "y", "z"), f"rotation (deg, Euler {a['order']})"))
        _draw_vectors(ax, a, key, axes, solid, labels[0], True)
        if b is not None:
            ax.set_prop_cycle(None)
            _draw_vectors(ax, b, key, axes, dashed, labels[1], False)
        ax.set_title(what, fontsize=9)
    elif channel == "speed":
        _draw_speed(ax, a, solid, labels[0])
        if b is not None:
            _draw_speed(ax, b, dashed, labels[1])
        ax.set_ylabel("units/s", color="tab:blue")
        ax.set_title("speed: linear (units/s), angular (deg/s)", fontsize=9)
    else:  # deviation
        rot = np.degrees(quat_angle(a["rotation"], b["rotation"]))
        pos = np.linalg.norm(a["translate"] - b["translate"], axis=1)
        ax.plot(a["seconds"], rot, color="tab:red", label=f"rotation (deg), max {rot.max():.3g}")
        twin = ax.twinx()
        twin.plot(a["seconds"], pos, color="tab:blue", ls="--", label=f"position (units), max {pos.max():.3g}")
        ax.plot(a["seconds"][a["keys"]], rot[a["keys"]], "o", ms=3, color="tab:red")
        ax.set_ylabel("deg", color="tab:red")
        twin.set_ylabel("units", color="tab:blue")
        ax.set_title(f"deviation {labels[1]} from {labels[0]}", fontsize=9)
        lines = ax.get_lines()[:1] + twin.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
        return
    handles = ax.get_lines() + (ax._keybake_twin.get_lines() if hasattr(ax, "_keybake_twin") else [])
    named = [h for h in handles if not h.get_label().startswith("_")]
    ax.legend(named, [h.get_label() for h in named], fontsize=7, loc="upper left", ncol=2, framealpha=0.7)
    ax.grid(alpha=0.3)
