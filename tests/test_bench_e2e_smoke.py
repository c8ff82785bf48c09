"""bench/e2e.py --size tiny (JSON case) runs its subprocesses, and keybake's CLI output agrees with the
json + scipy Slerp script's. No timing assertions."""
from __future__ import annotations

from helpers import import_bench


def test_e2e_tiny_json_runs_and_agrees(capsys):
    e2e = import_bench("e2e")
    table = e2e.main(["--size", "tiny", "--only", "json"])
    assert "| json → json CLI" in capsys.readouterr().out
    (row,) = table.rows
    assert row["agree"] < 1e-9, row["agree"]
    assert row["kb_cpu"] > 0 and row["base_cpu"] > 0 and row["kb_rss"] > 0 and row["kb_size"] > 0
