"""``dexforge train | eval | collect | run``: GenDexHand policy generation on generated tasks."""

from __future__ import annotations

from pathlib import Path

import typer

MODE_HELP = "no_subgoal | subgoals | freeze_dofs | motion_planning (default; GenDexHand Figure 4 modes)."
PRIOR_HELP = ("RL stages' prior: tuned (default: the action's tuned primitive + PPO residual) | generic (the "
              "primitive without per-task constants) | none (PPO alone).")


SIM_BACKEND_HELP = "Simulation backend: cpu (MuJoCo C threads, default) | warp (MuJoCo Warp; docs/sim_warp.md)."


def _threads(sim_backend: str = "cpu") -> None:
    import os

    import torch

    torch.set_num_threads(1)
    os.environ["DEXFORGE_SIM_BACKEND"] = sim_backend  # read by every BatchSim the verb builds


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train(
        task_dir: Path = typer.Argument(..., help="A task directory (task.yaml) written by `dexforge generate`."),
        mode: str = typer.Option("motion_planning", "--mode", help=MODE_HELP),
        timesteps: int = typer.Option(40_000, "--timesteps", min=0, help="PPO env steps per RL stage."),
        num_envs: int = typer.Option(32, "--num-envs", min=1, help="Parallel worlds."),
        resume: bool = typer.Option(False, "--resume", help="Continue models and step counts; reuse accepted code."),
        llm: str = typer.Option(None, "--llm", help="Model backend (heuristic | openai:<m> | anthropic:<m> | replay:<f>)."),
        seed: int = typer.Option(0, "--seed"),
        prior: str = typer.Option("tuned", "--prior", help=PRIOR_HELP),
        json_out: bool = typer.Option(False, "--json", help="Print the metrics as JSON."),
        sim_backend: str = typer.Option("cpu", "--sim-backend", help=SIM_BACKEND_HELP),
    ):
        """Generate each stage's reward/success/observation code, plan or train it, chain the stages."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

        _threads(sim_backend)
        try:
            r = TaskRunner(task_dir, TrainOptions(mode=mode, timesteps=timesteps, num_envs=num_envs, resume=resume,
                                                  llm=llm, seed=seed, progress=not json_out, prior=prior))
            m = r.train()
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json(m)
        else:
            for row in m["stages"]:
                base = f" (prior alone {row['prior_success_rate']:.2f})" if "prior_success_rate" in row else ""
                typer.echo(f"{row['stage']}: {row['method']} [{row['control_mode']}] start->success "
                           f"{row['pool_success_rate']:.2f}{base}, env steps {row['env_steps']}")
            typer.echo(f"models and code under {r.out}")

    @app.command("eval")
    def evaluate(
        task_dir: Path = typer.Argument(..., help="A trained task directory."),
        mode: str = typer.Option("motion_planning", "--mode", help=MODE_HELP),
        episodes: int = typer.Option(64, "--episodes", min=1),
        num_envs: int = typer.Option(32, "--num-envs", min=1),
        seed: int = typer.Option(0, "--seed"),
        prior: str = typer.Option("tuned", "--prior", help="The prior the stages were trained with. " + PRIOR_HELP),
        json_out: bool = typer.Option(False, "--json"),
        sim_backend: str = typer.Option("cpu", "--sim-backend", help=SIM_BACKEND_HELP),
    ):
        """Chained rollouts of the trained stages: {"episodes", "success_rate", "per_stage": [...]}."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

        _threads(sim_backend)
        try:
            res = TaskRunner(task_dir, TrainOptions(mode=mode, num_envs=num_envs, seed=seed, resume=True,
                                                    prior=prior)).evaluate(episodes)
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json(res)
        else:
            typer.echo(f"success rate {res['success_rate']:.3f} over {res['episodes']} episodes")
            for s in res["per_stage"]:
                typer.echo(f"  {s['stage']}: {s['succeeded']}/{s['entered']}")

    @app.command("collect")
    def collect(
        task_dir: Path = typer.Argument(..., help="A trained task directory."),
        episodes: int = typer.Option(1000, "--episodes", min=1, help="Successful trajectories to collect."),
        out: str = typer.Option(..., "--out", help="Minari dataset id, e.g. dexforge/open-cabinet-v0."),
        mode: str = typer.Option("motion_planning", "--mode", help=MODE_HELP),
        num_envs: int = typer.Option(32, "--num-envs", min=1),
        max_episodes: int = typer.Option(None, "--max-episodes", help="Give up after this many rollouts."),
        prior: str = typer.Option("tuned", "--prior", help="The prior the stages were trained with. " + PRIOR_HELP),
        json_out: bool = typer.Option(False, "--json"),
        sim_backend: str = typer.Option("cpu", "--sim-backend", help=SIM_BACKEND_HELP),
    ):
        """Roll the chain out until N successes; export a Minari dataset (MINARI_DATASETS_PATH)."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

        _threads(sim_backend)
        try:
            res = TaskRunner(task_dir, TrainOptions(mode=mode, num_envs=num_envs, resume=True, prior=prior)).collect(
                episodes, out, max_episodes=max_episodes)
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json(res)
        else:
            typer.echo(f"{res['episodes']} successful episodes in {res['env_steps']} env steps -> {out}")

    @app.command("run")
    def run(
        instruction: str = typer.Argument(..., help='What to do, e.g. "open the cabinet door".'),
        out: Path = typer.Option(..., "--out", help="Run directory."),
        mode: str = typer.Option("motion_planning", "--mode", help=MODE_HELP),
        timesteps: int = typer.Option(30_000, "--timesteps", min=0, help="PPO env steps per RL stage."),
        num_envs: int = typer.Option(32, "--num-envs", min=1),
        episodes: int = typer.Option(32, "--episodes", min=1, help="Evaluation episodes."),
        collect_n: int = typer.Option(16, "--collect", min=0, help="Successful trajectories to collect (0: skip)."),
        llm: str = typer.Option(None, "--llm"),
        resume: bool = typer.Option(False, "--resume"),
        prior: str = typer.Option("tuned", "--prior", help=PRIOR_HELP),
        robot: str = typer.Option(None, "--robot", help="Robot of the generated task (ur10e_shadow | franka_leap "
                                                        "...; default: generation's)."),
        json_out: bool = typer.Option(False, "--json"),
        sim_backend: str = typer.Option("cpu", "--sim-backend", help=SIM_BACKEND_HELP),
    ):
        """generate -> train -> eval -> collect, with videos, curves and report.html under --out."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.recipes.gendexhand import RunOptions, run_instruction

        _threads(sim_backend)
        try:
            res = run_instruction(RunOptions(instruction=instruction, out=out, mode=mode, timesteps=timesteps,
                                             num_envs=num_envs, episodes=episodes, collect=collect_n, llm=llm,
                                             resume=resume, progress=not json_out, prior=prior, robot=robot))
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json(res)
        else:
            typer.echo(f"success rate {res['eval']['success_rate']:.3f}; report: {out / 'report.html'}")
