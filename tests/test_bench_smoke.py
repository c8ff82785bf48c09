"""bench/run.py --size tiny runs, and keybake agrees with every baseline. No timing assertions."""
from __future__ import annotations

from helpers import import_bench


def test_bench_tiny_runs_and_agrees(capsys):
    run = import_bench("run")
    table, results = run.main(["--size", "tiny", "--only", "interp,json,usd"])
    out = capsys.readouterr().out
    assert "| slerp vs scipy Slerp loop |" in out
    rows = {r["case"]: r for r in table.rows}
    for case in ("slerp vs scipy Slerp loop", "screw vs pytransform3d sclerp", "json read vs json.load",
                 "usd .usdc vs Sdf write-only", "usd .usda vs Sdf write-only", "usd .usdc vs TD-style",
                 "usd .usda vs TD-style"):
        assert rows[case]["agree"] is not None and rows[case]["agree"] < 1e-9, (case, rows[case]["agree"])
    assert all(r["keybake"] is None or r["keybake"] > 0 for r in table.rows)
