"""bench/skin.py --size tiny runs and every implementation agrees with keybake. No timing assertions."""
from __future__ import annotations

from helpers import import_bench


def test_skin_bench_tiny_runs_and_agrees(capsys):
    bench_skin = import_bench("skin")
    rows = bench_skin.main(["--size", "tiny"])
    assert "| lbs vs numpy |" in capsys.readouterr().out
    cases = {r["case"]: r for r in rows}
    assert set(cases) == {f"{m} vs {b}" for m in ("lbs", "dqs") for b in ("numpy", "UsdSkel.SkinPoints")} | {
        f"bake {m} vs UsdSkel.BakeSkinning" for m in ("lbs", "dqs")}
    for case, row in cases.items():
        # float32 in OpenUSD: 1e-6 of the mesh size; numpy in double: 1e-12
        assert row["agree"] < (1e-12 if "numpy" in case else 1e-6), (case, row["agree"])
        assert row["keybake_s"] > 0 and row["baseline_s"] > 0
