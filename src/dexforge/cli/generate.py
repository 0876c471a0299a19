"""``dexforge generate | refine | diversity``: generative simulation of dexterous tasks (GenDexHand)."""

from __future__ import annotations

from pathlib import Path

import typer

from dexforge.cli._common import echo_json, fail


def register(app: typer.Typer) -> None:
    @app.command("generate")
    def generate(
        out: Path = typer.Option(..., "--out", help="Run directory (one sub-directory per task)."),
        num: int = typer.Option(1, "--num", min=1, help="Number of tasks to generate."),
        instruction: str = typer.Option(None, "--instruction", help="Build the task this sentence asks for; exits 1 "
                                        "naming the verb or object the backend cannot map."),
        seed: int = typer.Option(0, "--seed"),
        llm: str = typer.Option(None, "--llm", help="heuristic (default), openai:<model>, anthropic:<model>, replay:<file>"),
        max_refine: int = typer.Option(3, "--max-refine", min=0, help="Largest number of critique rounds."),
        robot: str = typer.Option("ur10e_shadow", "--robot", help="Robot of every task: ur10e_shadow | franka_leap "
                                                                  "(`dexforge assets` lists the registry)."),
        resume: bool = typer.Option(False, "--resume", help="Continue a run in OUT, skipping finished tasks."),
        no_render: bool = typer.Option(False, "--no-render", help="Skip the per-round PNG renders."),
        executor: str = typer.Option(None, "--executor",
                                     help="Build the proposed tasks in parallel: local (process pool) | ray."),
        address: str = typer.Option(None, "--address", help="Ray cluster address (with --executor ray)."),
        workers: int = typer.Option(None, "--workers", min=1, help="Local pool size (default: the cores)."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Propose, configure, render-and-refine and decompose NUM tasks into OUT/<task_name>/.

        Exits 1 when any task failed (an instruction it cannot map, a proposal it could not validate, a scene
        that stays kinematically infeasible after refinement), naming the first failure; the other tasks are
        still written."""
        from dexforge.errors import DexforgeError
        from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

        opts = GenerateOptions(out=out, num=num, instruction=instruction, seed=seed, llm=llm, max_refine=max_refine,
                               robot=robot, resume=resume, render=not no_render)

        def _line(t):
            if not json_out:
                state = "error: " + t.error if t.error else (
                    f"checks {'pass' if t.passed_before else 'FAIL'} -> {'pass' if t.passed_after else 'FAIL'} "
                    f"after {t.rounds} round(s), {t.seconds:.1f} s"
                    + (f"; {len(t.substitutions)} substitution(s), see task.yaml" if t.substitutions else ""))
                typer.echo(f"[{t.index + 1}/{num}] {t.task_dir or '-'}: {state}")

        try:
            build_map = None
            if executor is not None:
                from dexforge.scale.generate import executor_build_map

                build_map = executor_build_map(executor, address=address, workers=workers,
                                               log=lambda m: typer.echo(m, err=True))
            summary = generate_tasks(opts, on_task=_line, build_map=build_map)
        except DexforgeError as exc:
            fail(str(exc))
        m = summary.metrics()
        if json_out:
            echo_json(m)
        else:
            typer.echo(f"{m['num_tasks']} tasks in {out}: {m['frac_pass_before_refine']:.0%} pass every check before "
                       f"refinement, {m['frac_pass_after_refine']:.0%} after; {m['seconds_per_task']:.1f} s/task")
        failed = [t for t in summary.tasks if t.error]
        if failed:  # a task that cannot be trained as written (e.g. kinematically infeasible) is a failure
            first = failed[0]
            fail(f"{len(failed)} of {len(summary.tasks)} task(s) failed; {first.task_dir or '-'}: {first.error}")

    @app.command("refine")
    def refine(
        task_dir: Path = typer.Argument(..., help="A task directory written by `dexforge generate`."),
        llm: str = typer.Option(None, "--llm"),
        max_refine: int = typer.Option(3, "--max-refine", min=0),
        no_render: bool = typer.Option(False, "--no-render"),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Re-run render-and-refine on TASK_DIR/task.yaml (original kept as task.orig.yaml)."""
        from dexforge.errors import DexforgeError
        from dexforge.tasks.pipeline import refine_task_dir

        try:
            rec = refine_task_dir(task_dir, llm=llm, max_refine=max_refine, render=not no_render)
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json({k: v for k, v in rec.items() if k != "rounds"} | {"failed": rec["rounds"][-1].get("failed", [])})
        else:
            typer.echo(f"{task_dir}: checks {'pass' if rec['passed_before'] else 'FAIL'} -> "
                       f"{'pass' if rec['passed_after'] else 'FAIL'} after {rec['num_rounds']} round(s), "
                       f"{rec['num_directives']} directive(s) applied; wrote {task_dir / 'task.yaml'}")

    @app.command("diversity")
    def diversity(
        run_dir: Path = typer.Argument(..., help="A run directory of generated tasks."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Mean pairwise cosine similarity of the task descriptions (all-MiniLM-L6-v2; lower = more diverse)."""
        from dexforge.errors import DexforgeError
        from dexforge.tasks.diversity import diversity_of_dir

        try:
            res = diversity_of_dir(run_dir)
        except DexforgeError as exc:
            fail(str(exc))
        if json_out:
            echo_json(res.to_dict())
        else:
            typer.echo(f"{res.num_tasks} tasks, mean cosine {res.mean_cosine:.4f} under {res.encoder} "
                       "(paper: GenDexHand 0.288, RoboGen 0.191, Meta-World 0.521)")
