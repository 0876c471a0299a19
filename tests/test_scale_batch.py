"""Scale-out over tasks: job inputs, the local pool and Ray, per-job retries, resume, the shared answer cache."""

from __future__ import annotations

import json
import multiprocessing as mp
import subprocess
import sys
from pathlib import Path

import pytest

from dexforge.errors import ConfigError
from dexforge.fm.cache import FMCache
from dexforge.scale import BatchOptions, jobs_from_input, run_batch
from dexforge.scale.jobs import STATUS_FILE, read_status

INSTRUCTIONS = ["open the cabinet door", "pick up the bottle", "put the apple in the bowl", "lift the mug"]


def _write_instructions(path: Path, lines: list[str]) -> Path:
    path.write_text("# a held-out batch\n" + "\n\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_jobs_from_instructions_file(tmp_path):
    f = _write_instructions(tmp_path / "i.txt", INSTRUCTIONS)
    jobs = jobs_from_input(f, until="generate")
    assert [j.source for j in jobs] == INSTRUCTIONS  # comments and blank lines skipped, order kept
    assert [j.id for j in jobs] == ["000_open_the_cabinet_door", "001_pick_up_the_bottle",
                                    "002_put_the_apple_in_the_bowl", "003_lift_the_mug"]
    assert [j.id for j in jobs_from_input(f)] == [j.id for j in jobs]  # stable ids: resume finds its dirs
    assert {j.kind for j in jobs} == {"instruction"}


def test_jobs_from_tasks_dir_and_errors(tmp_path):
    for name in ("b_task", "a_task"):
        (tmp_path / "tasks" / name).mkdir(parents=True)
        (tmp_path / "tasks" / name / "task.yaml").write_text("name: x\n")
    (tmp_path / "tasks" / "not_a_task").mkdir()
    jobs = jobs_from_input(tmp_path / "tasks", until="eval")
    assert [j.id for j in jobs] == ["a_task", "b_task"] and {j.kind for j in jobs} == {"task"}
    with pytest.raises(ConfigError, match="until"):
        jobs_from_input(tmp_path / "tasks", until="generate")
    with pytest.raises(ConfigError, match="until"):
        jobs_from_input(tmp_path / "tasks", until="deploy")
    (tmp_path / "empty.txt").write_text("# nothing\n\n")
    with pytest.raises(ConfigError, match="no instruction"):
        jobs_from_input(tmp_path / "empty.txt")
    with pytest.raises(ConfigError, match="neither"):
        jobs_from_input(tmp_path / "missing.txt")


def _put(args):
    path, lo, hi = args
    c = FMCache(path)
    for i in range(lo, hi):
        c.put(f"k{i}", backend="b", model="m", prompt_id="p", text=f"v{i}", usage={}, latency_s=0.0)
    return hi - lo


def test_cache_is_safe_for_concurrent_workers_and_merges(tmp_path):
    shared = tmp_path / "shared"
    FMCache(shared)
    with mp.get_context("spawn").Pool(4) as pool:
        assert sum(pool.map(_put, [(str(shared), 50 * k, 50 * (k + 1)) for k in range(4)])) == 200
    c = FMCache(shared)
    assert len(c) == 200 and c.get("k137")["text"] == "v137"
    other = FMCache(tmp_path / "worker")
    other.put("k0", backend="b", model="m", prompt_id="p", text="LATER", usage={}, latency_s=0.0)
    other.put("new", backend="b", model="m", prompt_id="p", text="fresh", usage={}, latency_s=0.0)
    assert c.merge_from(other.path) == 1  # only the missing key is added
    assert c.get("k0")["text"] == "v0" and c.get("new")["text"] == "fresh"


def _check_batch(out: Path, res, failing: str, n: int = 4):
    assert res.done == n and res.failed == 0
    rows = {r["id"]: r for r in res.jobs}
    assert rows[failing]["attempts"] == 2 and all(r["attempts"] == 1 for k, r in rows.items() if k != failing)
    for r in res.jobs:
        st = read_status(out / r["id"])
        assert st["status"] == "done"
        task = Path(st["result"]["task_dir"])
        assert (task / "task.yaml").is_file()  # each job wrote a run directory of its own
        assert task.is_relative_to(out / r["id"])
    m = json.loads((out / "metrics.json").read_text())
    assert m["done"] == n and (out / "report.html").is_file()


def test_local_pool_retries_and_resume(tmp_path, monkeypatch):
    monkeypatch.setenv("DEXFORGE_CACHE", str(tmp_path / "cache"))
    f = _write_instructions(tmp_path / "i.txt", INSTRUCTIONS[2:])
    out = tmp_path / "batch"
    failing = "001_lift_the_mug"
    opts = BatchOptions(input=f, out=out, executor="local", until="generate", fail_attempts={failing: 1})
    logs: list[str] = []
    res = run_batch(opts, log=logs.append)
    _check_batch(out, res, failing, n=2)
    assert any(line.startswith("[batch] retry  " + failing) for line in logs)
    with pytest.raises(ConfigError, match="--resume"):  # nothing written is overwritten by accident
        run_batch(opts, log=logs.append)
    before = {p: p.stat().st_mtime_ns for p in out.glob(f"*/{STATUS_FILE}")}
    opts.resume = True
    again = run_batch(opts, log=logs.append)
    assert again.submitted == 0 and again.skipped == 2 and again.done == 2
    assert {p: p.stat().st_mtime_ns for p in out.glob(f"*/{STATUS_FILE}")} == before  # nothing redone


def test_ray_batch_retry_and_resume(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("DEXFORGE_CACHE", str(tmp_path / "cache"))
    f = _write_instructions(tmp_path / "i.txt", INSTRUCTIONS)
    out = tmp_path / "batch"
    failing = "001_pick_up_the_bottle"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        opts = BatchOptions(input=f, out=out, executor="ray", until="generate", fail_attempts={failing: 1},
                            cache="per-task", cache_dir=tmp_path / "cache")
        res = run_batch(opts, log=lambda m: None)
        _check_batch(out, res, failing)
        pids = {read_status(out / r["id"])["result"]["pid"] for r in res.jobs}
        assert len(pids) >= 1
        opts.resume = True
        again = run_batch(opts, log=lambda m: None)
        assert again.submitted == 0 and again.skipped == 4
        # a job that keeps failing ends as failed after its retries, and the others are untouched
        g = _write_instructions(tmp_path / "g.txt", INSTRUCTIONS[:2])
        bad = run_batch(BatchOptions(input=g, out=tmp_path / "b2", executor="ray", until="generate", retries=1,
                                     fail_attempts={"000_open_the_cabinet_door": 5}), log=lambda m: None)
        assert bad.failed == 1 and bad.done == 1
        st = read_status(tmp_path / "b2" / "000_open_the_cabinet_door")
        assert st["status"] == "failed" and st["attempts"] == 2 and "InjectedFault" in st["error"]
        with pytest.raises(ConfigError, match="GPU"):  # never queued forever on a cluster without one
            run_batch(BatchOptions(input=g, out=tmp_path / "b3", executor="ray", until="generate",
                                   gpus_per_task=1), log=lambda m: None)
    finally:
        ray.shutdown()


def _job_that_caches(job, job_dir, attempt, cache_dir, resume):
    """A stand-in job (for the driver's cache handling only): answers one model request into its cache."""
    FMCache(cache_dir).put(f"answer-{job['id']}", backend="b", model="m", prompt_id="p", text=job["source"],
                           usage={}, latency_s=0.0)
    return {"seconds": 0.0, "task_dir": job_dir}


def test_per_task_caches_are_merged_into_the_batch_cache(tmp_path):
    f = _write_instructions(tmp_path / "i.txt", INSTRUCTIONS[:3])
    res = run_batch(BatchOptions(input=f, out=tmp_path / "b", executor="local", workers=2, cache="per-task",
                                 cache_dir=tmp_path / "cache"), log=lambda m: None, job_fn=_job_that_caches)
    assert res.done == 3
    c = FMCache(tmp_path / "cache")
    assert len(c) == 3 and c.get("answer-002_put_the_apple_in_the_bowl")["text"] == INSTRUCTIONS[2]
    assert (tmp_path / "b" / "000_open_the_cabinet_door" / "fm_cache" / "fm.sqlite").is_file()


def test_cli_run_batch_reports_bad_input(tmp_path):
    r = subprocess.run([sys.executable, "-m", "dexforge.cli", "run-batch", str(tmp_path / "none.txt"), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "neither an instructions file nor a directory" in r.stderr
    r = subprocess.run([sys.executable, "-m", "dexforge.cli", "run-batch", str(tmp_path), "--out", str(tmp_path / "o"),
                        "--executor", "slurm"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "slurm" in r.stderr
