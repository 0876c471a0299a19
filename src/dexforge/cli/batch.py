"""``dexforge run-batch``: many tasks, one job each, on a local process pool or a Ray cluster."""

from __future__ import annotations

import sys
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    @app.command("run-batch")
    def run_batch_cmd(
        input: Path = typer.Argument(..., help="INSTRUCTIONS.txt (one per line, '#' comments) or a TASKS_DIR."),
        out: Path = typer.Option(..., "--out", help="Batch directory (one run directory per job inside)."),
        executor: str = typer.Option("local", "--executor", help="local (process pool sized to the cores) | ray."),
        address: str = typer.Option(None, "--address", help="Ray cluster address (auto, ray://host:10001)."),
        until: str = typer.Option("collect", "--until", help="Last stage per job: generate | train | eval | collect."),
        resume: bool = typer.Option(False, "--resume", help="Continue a batch: finished jobs are not rerun."),
        retries: int = typer.Option(1, "--retries", min=0, help="Extra attempts per failed job."),
        workers: int = typer.Option(None, "--workers", min=1, help="Local pool size (default cores // cpus)."),
        cpus: float = typer.Option(1.0, "--cpus-per-task", help="CPU cores declared per job."),
        gpus: float = typer.Option(None, "--gpus-per-task", help="GPUs declared per job (Ray; default 1 with warp)."),
        sim_backend: str = typer.Option("cpu", "--sim-backend", help="cpu (C threads) | warp (MuJoCo Warp) per job."),
        cache: str = typer.Option("shared", "--cache", help="shared (one sqlite, WAL) | per-task (merged after)."),
        mode: str = typer.Option("motion_planning", "--mode", help="Policy mode of every job."),
        timesteps: int = typer.Option(None, "--timesteps", min=0, help="PPO env steps per RL stage."),
        num_envs: int = typer.Option(None, "--num-envs", min=1),
        episodes: int = typer.Option(None, "--episodes", min=1, help="Evaluation episodes per job."),
        collect_n: int = typer.Option(None, "--collect", min=0, help="Trajectories to collect per job."),
        llm: str = typer.Option(None, "--llm"),
        seed: int = typer.Option(None, "--seed"),
        json_out: bool = typer.Option(False, "--json", help="Print the batch metrics as JSON."),
    ):
        """Run every instruction (or task directory) as its own job; failed jobs are retried, --resume skips
        finished ones. Each job's results are a `dexforge run` directory under --out; --out/report.html links them."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.scale import BatchOptions, run_batch

        recipe = {"mode": mode, "timesteps": timesteps, "num_envs": num_envs, "episodes": episodes,
                  "collect": collect_n, "llm": llm, "seed": seed, "sim_backend": sim_backend}
        if sim_backend not in ("cpu", "warp"):
            fail(f"--sim-backend: must be cpu or warp, got {sim_backend!r}")
        if gpus is None:
            gpus = 1.0 if sim_backend == "warp" else 0.0
        opts = BatchOptions(input=input, out=out, executor=executor, address=address, until=until, resume=resume,
                            retries=retries, workers=workers, cpus_per_task=cpus, gpus_per_task=gpus, cache=cache,
                            recipe={k: v for k, v in recipe.items() if v is not None})
        log = (lambda m: print(m, file=sys.stderr, flush=True)) if json_out else (lambda m: print(m, flush=True))
        try:
            res = run_batch(opts, log=log)
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json(res.to_dict())
        if res.failed:
            raise typer.Exit(1)
