"""CoDex pipeline: instruction -> tool + grounding -> goal pose -> functional grasps (table-aware, screened
in the scene: ``codex_select``) -> grasp-move-actuate (primitive alone, then after PPO, then the PPO policy
validated per candidate) on randomized worlds -> the paper's four criteria, metrics and report.

Run directory (``--out``): ``config.yaml``, ``transcript.jsonl``, ``grounding.json``, ``goal.json``,
``grasps.json`` (each reused on a rerun: resumable), ``policy/`` (PPO checkpoint), renders,
``rollout_*.mp4``, ``metrics.json``, ``report.html``.

Evaluation worlds: ``candidates`` grasp candidates x ``trials`` randomized tool placements (shift and yaw),
the same worlds for the initial candidates (primitive alone, zero action), the learned policy and the
validated one; validation worlds and training draws use other seeds.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dexforge.recipes.codex_primitive import FINGER_GROUP, Episode, GMAConfig, GraspMoveActuate
from dexforge.recipes.codex_tasks import GROUNDING_VIEWS, TOOL_NAME, CodexTask, match_task, scene_dict
from dexforge.utils.io import atomic_write_json


@dataclass(frozen=True)
class CodexConfig:
    """Budget and evaluation settings of ``dexforge codex run``."""

    goal: str = "vlm-cem"
    """Goal search: vlm-cem | vlm-cem-directional | pivot-se3 | pivot-translation."""
    candidates: int = 3
    """Grasp candidates synthesized (paper: 3)."""
    trials: int = 5
    """Randomized placements per candidate (paper: 5)."""
    pool: int = 3
    """Grasps synthesized per kept candidate: the optimization sees only hand and tool, so candidates whose
    palm pose the arm cannot reach or whose hand goes into the table are dropped (``grasp_clearance``)."""
    max_ik_error: float = 0.005
    """m: palm pose error of the arm IK above which a candidate is unreachable."""
    max_table_pen: float = 0.002
    """m: robot-table penetration at the grasp above which a candidate is dropped."""
    grasp_table: bool = True
    """Synthesize with the support plane as an obstacle (``GraspConfig.table``): without it most candidates
    for the flashlight, when it lay on its side, put fingers under the table."""
    screen: bool = True
    """Rank the in-scene candidates by one nominal execution of the primitive (``codex_select``)."""
    seed: int = 0
    rl_episodes: int = 512
    """PPO budget in episodes (one episode = one primitive execution); 0 = primitive only."""
    rl_num_envs: int = 32
    """Worlds per PPO rollout."""
    validate: bool = True
    """Early stopping with two checkpoints, per candidate: after PPO, the prior (zero action) and the learned
    policy run on ``trials`` validation placements (their own seed, neither training nor evaluation worlds);
    a candidate keeps the learned residual unless the prior scores higher there (``_validation_score``)."""
    place_xy: float = 0.02
    """Half-range (m) of the tool's randomized shift on the table."""
    place_yaw_deg: float = 10.0
    """Half-range (deg) of the tool's randomized yaw."""
    width: int = 320
    height: int = 240
    video: bool = True


def gma_config(task: CodexTask) -> GMAConfig:
    """The primitive's settings for ``task``: the defaults with the task's overrides
    (``CodexTask.primitive``)."""
    return GMAConfig(**dict(task.primitive))


def _quat_yaw(yaw: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)


def placements(task: CodexTask, cfg: CodexConfig, rng: np.random.Generator, n: int, base_z: float = 0.0):
    """Randomized tool placements: positions [n, 3], quaternions [n, 4]."""
    xy = np.asarray(task.tool_pos) + rng.uniform(-cfg.place_xy, cfg.place_xy, (n, 2))
    yaw = np.radians(task.tool_yaw + rng.uniform(-cfg.place_yaw_deg, cfg.place_yaw_deg, n))
    return np.concatenate([xy, np.full((n, 1), base_z)], -1), _quat_yaw(yaw)


