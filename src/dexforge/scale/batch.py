"""The batch driver: one job per task, submitted to an executor, retried per job, resumable.

Batch directory (``--out``)::

    batch.json                 the manifest: options and every job (written first, atomically)
    <job_id>/                  the job's run directory, as ``dexforge run`` writes it (metrics.json, report.html)
    <job_id>/job_status.json   done | failed, attempts, seconds, error, result (atomic; the resume marker)
    metrics.json               per-job status and success rate, totals, executor, wall time
    report.html                an index linking every job's report

A killed batch resumes with ``resume=True``: jobs whose ``job_status.json`` says ``done`` are not submitted
again; the others run with their recipe's own ``resume`` (a half-trained stage continues).
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dexforge.errors import ConfigError
from dexforge.scale.executors import EXECUTORS
from dexforge.scale.jobs import STAGES, JobSpec, Resources, jobs_from_input, read_status, write_status
from dexforge.scale.runner import execute_job
from dexforge.utils.io import atomic_write_json

CACHE_MODES = ("shared", "per-task")


@dataclass
class BatchOptions:
    """Options of ``dexforge run-batch`` (and of :func:`run_batch`)."""

    input: Path
    """``INSTRUCTIONS.txt`` (one instruction per line) or a ``TASKS_DIR`` from ``dexforge generate``."""
    out: Path
    """Batch directory."""
    executor: str = "local"
    """``local`` (process pool sized to the cores) or ``ray``."""
    address: str | None = None
    """Ray cluster address (``auto``, ``ray://host:10001``); none starts or reuses a local instance."""
    until: str = "collect"
    """Last stage per job: ``generate``, ``train``, ``eval`` or ``collect`` (a full ``dexforge run``)."""
    resume: bool = False
    """Continue a batch in ``out``: finished jobs are skipped, unfinished ones continue."""
    retries: int = 1
    """Extra attempts per failed job (each retry continues the job's partial run)."""
    workers: int | None = None
    """Local pool size (default: cores // cpus_per_task)."""
    cpus_per_task: float = 1.0
    """CPU cores declared per job (Ray schedules on it; the job's simulator threads)."""
    gpus_per_task: float = 0.0
    """GPUs declared per job (Ray only; for ``--sim-backend warp``)."""
    cache: str = "shared"
    """``shared``: every worker uses one sqlite cache (WAL; one machine or one local disk). ``per-task``: each job
    writes its own cache in its run directory and the driver merges it into ``cache_dir`` when the job ends
    (for clusters without a shared local disk: sqlite over NFS is not safe)."""
    cache_dir: Path | None = None
    """The batch's model-answer cache (default ``$DEXFORGE_CACHE`` or ``~/.cache/dexforge``)."""
    recipe: dict[str, Any] = field(default_factory=dict)
    """Passed to each job's recipe: ``mode``, ``timesteps``, ``num_envs``, ``episodes``, ``collect``, ``llm``,
    ``seed``, ``robot``, ``sim_backend`` (``cpu`` | ``warp``: exported as ``DEXFORGE_SIM_BACKEND`` in the worker)."""
    fail_attempts: dict[str, int] = field(default_factory=dict)
    """Fault injection for tests: job id -> attempts that fail before the job runs."""


@dataclass
class BatchResult:
    jobs: list[dict[str, Any]]
    seconds: float
    done: int
    failed: int
    skipped: int
    submitted: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _check(opts: BatchOptions) -> None:
    if opts.executor not in EXECUTORS:
        EXECUTORS.get(opts.executor)  # raises with the known names
    if opts.until not in STAGES:
        raise ConfigError(f"must be one of {', '.join(STAGES)}", "until")
    if opts.cache not in CACHE_MODES:
        raise ConfigError(f"must be one of {', '.join(CACHE_MODES)}", "cache")
    if opts.retries < 0:
        raise ConfigError("must be >= 0", "retries")
    if opts.cpus_per_task <= 0 or opts.gpus_per_task < 0:
        raise ConfigError("cpus must be > 0 and gpus >= 0", "resources")


def _manifest(opts: BatchOptions, jobs: list[JobSpec]) -> dict[str, Any]:
    path = Path(opts.out) / "batch.json"
    old = json.loads(path.read_text()) if path.is_file() else None
    if old is not None and not opts.resume:
        raise ConfigError(f"{opts.out} already holds a batch: pass --resume to continue it, or choose another --out",
                          "out")
    known = {j["id"]: j for j in (old or {}).get("jobs", [])}
    for j in jobs:
        known[j.id] = j.to_dict()
    m = {"input": str(opts.input), "executor": opts.executor, "until": opts.until, "recipe": opts.recipe,
         "jobs": list(known.values()), "created": (old or {}).get("created", time.time())}
    atomic_write_json(path, m)
    return m


def _error_text(exc: BaseException) -> str:
    tb = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    return tb.splitlines()[-1] if tb else repr(exc)


def run_batch(opts: BatchOptions, *, log: Callable[[str], None] = print,
              job_fn: Callable[..., dict] = execute_job) -> BatchResult:
    """Run every job of ``opts.input`` on ``opts.executor``; see the module docstring for the layout."""
    from dexforge.fm.cache import FMCache, default_cache_dir

    _check(opts)
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    res = Resources(num_cpus=opts.cpus_per_task, num_gpus=opts.gpus_per_task)
    jobs = jobs_from_input(opts.input, until=opts.until, resources=res, options=opts.recipe)
    for j in jobs:
        j.fail_attempts = int(opts.fail_attempts.get(j.id, 0))
    _manifest(opts, jobs)
    cache_dir = Path(opts.cache_dir) if opts.cache_dir else default_cache_dir()
    FMCache(cache_dir)  # create it (and its WAL journal) before workers race to

    t0 = time.perf_counter()
    rows: dict[str, dict[str, Any]] = {}
    todo: list[JobSpec] = []
    for j in jobs:
        st = read_status(out / j.id)
        if opts.resume and st is not None and st.get("status") == "done":
            rows[j.id] = {**st, "id": j.id, "skipped": True}
        else:
            todo.append(j)
    skipped = len(jobs) - len(todo)
    log(f"[batch] {len(jobs)} jobs, {skipped} already done, {len(todo)} to run on '{opts.executor}'"
        + (f" ({opts.address})" if opts.address else ""))

    by_id = {j.id: j for j in todo}
    attempts = {j.id: 0 for j in todo}
    started = {j.id: 0.0 for j in todo}
    ex = EXECUTORS.get(opts.executor)(address=opts.address, workers=opts.workers,
                                      cpus_per_job=opts.cpus_per_task)

    def submit(j: JobSpec) -> None:
        attempts[j.id] += 1
        started[j.id] = time.perf_counter()
        per_task = out / j.id / "fm_cache" if opts.cache == "per-task" else cache_dir
        resume = opts.resume or attempts[j.id] > 1
        ex.submit(j.id, job_fn, (j.to_dict(), str(out / j.id), attempts[j.id], str(per_task), resume), j.resources)

    submitted = 0
    try:
        for j in todo:
            submit(j)
            submitted += 1
        while ex.pending():
            for key, ok, value in ex.poll(timeout=5.0):
                j = by_id[key]
                secs = round(time.perf_counter() - started[key], 2)
                if opts.cache == "per-task":
                    part = out / key / "fm_cache" / "fm.sqlite"
                    if part.is_file():
                        FMCache(cache_dir).merge_from(part)
                if ok:
                    secs = float(value.get("seconds", secs))  # the job's own run time, not its queueing
                    st = {"status": "done", "attempts": attempts[key], "seconds": secs, "error": None,
                          "result": value}
                    write_status(out / key, st)
                    rows[key] = {**st, "id": key}
                    log(f"[batch] done   {key} (attempt {attempts[key]}, {secs:.1f} s)"
                        + (f" success_rate={value.get('success_rate')}" if value.get("success_rate") is not None
                           else ""))
                elif attempts[key] <= opts.retries:
                    log(f"[batch] retry  {key}: attempt {attempts[key]} failed: {_error_text(value)}")
                    submit(j)
                    submitted += 1
                else:
                    st = {"status": "failed", "attempts": attempts[key], "seconds": secs,
                          "error": _error_text(value), "result": None}
                    write_status(out / key, st)
                    rows[key] = {**st, "id": key}
                    log(f"[batch] failed {key} after {attempts[key]} attempts: {st['error']}")
            _summarize(out, opts, jobs, rows, time.perf_counter() - t0, final=False)
    finally:
        ex.shutdown()
    result = _summarize(out, opts, jobs, rows, time.perf_counter() - t0, final=True, submitted=submitted,
                        skipped=skipped)
    log(f"[batch] finished: {result.done} done, {result.failed} failed, {result.skipped} skipped, "
        f"{result.seconds:.1f} s -> {out / 'report.html'}")
    return result


def _summarize(out: Path, opts: BatchOptions, jobs: list[JobSpec], rows: dict[str, dict[str, Any]],
               seconds: float, *, final: bool, submitted: int = 0, skipped: int = 0) -> BatchResult:
    table = []
    for j in jobs:
        r = rows.get(j.id)
        res = (r or {}).get("result") or {}
        table.append({"id": j.id, "source": j.source, "status": (r or {}).get("status", "running"),
                      "skipped": bool((r or {}).get("skipped")), "attempts": (r or {}).get("attempts", 0),
                      "seconds": (r or {}).get("seconds"), "success_rate": res.get("success_rate"),
                      "error": (r or {}).get("error")})
    done = sum(t["status"] == "done" for t in table)
    failed = sum(t["status"] == "failed" for t in table)
    result = BatchResult(table, round(seconds, 2), done, failed, skipped, submitted)
    atomic_write_json(out / "metrics.json", {"executor": opts.executor, "address": opts.address,
                                             "until": opts.until, **result.to_dict()})
    if final:
        _report(out, result)
    return result


def _report(out: Path, result: BatchResult) -> None:
    import html

    rows = []
    for t in result.jobs:
        link = out / t["id"] / "report.html"
        name = (f'<a href="{html.escape(t["id"])}/report.html">{html.escape(t["id"])}</a>' if link.is_file()
                else html.escape(t["id"]))
        sr = "" if t["success_rate"] is None else f"{t['success_rate']:.2f}"
        rows.append(f"<tr><td>{name}</td><td>{html.escape(t['source'])}</td><td>{t['status']}"
                    f"{' (skipped: done before)' if t['skipped'] else ''}</td><td>{t['attempts']}</td>"
                    f"<td>{sr}</td><td>{html.escape(t['error'] or '')}</td></tr>")
    body = ("<table border=1 cellpadding=4><tr><th>job</th><th>input</th><th>status</th><th>attempts</th>"
            "<th>success rate</th><th>error</th></tr>" + "".join(rows) + "</table>")
    from dexforge.utils.io import atomic_write_text

    atomic_write_text(out / "report.html",
                      "<!doctype html><meta charset=utf-8><title>dexforge batch</title>"
                      f"<h1>dexforge batch</h1><p>{result.done} done, {result.failed} failed, "
                      f"{result.skipped} skipped, {result.seconds:.1f} s</p>{body}")
