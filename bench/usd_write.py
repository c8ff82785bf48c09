"""USD write routes against OpenUSD's own floor (issue 16 item 3, the writing side).

Usage::

    python bench/usd_write.py [--prims 300] [--keys 20] [--frames 1000] [--repeat 5] [--sparse] [--e2e]

The workload is the issue's sparse-key one (``bench/run.py``'s
``make_usd_input``: 300 prims, translate double3 + orient quatd at 20
uneven keys, baked to 1,000 frames at 24 fps).  It is resampled once; then
every route below writes the same bake as ``.usdc``, in this process,
interleaved (repeat r: A, B, C, …), and the table shows median CPU seconds
(``time.process_time``) per stage and the route's total as a multiple of
the floor:

* ``floor`` -- OpenUSD's unavoidable cost of that file: the ``.usda`` text
  keybake writes for it, already in memory, parsed by
  ``Sdf.Layer.CreateAnonymous(".usda").ImportFromString`` and ``Export``\\ ed
  as crate (the text is read from the file outside the timing);
* ``keybake.save`` -- what keybake does (structure as text, moved into a
  crate layer made by ``Sdf.Layer.CreateNew`` at the output, samples through
  ``Sdf.Layer.SetTimeSample`` from Vt arrays by ``map``, ``Save``;
  :mod:`keybake.formats.usd.layer`), in total and by stage;
* the same samples in an anonymous crate-backed layer + ``Export``, and in an
  anonymous ``.usda`` layer + ``Export`` (by ``map`` and by a Python loop);
* ``text → .usda layer`` -- the route before: every sample as text, parsed
  into an anonymous ``.usda`` layer, exported;
* ``text → .usdc layer`` -- the same text parsed into an anonymous crate layer;
* ``text file → OpenAsAnonymous`` -- the text written to a temporary
  ``.usda`` and opened with ``Sdf.Layer.OpenAsAnonymous``;
* ``.usda text (keybake.save)`` -- the ``.usda`` output, for scale.

``--e2e`` also runs, as subprocesses timed from start to saved file (child
CPU from ``os.wait4``, see ``bench/e2e.py``), the keybake CLI to ``.usdc``
(dense and ``--sparse``), the floor child of ``bench/e2e.py`` on each
output's text (process start, ``from pxr import Sdf``, parse, export) and the
TD-style script (``bench/usd_baselines.py td-style``), and prints keybake ÷
floor and TD-style ÷ keybake.  ``--compare DIR`` adds the CLI of another
keybake build (``DIR/keybake`` on ``PYTHONPATH``), e.g. main before a change::

    mkdir /tmp/kb-main && git archive main core cli | tar -x -C /tmp/kb-main
    mv /tmp/kb-main/core /tmp/kb-main/keybake && mv /tmp/kb-main/cli /tmp/kb-main/keybake/cli
    python bench/usd_write.py --e2e --compare /tmp/kb-main
"""
from __future__ import annotations

import argparse
import importlib
import os
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import keybake  # noqa: E402
from run import keybake_cmd, machine, make_usd_input  # noqa: E402

_write = importlib.import_module("keybake.formats.usd.write")
_layer = importlib.import_module("keybake.formats.usd.layer")


def _timed(stages: dict, name: str, fn, *args, **kwargs):
    c = time.process_time()
    out = fn(*args, **kwargs)
    stages[name] = time.process_time() - c
    return out


