"""Batches (issue 15 item 3): folders and globs, --out-dir, --jobs, all-or-nothing, keybake.batch on executors."""
from __future__ import annotations

import json
import os
import shlex
import shutil
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

import keybake
from errorcases import PRECIOUS, TMP_MARK, assert_untouched, run_cli, run_subprocess

ARM = os.path.join(os.path.dirname(__file__), "..", "fixtures", "examples", "arm.json")
TRS = os.path.join(os.path.dirname(__file__), "..", "fixtures", "usd", "trs.usda")


def _shots(folder, n=3, bad=()):
    os.makedirs(folder, exist_ok=True)
    for i in range(n):
        shutil.copy(ARM, os.path.join(folder, f"s{i}.json"))
    for name in bad:
        with open(os.path.join(folder, name), "w") as f:
            f.write("{not json")
    return folder


def _expected(src, tmp_path, **options):
    """The bake of one file through load -> resample -> save: what the batch must write, byte for byte."""
    path = str(tmp_path / ("expected-" + os.path.basename(src)))
    keybake.save(keybake.resample(keybake.load(src), **options), path)
    with open(path, "rb") as f:
        return f.read()


def _leftovers(folder):
    return [n for n in os.listdir(folder) if TMP_MARK in n]


def test_folder_and_glob_inputs_expand_sorted_and_once(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 3)
    (tmp_path / "shots" / "notes.txt").write_text("not an animation")
    folder = keybake.expand_inputs([shots])
    assert [os.path.basename(p) for p in folder] == ["s0.json", "s1.json", "s2.json"]
    globbed = keybake.expand_inputs([os.path.join(shots, "s[12].json"), os.path.join(shots, "s1.json")])
    assert [os.path.basename(p) for p in globbed] == ["s1.json", "s2.json"]
    assert keybake.expand_inputs([str(tmp_path / "**" / "s0.json")]) == [os.path.join(shots, "s0.json")]
    with pytest.raises(keybake.KeybakeError, match="glob matching at least one file"):
        keybake.expand_inputs([str(tmp_path / "*.usda")])


def test_out_dir_is_created_and_each_output_is_the_single_file_bake(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 3)
    result = run_cli(["resample", shots, "--out-dir", tmp_path / "new" / "baked", "--fps", "30", "-q"])
    assert result.code == 0, result.stderr
    expected = _expected(ARM, tmp_path, fps=30)
    for i in range(3):
        assert (tmp_path / "new" / "baked" / f"s{i}.json").read_bytes() == expected


@pytest.mark.parametrize("output_format, ext", [("usdc", ".usdc"), ("usd", ".usda"), ("json", ".json")])
def test_output_format_picks_the_extension(tmp_path, output_format, ext):
    result = run_cli(["resample", ARM, TRS, "--out-dir", tmp_path, "--output-format", output_format, "-q"])
    assert result.code == 0, result.stderr
    assert sorted(os.listdir(tmp_path)) == sorted(["arm" + ext, "trs" + (".usdc" if ext == ".usdc" else ext)])
    assert len(keybake.load(str(tmp_path / ("arm" + ext))).tracks) == 1  # a real file of that format


def test_a_failing_file_writes_nothing_reports_all_and_exits_2(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 3, bad=("bad.json",))
    out = tmp_path / "baked"
    out.mkdir()
    (out / "s0.json").write_bytes(PRECIOUS)  # an existing output: must survive the failed batch
    result = run_cli(["resample", shots, "--out-dir", out, "--report", tmp_path / "r.json"])
    assert result.code == 2
    assert sorted(os.listdir(out)) == ["s0.json"]  # nothing new, no temporary file
    assert_untouched(str(out / "s0.json"))
    lines = result.stderr.splitlines()
    assert lines[-1] == "keybake: error: 1 of 4 file(s) failed; nothing written"
    assert any("FAILED" in ln and "bad.json" in ln and "invalid JSON" in ln for ln in lines)
    assert sum(" ok " in ln for ln in lines) == 3  # the others were still baked (no --fail-fast)
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["ok"] is False and report["failed"] == 1 and report["outputs"] == []
    assert [f["ok"] for f in report["files"]] == [False, True, True, True]


def test_fail_fast_stops_at_the_first_failure(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 3, bad=("a_bad.json",))
    result = run_cli(["resample", shots, "--out-dir", tmp_path / "baked", "--fail-fast", "--report", "-"])
    assert result.code == 2
    report = json.loads(result.stdout)
    assert [f["ok"] for f in report["files"]] == [False, False, False, False]
    assert all("not run" in f["error"] for f in report["files"][1:])
    assert not os.path.exists(tmp_path / "baked")  # the --out-dir it created is removed again


def test_jobs_2_writes_the_same_bytes_as_jobs_1(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 4)
    for jobs in ("1", "2", "0"):
        result = run_cli(["resample", shots, "--out-dir", tmp_path / jobs, "--jobs", jobs, "--method", "screw", "-q"])
        assert result.code == 0, result.stderr
    for i in range(4):
        one = (tmp_path / "1" / f"s{i}.json").read_bytes()
        assert one == (tmp_path / "2" / f"s{i}.json").read_bytes() == (tmp_path / "0" / f"s{i}.json").read_bytes()


