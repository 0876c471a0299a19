"""What a worker runs for one job: the same recipe as ``dexforge run`` (instruction jobs) or as ``dexforge
train`` + ``eval`` + ``collect`` (task-directory jobs), into the job's own run directory.

The function takes and returns plain dicts, so every executor (process pool, Ray) can ship it. It sets the
thread count from the job's declared CPUs before anything imports the simulator, and points the model-answer
cache at the batch's cache (``cache_dir``), so workers share paid answers.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path
from typing import Any

from dexforge.scale.jobs import InjectedFault, JobSpec


def _set_threads(num_cpus: float) -> None:
    n = str(max(1, int(num_cpus)))
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = n
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import torch

        torch.set_num_threads(int(n))
    except Exception:  # noqa: BLE001 - torch is optional for generate-only jobs
        pass


def execute_job(job: dict[str, Any], job_dir: str, attempt: int, cache_dir: str | None = None,
                resume: bool = False) -> dict[str, Any]:
    """Run one job (``JobSpec.to_dict()``) into ``job_dir``; returns a small summary dict.

    ``attempt`` counts from 1; ``resume`` (a retry, or a resumed batch) continues what an earlier attempt wrote.
    """
    spec = JobSpec.from_dict(job)
    if attempt <= spec.fail_attempts:
        raise InjectedFault(f"job {spec.id}: injected failure on attempt {attempt} of {spec.fail_attempts}")
    _set_threads(spec.resources.num_cpus)
    if spec.options.get("sim_backend"):  # BatchSim reads it (as `--sim-backend` sets it for one command)
        os.environ["DEXFORGE_SIM_BACKEND"] = str(spec.options["sim_backend"])
    if cache_dir:
        os.environ["DEXFORGE_CACHE"] = str(cache_dir)
    out = Path(job_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if spec.kind == "instruction":
        res = _instruction_job(spec, out, resume)
    elif spec.kind == "task":
        res = _task_job(spec, out, resume)
    else:
        raise ValueError(f"job {spec.id}: unknown kind {spec.kind!r}")
    res["seconds"] = round(time.perf_counter() - t0, 2)
    res["pid"] = os.getpid()
    return res


def _instruction_job(spec: JobSpec, out: Path, resume: bool) -> dict[str, Any]:
    o = spec.options
    if spec.until == "generate":
        from dexforge.report import RunDir
        from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

        rd = RunDir(out)
        rd.write_config({"command": "run-batch/generate", "instruction": spec.source, **o})
        gen = {k: o[k] for k in ("llm", "seed", "robot") if k in o and o[k] is not None}
        if "robot" in gen and "robot" not in GenerateOptions.__dataclass_fields__:
            gen.pop("robot")
        summary = generate_tasks(GenerateOptions(out=out / "tasks", instruction=spec.source, resume=resume, **gen))
        tasks = [t.to_dict() for t in summary.tasks]
        ok = [t for t in tasks if t.get("error") is None]
        rd.update_metrics(stage="generate", tasks=tasks, generated=len(ok))
        if not ok:
            raise RuntimeError(f"job {spec.id}: generation failed: {tasks[0].get('error') if tasks else 'no task'}")
        return {"stage": "generate", "task_dir": str(out / "tasks" / ok[0]["task_dir"]), "generated": len(ok)}
    from dexforge.recipes.gendexhand import RunOptions, run_instruction

    fields = RunOptions.__dataclass_fields__
    kw = {k: v for k, v in o.items() if k in fields and v is not None}
    if spec.until != "collect":
        kw["collect"] = 0
    res = run_instruction(RunOptions(instruction=spec.source, out=out, resume=resume, progress=False, **kw))
    ev = res.get("eval", {})
    return {"stage": "collect" if kw.get("collect", 1) else "eval", "task_dir": res.get("task_dir"),
            "success_rate": ev.get("success_rate"), "episodes": ev.get("episodes")}


def _task_job(spec: JobSpec, out: Path, resume: bool) -> dict[str, Any]:
    """Copy the task directory into the job's run directory (the input is never written), then train, evaluate
    and collect there."""
    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions
    from dexforge.report import RunDir

    o = spec.options
    task_dir = out / "task"
    if not (task_dir / "task.yaml").is_file():
        tmp = out / "task.partial"
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(spec.source, tmp)
        tmp.replace(task_dir)
    rd = RunDir(out)
    rd.write_config({"command": "run-batch/task", "task_dir": spec.source, **o})
    fields = TrainOptions.__dataclass_fields__
    kw = {k: v for k, v in o.items() if k in fields and k not in ("resume", "progress") and v is not None}
    runner = TaskRunner(task_dir, TrainOptions(resume=resume, progress=False, **kw))
    res: dict[str, Any] = {"stage": "train", "task_dir": str(task_dir)}
    res["train"] = runner.train()
    if spec.until in ("eval", "collect"):
        ev = runner.evaluate(int(o.get("episodes", 32)))
        res.update(stage="eval", success_rate=ev.get("success_rate"), episodes=ev.get("episodes"))
        if spec.until == "collect" and int(o.get("collect", 0)) > 0 and (ev.get("success_rate") or 0) > 0:
            os.environ.setdefault("MINARI_DATASETS_PATH", str((out / "datasets").resolve()))
            ds_id = f"dexforge/{runner.cfg.name.replace('_', '-')}-{runner.opts.mode.replace('_', '-')}-v0"
            res["collect"] = runner.collect(int(o["collect"]), ds_id, progress=False)
            res["stage"] = "collect"
    rd.update_metrics(**{k: v for k, v in res.items() if k != "train"})
    return {k: v for k, v in res.items() if k != "train"}
