"""``dexforge codex ...``: CoDex functional manipulation. ``codex grasp`` synthesizes functional grasps;
each subcommand is added by its own ``_add_<name>(group)`` so the group stays small and modular."""

from __future__ import annotations

from pathlib import Path

import typer


def _vec3(text: str | None, flag: str):
    from dexforge.cli._common import fail

    if text is None:
        return None
    try:
        v = [float(t) for t in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3:
        fail(f"{flag} must be three comma-separated numbers (x,y,z), got '{text}'")
    return v


def _add_grasp(group: typer.Typer) -> None:
    @group.command("grasp")
    def grasp(
        object_id: str = typer.Option(..., "--object", help="Functional object id, e.g. functional/spray_bottle."),
        num: int = typer.Option(10, "--num", min=1, help="Grasps to synthesize."),
        seed: int = typer.Option(0, "--seed", help="RNG seed."),
        p_act: str = typer.Option(None, "--p-act", help="Activation point x,y,z in the object frame (m); "
                                  "default: the object's annotated activation site."),
        d_act: str = typer.Option(None, "--d-act", help="Press direction x,y,z; default: the actuation_dir site."),
        algorithm: str = typer.Option("LD_SLSQP", "--algorithm", help="nlopt algorithm: LD_SLSQP | LD_MMA | LN_COBYLA."),
        table: bool = typer.Option(False, "--table", help="Keep the hand above the plane z = 0 the object stands on."),
        out: Path = typer.Option(None, "--out", help="Write grasps.json and one PNG per grasp here."),
        json_out: bool = typer.Option(False, "--json", help='Print {"object", "grasps": [...]} as JSON.'),
    ) -> None:
        """Functional grasps of the floating LEAP hand: max min-weight l* with a finger on the activation point."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.grasp import ALGORITHMS, GraspConfig, synthesize

        if algorithm not in ALGORITHMS:
            fail(f"--algorithm must be one of {', '.join(ALGORITHMS)}, got '{algorithm}'")
        pa, da = _vec3(p_act, "--p-act"), _vec3(d_act, "--d-act")

        def line(i, g):  # progress on stderr, so --json output stays clean
            typer.echo(f"[grasp] {i + 1}/{num} {'ok' if g.feasible else 'infeasible'} {g.seconds:.2f} s "
                       f"({g.attempts} attempts)", err=True)

        try:
            grasps = synthesize(object_id, pa, da, num=num, seed=seed,
                                config=GraspConfig(algorithm=algorithm, table=table), progress=line)
        except ValueError as exc:
            fail(str(exc))
        result = {"object": object_id, "grasps": [g.summary() for g in grasps]}
        if out is not None:
            from dexforge.grasp.render import render_grasps
            from dexforge.utils.io import atomic_write_json

            out.mkdir(parents=True, exist_ok=True)
            pngs = render_grasps(grasps, out, p_act=pa)
            atomic_write_json(out / "grasps.json", {"object": object_id, "seed": seed, "algorithm": algorithm,
                                                    "table": table,
                                                    "grasps": [g.to_dict() for g in grasps],
                                                    "renders": [p.name for p in pngs]})
            result["renders"] = [str(p) for p in pngs]
        if json_out:
            echo_json(result)
            return
        ok = [g for g in grasps if g.feasible]
        typer.echo(f"{object_id}: {len(ok)}/{len(grasps)} feasible")
        for i, g in enumerate(grasps):
            typer.echo(f"  [{i}] {'ok ' if g.feasible else 'no '} finger={g.finger:6s} l*={g.metric:.4f} "
                       f"act={1000 * g.activation_distance:.1f} mm / {g.activation_angle:.1f} deg "
                       f"{g.seconds:.2f} s ({g.attempts} attempts)")


def register(app: typer.Typer) -> None:
    group = typer.Typer(help="CoDex functional manipulation: functional grasps (and the full pipeline).",
                        no_args_is_help=True)
    _add_grasp(group)
    from dexforge.cli._codex_run import add_run_command

    add_run_command(group)
    app.add_typer(group, name="codex")
