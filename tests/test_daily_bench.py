"""bench/batch.py runs on a tiny batch and --jobs 2 writes what --jobs 1 writes. No timing assertions."""
from __future__ import annotations

from helpers import import_bench


def test_bench_batch_tiny_runs_and_outputs_agree(capsys):
    bench_batch = import_bench("batch")
    result = bench_batch.main(["--files", "3", "--tracks", "2", "--keys", "10", "--repeat", "1"])
    assert result["identical_outputs"] is True
    assert result["jobs1_s"] > 0 and result["jobs2_s"] > 0 and result["cpu1_s"] > 0
    assert "ratio" in capsys.readouterr().out
