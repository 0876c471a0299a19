"""``dexforge codex run``: the CoDex pipeline (added to the ``codex`` group of ``cli/codex.py``)."""

from __future__ import annotations

from pathlib import Path

import typer


def add_run_command(sub: typer.Typer) -> None:
    """Register ``run`` on the ``codex`` sub-app."""

    @sub.command("run")
    def run(task: str = typer.Argument(..., help="the task, e.g. 'spray the plant'"),
            out: Path = typer.Option(..., "--out", help="run directory (reruns reuse grounding, goal, grasps)"),
            llm: str = typer.Option(None, "--llm", help="model backend spec (default: heuristic)"),
            goal: str = typer.Option("vlm-cem", "--goal",
                                     help="vlm-cem | vlm-cem-directional | pivot-se3 | pivot-translation"),
            candidates: int = typer.Option(3, help="grasp candidates"),
            trials: int = typer.Option(5, help="randomized placements per candidate"),
            pool: int = typer.Option(3, help="grasps synthesized per kept candidate (unreachable or table-"
                                              "penetrating ones are dropped)"),
            rl_episodes: int = typer.Option(512, help="PPO budget in episodes (0: the primitive alone)"),
            seed: int = typer.Option(0),
            validate: bool = typer.Option(True, "--validate/--no-validate",
                                          help="after PPO keep the prior on candidates where it validates better"),
            no_video: bool = typer.Option(False, "--no-video", help="skip the rollout videos"),
            json_out: bool = typer.Option(False, "--json")):
        """Ground the tool's activation and effect points, search the goal pose, synthesize functional grasps,
        run grasp-move-actuate (primitive alone, then after PPO) on randomized worlds; rates of the four
        criteria in metrics.json, report.html under --out."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.errors import DexforgeError
        from dexforge.goals.cem import METHODS
        from dexforge.recipes.codex import CodexConfig, run_codex

        if goal not in METHODS:
            fail(f"--goal: unknown method '{goal}' ({', '.join(METHODS)})")
        if candidates < 1 or trials < 1 or pool < 1 or rl_episodes < 0:
            fail("--candidates, --trials and --pool must be >= 1, --rl-episodes >= 0")
        cfg = CodexConfig(goal=goal, candidates=candidates, trials=trials, pool=pool, rl_episodes=rl_episodes, seed=seed,
                          validate=validate, video=not no_video)
        log = (lambda s: typer.echo(s, err=True)) if json_out else typer.echo
        try:
            m = run_codex(task, out, llm=llm, cfg=cfg, log=log)
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json({k: m[k] for k in ("stable", "moved", "actuated", "holistic", "episodes")})
        else:
            typer.echo(f"{task!r} ({m['task']}): stable {m['stable']:.2f}, moved {m['moved']:.2f}, actuated "
                       f"{m['actuated']:.2f}, holistic {m['holistic']:.2f} over {m['episodes']} episodes "
                       f"({m['policy']}), {m['seconds']['total']:.0f} s -> {out}")