@dataclass
class Setup:
    """Everything decided before execution."""

    task: CodexTask
    built: object
    grounding: dict
    goal: dict
    grasps: list[dict]
    p_eff_obj: np.ndarray
    axis_obj: np.ndarray


def _load(path: Path):
    return json.loads(path.read_text()) if path.is_file() else None


def prepare(client, instruction: str, out: Path, cfg: CodexConfig, renderer_factory, log=print) -> Setup:
    """Task match, grounding, goal search and grasp synthesis (each cached in ``out``)."""
    from dexforge.goals.cem import CEMConfig, search
    from dexforge.goals.grounding import ground
    from dexforge.goals.scoring import GoalContext, ScoreWeights
    from dexforge.render.offscreen import save_png
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict

    task = match_task(client, instruction)
    log(f"[codex] task {task.name}: tool {task.tool}, target {task.target}")
    built = build_scene(parse_scene_dict(scene_dict(task)))
    data = built.make_data()
    r = renderer_factory(built.model)
    try:
        g = _load(out / "grounding.json")
        if g is None:
            gr = ground(client, instruction, built, data, r, TOOL_NAME, list(GROUNDING_VIEWS))
            g = gr.as_dict()
            for key, ans in (("activation", gr.activation), ("effect", gr.effect)):
                img = r.rgb(data, ans.view).copy()
                u, v = ans.uv
                img[max(v - 3, 0) : v + 4, max(u - 3, 0) : u + 4] = (0, 255, 0) if key == "activation" else (255, 0, 0)
                save_png(out / f"point_{key}.png", img)
            atomic_write_json(out / "grounding.json", g)
        log(f"[codex] grounding errors vs annotated sites: {g['errors']}")
        obj, tgt = built.object(TOOL_NAME), built.object("target")
        sid = tgt.site_ids["target"]
        aim = data.site_xpos[sid].copy()
        normal = data.site_xmat[sid].reshape(3, 3)[:, 2]
        rot = data.xmat[obj.body_id].reshape(3, 3)
        axis_obj = rot.T @ data.site_xmat[obj.site_ids["functional_axis"]].reshape(3, 3)[:, 2]
        p_eff = np.asarray(g["p_eff_obj"])
        goal = _load(out / "goal.json")
        weights = dict(task.goal_weights)
        if goal is None or goal.get("method") != cfg.goal or goal.get("weights", {}) != weights:
            ctx = GoalContext(p_eff, axis_obj, aim + task.standoff * normal, aim, obj.info.upright,
                              data.xpos[obj.body_id].copy(), data.xquat[obj.body_id].copy())
            res = search(client, instruction, obj.info.id.split("/")[-1].replace("_", " "), built, r, TOOL_NAME,
                         ctx, cfg.goal, CEMConfig(weights=ScoreWeights(**weights)), seed=cfg.seed)
            for i, sheet in enumerate(res.images):
                save_png(out / f"cem_round{i + 1}.png", sheet)
            goal = res.as_dict()
            if weights:
                goal["weights"] = weights
            atomic_write_json(out / "goal.json", goal)
        log(f"[codex] goal ({cfg.goal}): score {goal['score']:.3f}, effect point "
            f"{100 * goal['geometry']['distance']:.1f} cm from the goal location")
    finally:
        r.close()
    grasps = _load(out / "grasps.json")
    pool = task.pool or cfg.pool
    overrides = dict(task.grasp)
    gcfg = {"table": cfg.grasp_table, **overrides}
    if (grasps is None or len(grasps) < cfg.candidates * pool
            or any(x.get("table", False) != cfg.grasp_table for x in grasps)
            or any(x.get("overrides", {}) != overrides for x in grasps)):
        from dexforge.grasp import GraspConfig
        from dexforge.grasp.functional import synthesize
        from dexforge.recipes.codex_clearance import grasp_clearance

        t0 = time.perf_counter()
        gs = synthesize(task.tool, np.asarray(g["p_act_obj"]), np.asarray(g["d_act_obj"]),
                        num=cfg.candidates * pool, seed=cfg.seed, config=GraspConfig(**gcfg))
        grasps = []
        for x in gs:
            q = np.asarray(x.q)
            err, pen = grasp_clearance(built, TOOL_NAME, q[:3], q[3:7], q[7:])
            grasps.append({"finger": x.finger, "feasible": bool(x.feasible), "metric": float(x.metric),
                           "activation_distance": float(x.activation_distance), "seconds": float(x.seconds),
                           "ik_error": round(err, 4), "table_penetration": round(pen, 4),
                           "in_scene": bool(x.feasible and err <= cfg.max_ik_error and pen <= cfg.max_table_pen),
                           "table": cfg.grasp_table, **({"overrides": overrides} if overrides else {}),
                           "q": q.tolist()})
        atomic_write_json(out / "grasps.json", grasps)
        log(f"[codex] {len(gs)} grasp candidates in {time.perf_counter() - t0:.1f} s "
            f"({sum(x['feasible'] for x in grasps)} feasible, {sum(x['in_scene'] for x in grasps)} reachable "
            "without touching the table)")
    if cfg.screen and any(x["in_scene"] and "screen" not in x for x in grasps):
        from dexforge.recipes.codex_select import screen_candidates

        t0 = time.perf_counter()
        screen_candidates(built, TOOL_NAME, grasps,
                          lambda q, f: _episode(goal, g, p_eff, axis_obj, q, f), gma_config(task))
        atomic_write_json(out / "grasps.json", grasps)
        log(f"[codex] screened {sum('screen' in x for x in grasps)} candidates at the nominal pose in "
            f"{time.perf_counter() - t0:.1f} s: scores {[x['screen']['score'] for x in grasps if 'screen' in x]}")
    from dexforge.recipes.codex_select import rank

    grasps = [grasps[i] for i in rank(grasps)[: cfg.candidates]]
    return Setup(task, built, g, goal, grasps, p_eff, axis_obj)


