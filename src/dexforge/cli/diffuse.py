"""``dexforge diffuse demos|train|eval``: DexHandDiff planning on Adroit / Shadow-hand tasks."""

from __future__ import annotations

import time
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    sub = typer.Typer(help="Diffusion planning (DexHandDiff): demonstrations, training, evaluation.",
                      no_args_is_help=True)

    @sub.command("demos")
    def demos(env: str = typer.Option("door", help="door|hammer|pen|relocate|block"),
              out: Path = typer.Option(..., help="output directory (demos.npz, metrics.json)"),
              episodes: int = typer.Option(0, help="demonstrator episodes to attempt (0 = the env's default: "
                                                   "door 250, relocate 100, pen 30, block 20, hammer 20)"),
              seed: int = typer.Option(0),
              keep_failures: bool = typer.Option(False, help="keep unsuccessful episodes too"),
              variety: bool = typer.Option(True, help="door: perturbed attempts (grip loss, over-pulling) kept "
                                                      "with their labels; --no-variety: 90° reach-and-hold only"),
              goals: str = typer.Option("full", help="goal set: full | train-half (the half a *-half task trains on)"),
              minari: str = typer.Option("", help="load a local Minari dataset id instead (e.g. D4RL/door/expert-v2)"),
              json_out: bool = typer.Option(False, "--json")):
        """Collect demonstrations for the training-distribution goals (door: scripted 90° opening; relocate:
        scripted grasp-and-carry; pen, block, hammer: sampling MPC over the simulator)."""
        from dexforge.cli._common import echo_json
        from dexforge.diffusion.data import load_minari
        from dexforge.diffusion.demos import DEFAULT_EPISODES, collect_demos
        from dexforge.utils.io import atomic_write_json

        t0 = time.time()
        episodes = episodes or DEFAULT_EPISODES.get(env, 100)
        if minari:
            ds = load_minari(minari, env)
            stats = {"source": ds.source, "episodes": len(ds.lengths)}
        else:
            ds, stats = collect_demos(env, episodes, seed=seed, goal_set=goals, keep_failures=keep_failures,
                                      variety=variety)
        out.mkdir(parents=True, exist_ok=True)
        ds.save(out / "demos.npz")
        stats.update({"env": env, "kept": int(len(ds.lengths)), "wall_s": time.time() - t0})
        atomic_write_json(out / "metrics.json", stats)
        atomic_write_json(out / "config.yaml", {"command": "diffuse demos", "env": env, "episodes": episodes, "seed": seed,
                                                      "goals": goals})
        echo_json(stats) if json_out else typer.echo(f"{stats['kept']} demos -> {out / 'demos.npz'}  {stats}")

    @sub.command("train")
    def train(data: Path = typer.Option(..., help="directory holding demos.npz"),
              out: Path = typer.Option(..., help="run directory"),
              steps: int = typer.Option(6000, help="gradient steps per diffusion model (upper bound)"),
              max_minutes: float = typer.Option(9.0, help="wall-clock cap for the diffusion models together (0: none)"),
              dyn_steps: int = typer.Option(1500, help="gradient steps for dynamics/inverse models"),
              horizon: int = typer.Option(16, help="planning horizon H"),
              dim: int = typer.Option(32, help="U-Net base width"),
              batch: int = typer.Option(64, help="batch size"),
              prediction: str = typer.Option("sample", help="sample (x0) | epsilon"),
              dyn_data: Path = typer.Option(None, help="extra transitions (npz) for the dynamics models only, "
                                                       "e.g. demos/dyn_extra.npz from `diffuse bench door`"),
              methods: str = typer.Option("joint",
                                          help="models to train: joint (ours), state (Diffuser, Decision Diffuser), "
                                               "action (Diffusion Policy); e.g. joint,state,action for the baselines"),
              json_out: bool = typer.Option(False, "--json")):
        """Train the dynamics model and the diffusion models (joint, state-only, action-only)."""
        from dexforge.cli._common import echo_json
        from dexforge.diffusion.data import TrajectoryDataset
        from dexforge.diffusion.train import TrainConfig, train_all
        from dexforge.utils.io import atomic_write_json

        ds = TrajectoryDataset.load(data)
        cfg = TrainConfig(horizon=horizon, steps=steps, dyn_steps=dyn_steps, dim=dim, batch=batch, prediction=prediction,
                          max_seconds=60.0 * max_minutes, methods=tuple(m for m in methods.split(",") if m))
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / "config.yaml", {"command": "diffuse train", "data": str(data), **cfg.__dict__})
        extra = TrajectoryDataset.load(dyn_data) if dyn_data else None
        bundle = train_all(ds, cfg, out=out, log=(lambda m: None) if json_out else typer.echo, dyn_data=extra)
        atomic_write_json(out / "metrics.json", bundle["stats"])
        echo_json(bundle["stats"]) if json_out else typer.echo(f"saved {out / 'model.pt'}")

    @sub.command("eval")
    def evaluate_cmd(run: Path = typer.Argument(..., help="run directory from `diffuse train`"),
                     task: str = typer.Option("door-open-30"),
                     method: str = typer.Option("ours", help="ours|diffuser-inpaint|diffuser-guided|decision-diffuser|diffusion-policy"),
                     seeds: int = typer.Option(5), tries: int = typer.Option(1),
                     scheduler: str = typer.Option("dpmsolver++"), steps: int = typer.Option(8),
                     guidance: str = typer.Option("hand", help="hand|model (model-written through fm + sandbox)"),
                     llm: str = typer.Option("", help="fm backend spec for --guidance model"),
                     max_steps: int = typer.Option(0, help="cap the episode length (0: the task's 200 steps)"),
                     guide_scale: float = typer.Option(0.1, help="guidance step (per-entry RMS, normalized units)"),
                     block_norm: bool = typer.Option(False, help="normalize the guidance step per action/state block"),
                     rollout_steps: int = typer.Option(0, help="ours: score the energy on a k-step dynamics rollout"),
                     json_out: bool = typer.Option(False, "--json")):
        """Receding-horizon evaluation; prints {task, method, success_rate, ghost_l2, control_hz, episodes}."""
        t0 = time.time()
        from dexforge.cli._common import echo_json
        from dexforge.diffusion.envs import get_task
        from dexforge.diffusion.evaluate import evaluate
        from dexforge.diffusion.planner import PlanConfig, Planner
        from dexforge.utils.io import atomic_write_json, atomic_write_text

        spec = get_task(task)
        if max_steps > 0:
            import dataclasses

            spec = dataclasses.replace(spec, episode_steps=max_steps)
        planner = Planner.from_run(run, method, cfg=PlanConfig(scheduler=scheduler, steps=steps, guide_scale=guide_scale,
                                                                 block_norm=block_norm, rollout_steps=rollout_steps))
        if guidance == "model" and method == "ours":
            from dexforge.diffusion.codegen import generate_guidance
            from dexforge.fm import get_client

            client = get_client(llm or None, transcript=run / "transcript.jsonl")
            gen = generate_guidance(client, spec, planner.ad)
            planner.guidance_fn = gen.fn
            atomic_write_text(run / f"guidance_{task}.py", gen.code)
        res = evaluate(planner, spec, seeds=seeds, tries=tries)
        res["guidance"] = guidance
        res["seconds"] = round(time.time() - t0, 2)
        atomic_write_json(run / f"eval_{task}_{method}.json", res)
        if json_out:
            echo_json(res)
        else:
            typer.echo(f"{task} {method}: success {res['success_rate']:.2f}, ghost {res['ghost_l2']}, "
                       f"{res['control_hz']:.1f} Hz over {res['episodes']} episodes")

    @sub.command("bench")
    def bench_cmd(env: str = typer.Argument("door", help="benchmark env (door: the paper's Table 2)"),
                  quick: bool = typer.Option(False, help="ours and Diffuser-guided, 10 seeds x 1 try (<= 25 min)"),
                  out: Path = typer.Option(Path("runs/diffuse_bench_door"), help="run directory (resumable)"),
                  seeds: int = typer.Option(0, help="override the seeds per goal (0: the preset's)"),
                  tries: int = typer.Option(0, help="override the tries per seed (0: the preset's)"),
                  methods: str = typer.Option("", help="override the methods, comma-separated"),
                  episodes: int = typer.Option(0, help="override the demonstrator attempts"),
                  steps: int = typer.Option(0, help="override the gradient steps per diffusion model"),
                  max_minutes: float = typer.Option(-1.0, help="override the training wall-clock cap"),
                  dim: int = typer.Option(0, help="override the U-Net width (joint net: 32: 208 k params, 144: 3.89 M)"),
                  variety: bool = typer.Option(True, help="perturbed demos kept with labels (--no-variety: 90° only)"),
                  max_steps: int = typer.Option(0, help="cap the episode length (0: 200; smoke tests only)"),
                  horizon: int = typer.Option(0, help="override the planning horizon H (0: 16)"),
                  dyn_steps: int = typer.Option(0, help="override the dynamics-model steps (0: 1500)"),
                  dyn_noise: int = typer.Option(-1, help="override the noisy-action attempts for the dynamics "
                                                         "models (-1: the preset's 60)"),
                  json_out: bool = typer.Option(False, "--json")):
        """Demos -> train -> evaluate on the six door goals; prints per method and goal ``success_rate``, per
        method ``unseen_avg`` (every goal but 90°) and ``control_hz``. Rerunning resumes."""
        import dataclasses

        from dexforge.cli._common import echo_json
        from dexforge.diffusion.door_bench import MODEL_OF, PAPER, QUICK, run_door_bench
        from dexforge.errors import ConfigError

        if env != "door":
            raise ConfigError(f"no benchmark for env '{env}'; only 'door' (the paper's Table 2)", path="ENV")
        cfg = QUICK if quick else PAPER
        over = {"seeds": seeds, "tries": tries, "episodes": episodes, "steps": steps, "dim": dim,
                "episode_steps": max_steps, "horizon": horizon, "dyn_steps": dyn_steps}
        cfg = dataclasses.replace(cfg, variety=variety, **{k: v for k, v in over.items() if v > 0})
        if dyn_noise >= 0:
            cfg = dataclasses.replace(cfg, dyn_noise_episodes=dyn_noise)
        if max_minutes >= 0:
            cfg = dataclasses.replace(cfg, max_minutes=max_minutes)
        if methods:
            ms = tuple(m for m in methods.split(",") if m)
            bad = [m for m in ms if m not in MODEL_OF]
            if bad:
                raise ConfigError(f"unknown method(s) {bad}; choose from {', '.join(MODEL_OF)}", path="--methods")
            cfg = dataclasses.replace(cfg, methods=ms)
        log = (lambda m: typer.echo(m, err=True)) if json_out else typer.echo
        rec = run_door_bench(cfg, out, log=log)
        keys = ("success_rate", "success_std", "unseen_avg", "avg", "control_hz", "ghost_l2", "bars", "stages_s",
                "wall_s_this_call", "loadavg_start", "loadavg_end")
        if json_out:
            echo_json({k: rec[k] for k in keys} | {"out": str(out)})
        else:
            for m, row in rec["success_rate"].items():
                typer.echo(f"{m:18s} " + " ".join(f"{t.split('-')[-1]}:{v:.2f}" for t, v in row.items())
                           + f"  unseen_avg {rec['unseen_avg'][m]:.2f}  {rec['control_hz'][m]:.1f} Hz")
            typer.echo(f"bars: {rec['bars']}")

    app.add_typer(sub, name="diffuse")
