"""``dexforge run``: generate -> train -> eval -> collect, with a report."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from dexforge.recipes.gendexhand import PolicyError, StageFailedError, TaskRunner, TrainOptions, _plain
from dexforge.recipes.gendexhand_report import write_run_report


@dataclass
class RunOptions:
    """Options of ``dexforge run``: generate -> train -> eval -> collect, with a report."""

    instruction: str
    out: Path
    mode: str = "motion_planning"
    timesteps: int = 30_000
    """PPO env steps per RL stage (the default budget targets ~10 minutes on a 2-core CPU)."""
    num_envs: int = 32
    episodes: int = 32
    """Evaluation episodes."""
    collect: int = 16
    """Successful trajectories to collect into a Minari dataset (0 skips collection)."""
    llm: str | None = None
    resume: bool = False
    progress: bool = True
    seed: int = 0
    prior: str = "tuned"
    """RL stages' prior: ``tuned`` | ``generic`` | ``none`` (:attr:`~dexforge.recipes.gendexhand.TrainOptions.prior`)."""
    robot: str | None = None
    """Robot registry name the generated task uses (``ur10e_shadow``, ``franka_leap``...); None: generation's
    default."""


def run_instruction(opts: RunOptions) -> dict[str, Any]:
    """The main job: one task from ``instruction`` through to a policy, its evaluation and a dataset."""
    from dexforge.report import RunDir
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

    out = Path(opts.out)
    rd = RunDir(out)
    rd.write_config({"command": "run", **_plain({k: str(v) if isinstance(v, Path) else v for k, v in asdict(opts).items()})})
    t0 = time.perf_counter()
    gen_dir = out / "tasks"
    _log(f"generating the task for {opts.instruction!r}" + (f" on {opts.robot}" if opts.robot else ""))
    gen_kw = {} if opts.robot is None else {"robot": opts.robot}
    summary = generate_tasks(GenerateOptions(out=gen_dir, instruction=opts.instruction, llm=opts.llm, seed=opts.seed,
                                             resume=opts.resume, **gen_kw))
    ok = [t for t in summary.tasks if t.error is None]
    if not ok:
        raise PolicyError(f"task generation failed: {summary.tasks[0].error if summary.tasks else 'no task'}")
    task_dir = gen_dir / ok[0].task_dir
    t_gen = time.perf_counter() - t0
    _log(f"task generated in {t_gen:.1f} s: {task_dir}")
    runner = TaskRunner(task_dir, TrainOptions(mode=opts.mode, timesteps=opts.timesteps, num_envs=opts.num_envs,
                                               llm=opts.llm, resume=opts.resume, progress=opts.progress,
                                               seed=opts.seed, prior=opts.prior))
    try:
        train = runner.train()
    except StageFailedError as exc:
        rd.update_metrics(task_dir=str(task_dir), generate_seconds=round(t_gen, 1),
                          stopped={"stage": exc.stage, "reason": exc.reason, "hint": exc.hint},
                          seconds=round(time.perf_counter() - t0, 1))
        raise
    t_train = time.perf_counter() - t0 - t_gen
    _log(f"evaluating the chain on {opts.episodes} held-out worlds")
    ev = runner.evaluate(opts.episodes)
    _log(f"evaluation: success rate {ev['success_rate']:.3f}")
    res: dict[str, Any] = {"task_dir": str(task_dir), "generate_seconds": round(t_gen, 1),
                           "train_seconds": round(t_train, 1), "train": train, "eval": ev}
    if opts.collect > 0 and ev["success_rate"] > 0:
        import os

        os.environ.setdefault("MINARI_DATASETS_PATH", str((out / "datasets").resolve()))
        ds_id = f"dexforge/{runner.cfg.name.replace('_', '-')}-{opts.mode.replace('_', '-')}-v0"
        from dexforge.learn.datasets import datasets_root

        if (datasets_root() / ds_id).exists():
            import shutil

            shutil.rmtree(datasets_root() / ds_id)
        _log(f"collecting {opts.collect} successful trajectories")
        res["collect"] = runner.collect(opts.collect, ds_id, progress=opts.progress)
    res["seconds"] = round(time.perf_counter() - t0, 1)
    try:
        res["artifacts"] = write_run_report(out, runner, res)
    except Exception as exc:  # noqa: BLE001 - a missing GL context must not lose the results
        res["report_error"] = f"{type(exc).__name__}: {exc}"
    rd.update_metrics(**{k: v for k, v in res.items() if k != "artifacts"})
    return res




def _log(msg: str) -> None:
    import sys

    print(f"[dexforge {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)