def _episode(goal: dict, grounding: dict, p_eff_obj, axis_obj, q: np.ndarray, fingers: np.ndarray) -> Episode:
    """Episode inputs for candidates ``q`` [n, 23] with activation fingers ``fingers`` [n] (FINGER_GROUP)."""
    n = len(q)
    return Episode(q[:, :3], q[:, 3:7], q[:, 7:], fingers, np.tile(goal["pos"], (n, 1)),
                   np.tile(goal["quat"], (n, 1)), p_eff_obj, axis_obj, np.asarray(grounding["d_act_obj"]),
                   np.asarray(grounding["p_act_obj"]))


def episode_for(setup: Setup, cand: np.ndarray) -> Episode:
    """Episode inputs for worlds using grasp candidates ``cand`` [n] (indices into ``setup.grasps``)."""
    q = np.asarray([setup.grasps[int(c)]["q"] for c in cand])  # [n, 23]
    fingers = np.asarray([FINGER_GROUP[setup.grasps[int(c)]["finger"]] for c in cand])  # [n]
    return _episode(setup.goal, setup.grounding, setup.p_eff_obj, setup.axis_obj, q, fingers)


def _summary(out, cand: np.ndarray, k: int) -> dict:
    per = []
    for c in range(k):
        m = cand == c
        per.append({"candidate": c, **{key: int(getattr(out, key)[m].sum()) for key in
                                       ("stable", "moved", "actuated", "holistic")}, "trials": int(m.sum())})
    best = max(per, key=lambda p: (p["holistic"], p["actuated"], p["stable"]))
    avg = {key: float(np.mean([p[key] for p in per])) for key in ("stable", "moved", "actuated", "holistic")}
    return {"rates": out.rates(), "per_candidate": per, "average": avg, "oracle": best}