class Routes:
    """Each route writes ``baked`` to ``<dir>/<route>.usdc`` and returns {stage: CPU seconds}."""

    def __init__(self, baked, tmp: str, sparse: bool):
        from pxr import Sdf

        self.Sdf, self.baked, self.tmp, self.sparse = Sdf, baked, tmp, sparse
        self.src = _write._source_stage(baked)
        self.sublayer = "./shot.usdc"
        usda = os.path.join(tmp, "keybake.usda")
        keybake.save(baked, usda, sparse=sparse)
        with open(usda, encoding="utf-8") as f:
            self.floor_text = f.read()

    def _text(self, pending=None) -> list:
        return _write._layer_text(self.baked, self.src, "overlay", "trs", "source", self.sublayer, self.sparse,
                                  1e-12, pending)

    def _export(self, stages, layer, name):
        _timed(stages, "export", layer.Export, os.path.join(self.tmp, name + ".usdc"), "", {"format": "usdc"})

    def floor(self):
        st = {}
        layer = self.Sdf.Layer.CreateAnonymous(".usda")
        _timed(st, "parse", layer.ImportFromString, self.floor_text)
        self._export(st, layer, "floor")
        return st

    def keybake_save(self):
        st = {}
        _timed(st, "total", keybake.save, self.baked, os.path.join(self.tmp, "save.usdc"), sparse=self.sparse)
        return st

    def _text_into(self, fmt, name):
        st = {}
        text = _timed(st, "text", lambda: b"".join(self._text()).decode())
        layer = self.Sdf.Layer.CreateAnonymous(fmt)
        _timed(st, "parse", layer.ImportFromString, text)
        self._export(st, layer, name)
        return st

    def text_usda_layer(self):
        return self._text_into(".usda", "text-usda")

    def text_usdc_layer(self):
        return self._text_into(".usdc", "text-usdc")

    def text_file_open(self):
        st = {}
        path = os.path.join(self.tmp, "tmp-text.usda")

        def write():
            with open(path, "wb") as f:
                f.writelines(self._text())
        _timed(st, "text", write)
        layer = _timed(st, "parse", self.Sdf.Layer.OpenAsAnonymous, path)
        self._export(st, layer, "text-file")
        return st

    def api_python_loop(self):
        st = {}
        pending = []
        text = _timed(st, "text", lambda: b"".join(self._text(pending)).decode())
        layer = _timed(st, "parse", _layer.parse_text, text, "-")

        def author():
            with self.Sdf.ChangeBlock():
                for prim_path, s in pending:
                    path = prim_path.AppendProperty(s.name)
                    for t, v in zip(s.times.tolist(), s.cells()):
                        layer.SetTimeSample(path, t, v)
        _timed(st, "samples", author)
        self._export(st, layer, "api-loop")
        return st

    def api_anon_export(self):
        """Structure parsed into an anonymous layer, samples by ``map``, ``Export``."""
        st = {}
        pending = []
        text = _timed(st, "text", lambda: b"".join(self._text(pending)).decode())
        layer = _timed(st, "parse", _layer.parse_text, text, "-")
        _timed(st, "samples", _layer.author_samples, layer, pending)
        self._export(st, layer, "api-anon")
        return st

    def _crate_backed(self, st, layer, pending, text):
        structure = _timed(st, "parse", _layer.parse_text, text, "-")
        _timed(st, "transfer", layer.TransferContent, structure)
        _timed(st, "samples", _layer.author_samples, layer, pending)

    def api_crate_export(self):
        """The structure transferred into an anonymous crate-backed layer, samples, ``Export``."""
        st, pending = {}, []
        text = _timed(st, "text", lambda: b"".join(self._text(pending)).decode())
        layer = self.Sdf.Layer.CreateAnonymous(".usdc")
        self._crate_backed(st, layer, pending, text)
        self._export(st, layer, "api-crate-export")
        return st

    def api_crate_save(self):
        """keybake's route by stage (:func:`keybake.formats.usd.layer.write_crate`): ``CreateNew(output)``, ``Save``."""
        st, pending = {}, []
        text = _timed(st, "text", lambda: b"".join(self._text(pending)).decode())
        path = os.path.join(self.tmp, "api-crate-save.usdc")
        if os.path.exists(path):
            os.remove(path)
        layer = _timed(st, "create", self.Sdf.Layer.CreateNew, path, {"format": "usdc"})
        self._crate_backed(st, layer, pending, text)
        _timed(st, "save", layer.Save)
        return st

    def usda_text(self):
        st = {}
        _timed(st, "total", keybake.save, self.baked, os.path.join(self.tmp, "save.usda"), sparse=self.sparse)
        return st


ROUTES = [("floor (parse keybake's .usda text + export)", "floor"),
          ("keybake.save (structure text, CreateNew crate layer, SetTimeSample by map, Save)", "keybake_save"),
          ("  keybake's route by stage", "api_crate_save"),
          ("Sdf API into a crate-backed anonymous layer (TransferContent) + Export", "api_crate_export"),
          ("Sdf API into an anonymous .usda layer + Export", "api_anon_export"),
          ("  the same, Python loop per sample", "api_python_loop"),
          ("text → .usda layer (route before)", "text_usda_layer"),
          ("text → .usdc layer", "text_usdc_layer"),
          ("text file → OpenAsAnonymous", "text_file_open"),
          (".usda text (keybake.save to .usda, not .usdc)", "usda_text")]


