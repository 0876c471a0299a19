"""``dexforge bench sim [--json]``: batched-simulation throughput (code in ``dexforge.sim.bench``)."""

from __future__ import annotations

import typer

from dexforge.cli._common import echo_json

bench_app = typer.Typer(help="Throughput benchmarks.", no_args_is_help=True)


@bench_app.command("sim")
def sim(
    json_out: bool = typer.Option(False, "--json", help="Print {machine, rows} as JSON on stdout."),
    threads: int = typer.Option(2, help="Threads for dexforge and raw mujoco.rollout."),
    num_envs: str = typer.Option(None, help="Comma-separated world counts (default 1,16,64,256; warp: 1,16,64 "
                                 "on a CPU, 1,64,512,4096,8192 on a GPU)."),
    models: str = typer.Option("adroit_door,franka_leap_cube", help="Comma-separated: adroit_door, franka_leap_cube."),
    reps: int = typer.Option(None, help="Interleaved repetitions, best kept (default 8; warp: 2)."),
    worlds_steps: int = typer.Option(2048, help="Env steps per measurement, summed over worlds."),
    alternatives: bool = typer.Option(False, help="Also compare stepping back-ends at N=64 (physics only)."),
    backend: str = typer.Option("cpu", "--backend", help="cpu (MuJoCo C threads) | warp (MuJoCo Warp)."),
    device: str = typer.Option(None, "--device", help="Warp device (cpu, cuda:0); default: Warp's preferred."),
    warp_steps: int = typer.Option(10, "--warp-steps", min=1, help="Warp: control steps per measurement."),
):
    """Env steps/s of the batched API vs raw mujoco.rollout vs gymnasium-robotics' AdroitHandDoor-v1
    (``--backend warp``: MuJoCo Warp rows naming their device, with the C backend beside them)."""
    from dexforge.errors import ConfigError
    from dexforge.sim.bench import MODELS, BenchConfig, format_table, machine, run
    from dexforge.sim.bench import alternatives as compare_backends

    ms = tuple(m.strip() for m in models.split(",") if m.strip())
    bad = [m for m in ms if m not in MODELS]
    if bad:
        raise ConfigError(f"unknown benchmark model(s) {', '.join(bad)} (choose from {', '.join(MODELS)})", "--models")
    if backend not in ("cpu", "warp"):
        raise ConfigError(f"unknown backend '{backend}' (cpu, warp)", "--backend")
    if num_envs is None:
        gpu = backend == "warp" and (device or "").startswith("cuda")
        num_envs = "1,16,64,256" if backend == "cpu" else ("1,64,512,4096,8192" if gpu else "1,16,64")
    try:
        ns = tuple(int(x) for x in num_envs.split(",") if x.strip())
    except ValueError:
        raise ConfigError("must be comma-separated integers, e.g. 1,16,64", "--num-envs") from None
    log = None if json_out else (lambda row: typer.echo(str(row), err=True))
    if backend == "warp":
        from dexforge.sim.bench import WarpBenchConfig, run_warp

        wcfg = WarpBenchConfig(num_envs=ns, models=ms, device=device, steps=warp_steps, reps=reps or 2,
                               threads=threads)
        rows = run_warp(wcfg, log=log)
    else:
        cfg = BenchConfig(num_envs=ns, threads=threads, models=ms, reps=reps or 8, worlds_steps=worlds_steps)
        rows = run(cfg, log=log)
    alt = [compare_backends(m, 64, threads, reps=reps or 8) for m in ms] if alternatives else None
    if json_out:
        out = {"machine": machine(), "rows": rows}
        if alt is not None:
            out["alternatives"] = alt
        echo_json(out)
    else:
        typer.echo(machine())
        typer.echo(format_table(rows))
        for a in alt or []:
            typer.echo(str(a))


@bench_app.command("ppo")
def ppo(
    json_out: bool = typer.Option(False, "--json", help="Print {machine, rows} as JSON on stdout."),
    quick: bool = typer.Option(False, "--quick", help="Throughput rows, reach and push (lift only in the full bench)."),
    num_envs: str = typer.Option("64,256", help="Comma-separated world counts of the throughput rows."),
    tasks: str = typer.Option("", help="Comma-separated from-scratch tasks (default: reach,push[,lift]); 'none' skips."),
    sb3: bool = typer.Option(True, help="Also measure SB3's PPO on the same tasks and budgets."),
    sim_threads: int = typer.Option(2, help="Simulation threads."),
    work: str = typer.Option("", help="Keep run artifacts (checkpoints, TensorBoard) in this directory."),
    resume: bool = typer.Option(False, "--resume", help="Continue (or just evaluate) the from-scratch runs in --work."),
):
    """PPO env steps/s (rollout + update) beside the simulator's rate; success from scratch vs SB3."""
    from dexforge.errors import ConfigError
    from dexforge.learn.bench import PPOBenchConfig, run
    from dexforge.learn.scratch import load_tasks

    try:
        ns = tuple(int(x) for x in num_envs.split(",") if x.strip())
    except ValueError:
        raise ConfigError("must be comma-separated integers, e.g. 64,256", "--num-envs") from None
    names = tuple(t.strip() for t in tasks.split(",") if t.strip())
    if names == ("none",):
        names = ()
    bad = [t for t in names if t not in load_tasks()]
    if bad:
        raise ConfigError(f"unknown task(s) {', '.join(bad)} (tasks: {', '.join(load_tasks())})", "--tasks")
    cfg = PPOBenchConfig(quick=quick, num_envs=ns, tasks=names if tasks.strip() else None, sb3=sb3,
                         sim_threads=sim_threads, work=work or None, resume=resume)
    out = run(cfg, log=lambda row: typer.echo(str({k: v for k, v in row.items() if k != "curve"}), err=True))
    if json_out:
        echo_json(out)
    else:
        typer.echo(out["machine"])
        for row in out["rows"]:
            typer.echo(str({k: v for k, v in row.items() if k != "curve"}))


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")