def run_codex(instruction: str, out_dir, *, llm: str | None = None, cfg: CodexConfig | None = None,
              log=print) -> dict:
    """The whole CoDex job; returns the metrics (also in ``metrics.json``)."""
    from dexforge.fm import client_for_run
    from dexforge.render.offscreen import RenderSettings, SceneRenderer, save_png, write_video
    from dexforge.report import RunDir
    from dexforge.sim.batch import BatchSim

    cfg = cfg or CodexConfig()
    t_start = time.perf_counter()
    out = Path(out_dir)
    rd = RunDir(out)
    rd.write_config({"instruction": instruction, "llm": llm or "heuristic", **asdict(cfg)})
    client = client_for_run(out, llm)
    settings = RenderSettings(cfg.width, cfg.height)
    setup = prepare(client, instruction, out, cfg, lambda m: SceneRenderer(m, settings), log)
    t_prep = time.perf_counter() - t_start
    k, n_trials = len(setup.grasps), cfg.trials
    cand = np.repeat(np.arange(k), n_trials)  # [W] world -> candidate
    tpos, tquat = placements(setup.task, cfg, np.random.default_rng(cfg.seed + 1), n_trials)
    tpos, tquat = np.tile(tpos, (k, 1)), np.tile(tquat, (k, 1))
    sim = BatchSim.from_scene(setup.built, len(cand), seed=cfg.seed)
    prim = GraspMoveActuate(sim, TOOL_NAME, gma_config(setup.task))
    renderer = SceneRenderer(sim.model, settings)
    ep = episode_for(setup, cand)

    def evaluate(actions, name: str):
        sim.reset()
        prim.place_tool(tpos, tquat)
        rec = (lambda s: renderer.rgb(s.world_data(0), "task_view")) if cfg.video else None
        res = prim.run(ep, actions, render=rec)
        if cfg.video and res.frames:
            write_video(out / f"rollout_{name}.mp4", res.frames, fps=7)
            save_png(out / f"grasp_{name}.png", res.frames[min(len(res.frames) - 1, 15)])
        return res

    t0 = time.perf_counter()
    initial = evaluate(None, "initial")
    init = _summary(initial, cand, k)
    t_init = time.perf_counter() - t0
    log(f"[codex] initial candidates (primitive alone): {init['rates']} ({t_init:.1f} s)")
    metrics = {"instruction": instruction, "task": setup.task.name, "tool": setup.task.tool,
               "goal_method": cfg.goal, "grounding": setup.grounding["errors"], "goal_score": setup.goal["score"],
               "grasps": [{k_: v for k_, v in g.items() if k_ != "q"} for g in setup.grasps], "initial": init}
    final = initial
    if cfg.rl_episodes > 0:
        from dexforge.recipes.codex_rl import observe

        policy, train_info = _train(setup, cfg, out, log)
        t1 = time.perf_counter()
        act = policy(observe(ep)).detach().cpu().numpy()  # [W, 38]
        learned = evaluate(act, "codex")
        metrics["codex"] = _summary(learned, cand, k)
        log(f"[codex] after PPO ({cfg.rl_episodes} episodes): {metrics['codex']['rates']}")
        final = learned
        if cfg.validate:
            vpos, vquat = placements(setup.task, cfg, np.random.default_rng(cfg.seed + 3), n_trials)
            vpos, vquat = np.tile(vpos, (k, 1)), np.tile(vquat, (k, 1))
            val = {}
            for name, a in (("prior", None), ("ppo", act)):
                sim.reset()
                prim.place_tool(vpos, vquat)
                val[name] = _validation_score(prim.run(ep, a), cand, k)  # [k]
            keep = val["ppo"] >= val["prior"]  # [k] per candidate: learned residual kept
            gated = evaluate(np.where(keep[cand][:, None], act, 0.0), "codex_validated")
            metrics["ppo"] = metrics["codex"]
            metrics["codex"] = _summary(gated, cand, k)
            metrics["validation"] = {"prior": val["prior"].tolist(), "ppo": val["ppo"].tolist(),
                                     "learned_kept": keep.tolist()}
            final = gated
            log(f"[codex] validated per candidate (learned kept {keep.tolist()}): {metrics['codex']['rates']}")
        metrics["rl"] = {**train_info, "eval_seconds": round(time.perf_counter() - t1, 1)}
    renderer.close()
    rates = final.rates()
    metrics.update({**rates, "episodes": int(len(cand)), "policy": "ppo" if cfg.rl_episodes > 0 else "primitive",
                    "seconds": {"prepare": round(t_prep, 1), "initial_eval": round(t_init, 1),
                                "total": round(time.perf_counter() - t_start, 1)},
                    "fm": client.usage_totals})
    rd.update_metrics(**metrics)
    _report(out, metrics)
    return metrics