def in_process(baked, tmp, sparse, repeat_):
    routes = Routes(baked, tmp, sparse)
    runs = {m: [] for _, m in ROUTES}
    for _ in range(repeat_):
        for _, m in ROUTES:
            runs[m].append(getattr(routes, m)())
    med = {m: {k: statistics.median(r[k] for r in v) for k in v[0]} for m, v in runs.items()}
    totals = {m: statistics.median(sum(r.values()) for r in v) for m, v in runs.items()}
    floor = totals["floor"]
    print(f"\n.usdc write routes, {'sparse' if sparse else 'dense'} (CPU s, medians of {repeat_} interleaved):\n")
    print("| route | stages | total | × floor |")
    print("| --- | --- | ---: | ---: |")
    for label, m in ROUTES:
        stages = ", ".join(f"{k} {v:.3f}" for k, v in med[m].items())
        print(f"| {label} | {stages} | {totals[m]:.3f} | {totals[m] / floor:.2f}× |")


def end_to_end(src, tmp, repeat_, compare=None):
    from e2e import _floor_cmd, interleaved

    kb, out = keybake_cmd(), (lambda n: os.path.join(tmp, n))
    npz = os.path.join(tmp, "samples.npz")
    baked = keybake.resample(keybake.load(src))
    np.savez(npz, times=baked.tracks[0].times)
    cmds = {}
    other = ["env", f"PYTHONPATH={compare}", sys.executable, "-c", "from keybake.cli.main import main; main()"]
    builds = (("kb", kb), ("other", other)) if compare else (("kb", kb),)
    for name, extra in (("kb", []), ("kb-sparse", ["--sparse"])):
        keybake.save(baked, out(name + "-text.usda"), sparse=bool(extra))
        for build, cli in builds:
            run_name = name if build == "kb" else name + "-other"
            cmds[run_name] = cli + ["resample", src, "-o", out(run_name + ".usdc"), "-q"] + extra
        cmds["floor-" + name] = _floor_cmd(out(name + "-text.usda"), out("floor-" + name + ".usdc"))
    cmds["td"] = [sys.executable, os.path.join(HERE, "usd_baselines.py"), "td-style", npz, src, out("td.usdc")]
    res = interleaved(cmds, repeat_)
    print(f"\nend to end, subprocesses (CPU s, wall s; medians of {repeat_} interleaved):\n")
    print("| case | keybake CPU / wall | floor CPU / wall | keybake ÷ floor CPU (wall) | TD-style ÷ keybake CPU (wall) "
          "| peak RSS keybake / floor (MiB) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    td = res["td"]
    rows = [("kb", "keybake", "kb"), ("kb-sparse", "keybake --sparse", "kb-sparse")]
    if compare:
        rows += [("kb-other", f"keybake of {compare}", "kb"), ("kb-sparse-other", "… --sparse", "kb-sparse")]
    for name, label, floor_of in rows:
        k, f = res[name], res["floor-" + floor_of]
        print(f"| {label} | {k['cpu']:.2f} / {k['wall']:.2f} | {f['cpu']:.2f} / {f['wall']:.2f} | "
              f"{k['cpu'] / f['cpu']:.2f}× ({k['wall'] / f['wall']:.2f}×) | "
              f"{td['cpu'] / k['cpu']:.2f}× ({td['wall'] / k['wall']:.2f}×) | {k['rss'] / 2**20:.0f} / {f['rss'] / 2**20:.0f} |")
    print(f"\nTD-style script: {td['cpu']:.2f} s CPU / {td['wall']:.2f} s wall")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prims", type=int, default=300)
    ap.add_argument("--keys", type=int, default=20)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sparse", action="store_true", help="the routes write --sparse (no identity scale op)")
    ap.add_argument("--e2e", action="store_true", help="also the CLI, the floor and TD-style as subprocesses")
    ap.add_argument("--compare", default=None, metavar="DIR", help="with --e2e: also the CLI of DIR/keybake")
    ap.add_argument("--skip-routes", action="store_true", help="only the --e2e part")
    a = ap.parse_args(argv)
    print(machine())
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="keybake-usdwrite-") as tmp:
        src = os.path.join(tmp, "shot.usdc")
        make_usd_input(src, a.prims, a.keys, a.frames)
        baked = keybake.resample(keybake.load(src), fps=24)
        print(f"{a.prims} prims x {a.keys} keys -> {a.frames} frames at 24 fps")
        if not a.skip_routes:
            in_process(baked, tmp, a.sparse, a.repeat)
        if a.e2e:
            end_to_end(src, tmp, a.repeat, a.compare)
    print(f"\nload average (1 min) at start / end: {load0:.1f} / {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
