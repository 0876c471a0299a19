"""``dexforge iker run|bench``: IKER keypoint rewards (keypoints -> model program -> PPO -> replan)."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    sub = typer.Typer(help="IKER: VLM-written keypoint rewards, PPO from scratch, iterative replanning.",
                      no_args_is_help=True)

    @sub.command("run")
    def run(instruction: str = typer.Argument(..., help="what to do, e.g. 'place the left shoe on the shoe rack'"),
            scene: Path = typer.Option(..., "--scene", help="scene YAML"),
            out: Path = typer.Option(..., "--out", help="run directory"),
            robot: str = typer.Option("", help="franka_gripper (the paper's) | franka_leap | ur10e_shadow; "
                                               "default: the scene's robot"),
            llm: str = typer.Option(None, "--llm", help="model backend spec (default: heuristic)"),
            mode: str = typer.Option("keypoint", help="keypoint (IKER) | pose (the pose baseline)"),
            train_steps: int = typer.Option(20_000, help="PPO env steps per stage"),
            num_envs: int = typer.Option(32, help="training worlds"),
            eval_envs: int = typer.Option(16, help="evaluation worlds"),
            max_stages: int = typer.Option(4, help="stage budget (stages + retries)"),
            seed: int = typer.Option(0),
            static: list[str] = typer.Option([], "--static", help="loose object used as a fixture (its keypoints "
                                                                   "go on its upward surfaces); repeatable"),
            json_out: bool = typer.Option(False, "--json")):
        """Run IKER: writes metrics.json (success_rate, episodes with final object poses), per-stage
        overlay.png / program.py / policy, and report.html under --out."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.fm.client import client_for_run
        from dexforge.recipes.iker import ROBOTS, IkerConfig, run_iker
        from dexforge.scene import load_scene

        if robot and robot not in ROBOTS:
            fail(f"--robot: unknown robot '{robot}' ({', '.join(ROBOTS)})")
        if mode not in ("keypoint", "pose"):
            fail(f"--mode: must be keypoint or pose, got '{mode}'")
        try:
            cfg = load_scene(scene)
            client = client_for_run(out, llm)
            m = run_iker(instruction, cfg, out, client,
                         IkerConfig(mode=mode, robot=robot or None, num_envs=num_envs, train_steps=train_steps,
                                    eval_envs=eval_envs, max_stages=max_stages, seed=seed, progress=not json_out,
                                    static=tuple(static)))
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json({k: m[k] for k in ("instruction", "mode", "robot", "done", "success_rate", "stages",
                                         "wall_seconds")})
        else:
            typer.echo(f"{instruction!r}: success {m['success_rate']:.2f} over {len(m['episodes'])} worlds, "
                       f"{len(m['stages'])} stage(s), done={m['done']}, {m['wall_seconds']:.0f} s -> {out}")

    @sub.command("bench")
    def bench(out: Path = typer.Option(Path("runs/iker_bench"), "--out", help="bench directory (resumable)"),
              full: bool = typer.Option(False, "--full", help="150k PPO env steps per policy in every row (default: "
                                                              "60k, 100k for book_push, 30k for the pose rows, 40k "
                                                              "per chain round); one policy per scenario, mode and "
                                                              "moved object"),
              configs: int = typer.Option(10, help="configurations per scenario"),
              train_steps: int = typer.Option(0, help="PPO env steps per policy in every row (overrides --full)"),
              no_chain: bool = typer.Option(False, "--no-chain"),
              llm: str = typer.Option(None, "--llm"),
              json_out: bool = typer.Option(False, "--json")):
        """4 scenarios x {keypoint, pose} at 5 cm mean keypoint distance, and the 3-step chain."""
        import sys

        from dexforge.cli._common import echo_json
        from dexforge.fm.client import client_for_run
        from dexforge.recipes.iker_bench import BenchConfig, run_bench

        cfg = BenchConfig(configs=configs, chain=not no_chain)
        if train_steps or full:  # one budget for every row
            cfg = BenchConfig(configs=configs, chain=not no_chain, train_steps=train_steps or 150_000, budget={})
        rows = run_bench(out, client_for_run(out, llm), cfg, progress=lambda s: print(s, file=sys.stderr))
        if json_out:
            echo_json(rows)
        else:
            for r in rows:
                typer.echo(str(r))

    app.add_typer(sub, name="iker")