def _validation_score(out, cand: np.ndarray, k: int) -> np.ndarray:
    """Per candidate [k]: successes over its validation worlds, holistic first (4 holistic + actuated +
    moved + stable, summed over the worlds)."""
    s = 4.0 * out.holistic + out.actuated + out.moved + out.stable  # [W]
    return np.array([s[cand == c].sum() for c in range(k)])


def _train(setup: Setup, cfg: CodexConfig, out: Path, log):
    """PPO on the one-step CoDex task seeded from the grasp candidates; returns (policy, info)."""
    from dexforge.learn.ppo import PPOConfig, load_policy, train
    from dexforge.recipes.codex_rl import CodexTask
    from dexforge.sim.batch import BatchSim

    n = cfg.rl_num_envs
    sim = BatchSim.from_scene(setup.built, n, seed=cfg.seed + 7)
    prim = GraspMoveActuate(sim, TOOL_NAME, gma_config(setup.task))
    k = len(setup.grasps)

    def draw(rng, m):
        cand = rng.integers(0, k, m)
        pos, quat = placements(setup.task, cfg, rng, m)
        return episode_for(setup, cand), pos, quat

    task = CodexTask(prim, draw, seed=cfg.seed + 11)
    ppo = PPOConfig(gamma=0.8, gae_lambda=0.9, n_steps=1, batch_size=n, n_epochs=8, log_std_init=-1.6,
                    learning_rate=3e-4)
    t0 = time.perf_counter()
    res = train(task, ppo, out / "policy", total_env_steps=cfg.rl_episodes, seed=cfg.seed, resume=True,
                progress=True)
    log(f"[codex] PPO: {res.env_steps} episodes in {res.seconds:.1f} s")
    hist = [{"env_steps": h.get("env_steps"), "reward": h.get("reward/total"),
             "success": h.get("rollout/success_rate")} for h in res.history]
    return load_policy(out / "policy"), {"episodes": res.env_steps, "seconds": round(time.perf_counter() - t0, 1),
                                         "history": hist}


def _report(out: Path, m: dict) -> None:
    from dexforge.report.html import Section, write_report

    def imgs(pattern):
        return sorted(str(p) for p in out.glob(pattern))

    rows = [{"policy": "initial (average candidate)", **m["initial"]["average"]},
            {"policy": "initial (oracle best)", **{k: m["initial"]["oracle"][k] for k in
                                                   ("stable", "moved", "actuated", "holistic")}}]
    if "ppo" in m:
        rows.append({"policy": "PPO policy, per candidate mean", **m["ppo"]["average"]})
    if "codex" in m:
        rows.append({"policy": "CoDex (after PPO, validated), per candidate mean", **m["codex"]["average"]})
    secs = [
        Section("Semantic grounding", json.dumps(m["grounding"]), images=imgs("point_*.png")),
        Section("VLM-CEM rounds", f"method {m['goal_method']}, best score {m['goal_score']:.3f}",
                images=imgs("cem_round*.png")),
        Section("Grasp candidates", table=m["grasps"], images=imgs("grasp_*.png")),
        Section("Criteria (successes out of trials per candidate)", table=rows),
        Section("Rollouts (world 0)", videos=imgs("rollout_*.mp4")),
    ]
    write_report(out / "report.html", f"CoDex: {m['instruction']}", secs,
                 {k: m[k] for k in ("stable", "moved", "actuated", "holistic", "episodes", "policy")})


__all__ = ["CodexConfig", "Setup", "gma_config", "episode_for", "placements", "prepare", "run_codex"]