def test_summary_table_on_stderr_and_not_with_quiet(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 2)
    loud = run_cli(["resample", shots, "--out-dir", tmp_path / "a"])
    assert loud.code == 0
    assert loud.stderr.splitlines()[-1].startswith("keybake: 2 file(s), 2 baked, 0 failed")
    assert loud.stderr.count(" ok ") == 2
    quiet = run_cli(["-q", "resample", shots, "--out-dir", tmp_path / "b"])  # global -q before the command
    assert quiet.code == 0 and quiet.stderr == ""


def test_parents_creates_the_folders_of_o_and_without_it_is_refused(tmp_path):
    refused = run_cli(["resample", ARM, "-o", tmp_path / "x" / "y" / "baked.json"])
    assert refused.code == 2 and "output folder does not exist" in refused.stderr
    made = run_cli(["resample", ARM, "-o", tmp_path / "x" / "y" / "baked.json", "--parents"])
    assert made.code == 0, made.stderr
    assert (tmp_path / "x" / "y" / "baked.json").read_bytes() == _expected(ARM, tmp_path)


def test_library_batch_raises_after_discarding_and_returns_results(tmp_path):
    shots = _shots(str(tmp_path / "shots"), 2, bad=("bad.json",))
    jobs = [(p, str(tmp_path / os.path.basename(p)), {"fps": 12}) for p in keybake.expand_inputs([shots])]
    with pytest.raises(keybake.KeybakeError, match="1 of 3 file"):
        keybake.batch(jobs)
    assert sorted(os.listdir(tmp_path)) == ["shots"] and not _leftovers(shots)
    good = [j for j in jobs if "bad" not in j[0]]
    with ThreadPoolExecutor(2) as ex:
        result = keybake.batch(good, ex)
    assert result.ok and result.committed
    assert (tmp_path / "s0.json").read_bytes() == _expected(ARM, tmp_path, fps=12)
    with pytest.raises(keybake.KeybakeError, match="got 'fpss'"):
        keybake.batch([(ARM, str(tmp_path / "z.json"), {"fpss": 3})])


def test_library_batch_on_a_process_pool(tmp_path):
    jobs = [(ARM, str(tmp_path / f"p{i}.json"), {"method": "screw", "fps": 48}) for i in range(3)]
    with ProcessPoolExecutor(2) as ex:
        result = keybake.batch(jobs, ex)
    assert [r.keys_out for r in result.results] == [49, 49, 49]
    assert (tmp_path / "p2.json").read_bytes() == _expected(ARM, tmp_path, method="screw", fps=48)


def test_dask_local_cluster_executor(tmp_path):
    distributed = pytest.importorskip("distributed")
    jobs = [(ARM, str(tmp_path / f"d{i}.json"), {"method": "screw", "fps": 30}) for i in range(3)]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        result = keybake.batch(jobs, client.get_executor())
    assert result.ok and result.committed
    expected = _expected(ARM, tmp_path, method="screw", fps=30)
    for i in range(3):
        assert (tmp_path / f"d{i}.json").read_bytes() == expected
    assert not _leftovers(tmp_path)


def test_readme_batch_example_runs_verbatim(tmp_path):
    """The README's batch block, copied from the README, run in a copy of the repository's fixtures."""
    readme = open(os.path.join(os.path.dirname(__file__), "..", "README.md")).read()
    block = readme.split("<!-- batch-example -->")[1].split("```sh")[1].split("```")[0]
    shutil.copytree(os.path.join(os.path.dirname(__file__), "..", "fixtures"), tmp_path / "fixtures")
    for line in (ln for ln in block.splitlines() if ln.strip() and not ln.startswith("#")):
        command, _, consumer = line.partition(" | ")
        args = shlex.split(command)
        assert args[0] == "keybake", line
        result = run_subprocess(args[1:], cwd=str(tmp_path))
        assert result.code == 0, (line, result.stderr)
        if consumer.startswith("jq"):  # what jq would read: one JSON document
            report = json.loads(result.stdout)
            assert report["ok"] is True and report["outputs"], line
    assert sorted(os.listdir(tmp_path / "baked")) == ["arm.json", "trs.usda"]
    assert not os.path.exists(tmp_path / "baked-usd")  # the dry run wrote nothing, made no folder


def test_sigterm_during_a_parallel_batch_leaves_no_output_and_no_temporary_file(tmp_path):
    import signal
    import subprocess
    import time

    from errorcases import keybake_command

    shots = _shots(str(tmp_path / "shots"), 4)
    out = tmp_path / "baked"
    p = subprocess.Popen(keybake_command() + ["resample", shots, "--out-dir", str(out), "--jobs", "2",
                                              "--fps", "1000000", "--max-samples", "100000000", "-q"],
                         stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out.exists()):  # the batch has started
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode != 0
    assert not out.exists() or os.listdir(out) == []
    assert not _leftovers(shots)


def test_stdin_in_a_parallel_batch_is_read(tmp_path):
    with open(ARM, "rb") as f:
        data = f.read()
    result = run_cli(["resample", "-", ARM, "--out-dir", tmp_path, "--jobs", "2", "-q"], input=data)
    assert result.code == 0, result.stderr
    assert (tmp_path / "stdin.json").read_bytes() == (tmp_path / "arm.json").read_bytes() == _expected(ARM, tmp_path)
