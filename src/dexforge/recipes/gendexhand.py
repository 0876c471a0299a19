"""GenDexHand policy generation: per-stage generated reward/success/observation code, motion planning or
PPO per stage, chaining through stored physics states, the four ablation modes (paper Figure 4), evaluation
and trajectory collection.

Modes (:data:`MODES`):

* ``no_subgoal`` -- one RL problem over the whole task (400 control steps), every joint free;
* ``subgoals``   -- one RL problem per stage (200 steps each), every joint free;
* ``freeze_dofs``-- one RL problem per stage with the stage's ``control_joint`` (others frozen);
* ``motion_planning`` (default) -- motion-planning stages use the planner, RL stages as in ``freeze_dofs``.

Stage k starts from the successful end states of stage k-1 (``end_states.npy``); the previous stage's success
definition (sentence and ``evaluate`` code) is part of stage k's prompts; task success is the last stage's.

Task directory layout (under ``TASK_DIR/policy/<mode>/``)::

    config.yaml  metrics.json  transcript.jsonl
    <k>_<stage>/code.json, reward.py, evaluate.py, obs_extra.py   accepted code + attempts
    <k>_<stage>/model.zip, vecnormalize.pkl, training.json, tb/    RL stages
    <k>_<stage>/end_states.npy, stage.json                          successful end states, counts
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.errors import ConfigError, DexforgeError
from dexforge.learn.ppo import PPOConfig, StageEnv
from dexforge.rewards.codegen import StageCode, StagePrompt, generate_stage_code, load_stage_functions
from dexforge.rewards.stage_info import StageFacts, describe_stage
from dexforge.utils.io import atomic_write_json, atomic_write_text

MODES = ("no_subgoal", "subgoals", "freeze_dofs", "motion_planning")
STAGE_STEPS = 200
"""Control steps per subtask (GenDexHand: 200 at 20 Hz)."""
TASK_STEPS = 400
"""Control steps of the whole task without decomposition (GenDexHand: 400)."""
EVAL_RESET_OFFSET = 500_000
"""Reset-seed offset of evaluation episodes (the training start pool uses offset 0: held-out worlds)."""
COLLECT_RESET_OFFSET = 1_000_000
"""Reset-seed offset of collection episodes (each batch continues from the episodes tried so far)."""


class PolicyError(DexforgeError):
    """Training / evaluation of a task cannot proceed (no stages, missing models, empty start pool)."""


@dataclass
class TrainOptions:
    """Options of ``dexforge train`` (and the train step of ``dexforge run``)."""

    mode: str = "motion_planning"
    """One of :data:`MODES`."""
    timesteps: int = 40_000
    """PPO env steps per RL stage (``no_subgoal``: for its single stage, times the number of task stages)."""
    num_envs: int = 32
    """Parallel worlds."""
    seed: int = 0
    llm: str | None = None
    """Model backend spec (``heuristic`` offline default)."""
    max_rounds: int = 3
    """Answers per generated function before giving up (feedback rounds)."""
    pool_episodes: int = 64
    """Rollouts of each trained stage that produce the next stage's start states."""
    resume: bool = False
    """Continue: reuse accepted code, continue PPO models and their step counts."""
    progress: bool = True
    """Progress bar during PPO."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    weights: dict[str, dict[str, float]] = field(default_factory=dict)
    """Per stage name: reward term weights overriding the code's ``WEIGHTS``."""
    prior: bool = True
    """RL stages act as a bounded joint residual on the stage's primitive (:func:`~dexforge.recipes.priors.
    primitive_for`; ``no_subgoal``: the primitives chained on a schedule); zero residual = the primitive."""
    residual_scale: tuple[float, float] = (0.02, 0.15)
    """Residual at action 1 (rad) for (arm joints, other joints)."""
    ee_control: bool = False
    """Without a prior: RL stages that move the arm act in palm-space deltas (``ee_delta``, IK per step)
    instead of joint deltas; hand-only stages always use joint deltas."""
    plan_reuse: bool = True
    """Motion-planning stages shift a stored plan onto a randomized world whose start and goal are close
    (:mod:`dexforge.learn.plan_reuse`, collision-checked) instead of planning every world from scratch."""


@dataclass
class RunStage:
    """A stage as a mode runs it."""

    name: str
    instruction: str
    method: str
    control_mode: str
    episode_steps: int
    success_text: str
    target: dict[str, Any] | None
    facts: StageFacts
    substages: list[RunStage] | None = None
    """``no_subgoal``: the task's stages (their targets build the whole-task primitive schedule)."""
    pregrasp: bool = True
    """An approach stage followed by a grasp: its goal is the grasp pose. An approach with nothing to grasp
    next (e.g. "reach above the apple") goes to its own target pose."""


def _pregrasp_flags(facts: list[StageFacts]) -> list[bool]:
    return [k + 1 < len(facts) and facts[k + 1].action == "grasp" for k in range(len(facts))]


def mode_stages(cfg, mode: str, sim) -> list[RunStage]:
    """The stages ``mode`` runs for the task ``cfg`` (SceneConfig with ``stages``)."""
    if mode not in MODES:
        raise ConfigError(f"unknown mode '{mode}' (modes: {', '.join(MODES)})", "mode")
    if not cfg.stages:
        raise PolicyError("the task has no stages; generate it with `dexforge generate` (decomposition)")
    facts = [describe_stage(st, cfg, sim=sim) for st in cfg.stages]
    if mode == "no_subgoal":
        last = cfg.stages[-1]
        whole = StageFacts(**{**facts[-1].to_dict(), "actions": [f.to_dict() for f in facts], "has_target": False})
        subs = [RunStage(st.name or st.instruction, st.instruction, "RL", "both", STAGE_STEPS, str(st.success or ""),
                         st.target, f, pregrasp=pg)
                for st, f, pg in zip(cfg.stages, facts, _pregrasp_flags(facts), strict=True)]
        return [RunStage("task", cfg.instruction or "; ".join(s.instruction for s in cfg.stages), "RL", "both",
                         TASK_STEPS, str(last.success or ""), None, whole, subs)]
    out = []
    for st, f, pg in zip(cfg.stages, facts, _pregrasp_flags(facts), strict=True):
        method = st.method if mode == "motion_planning" else "RL"
        control = "both" if mode == "subgoals" else st.control_joint
        if method == "RL" and mode != "motion_planning" and st.method == "motion_planning":
            control = "both" if mode == "subgoals" else st.control_joint
        out.append(RunStage(st.name or st.instruction, st.instruction, method, control, STAGE_STEPS,
                            str(st.success or ""), st.target, f, pregrasp=pg))
    return out


def _action_type(rs: RunStage, opts: TrainOptions, sim) -> str:
    from dexforge.sim.control import free_joints

    arm = set(sim.layout.groups.get("arm", np.zeros(0)).tolist())
    moves_arm = bool(arm & set(free_joints(sim.layout, rs.control_mode).tolist()))
    return "ee_delta" if (opts.ee_control and not opts.prior and moves_arm and rs.method == "RL") else "delta"


def _targets_for_pool(sim, rs: RunStage, pool: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Target palm pose [M, 3], [M, 4] for each start state (:func:`~dexforge.recipes.priors.stage_goal`:
    the grasp pose for approach stages; it moves with the objects)."""
    if not rs.target:
        return None
    from dexforge.recipes.priors import stage_goal

    m, n = len(pool), sim.num_envs
    pos, quat = np.zeros((m, 3)), np.zeros((m, 4))
    saved = sim.get_state()
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    for s in range(0, m, n):
        rows = np.arange(s, min(s + n, m))
        sim.set_state(pool[rows], np.arange(len(rows)))
        for j, r in enumerate(rows):
            key = np.round(np.concatenate([sim.robot_qpos[j]] + [sim.object_pos(o)[j] for o in sim.object_names]),
                           3).tobytes()
            if key not in cache:
                cache[key] = stage_goal(sim, j, rs)
            pos[r], quat[r] = cache[key]
    sim.set_state(saved)
    return pos, quat


class TaskRunner:
    """Runs one task directory in one mode: code generation, training, chaining, evaluation, collection."""

    def __init__(self, task_dir: str | Path, opts: TrainOptions | None = None, *, client=None):
        from dexforge.scene.io import load_scene
        from dexforge.sim import BatchSim

        self.task_dir = Path(task_dir)
        if not (self.task_dir / "task.yaml").is_file():
            raise PolicyError(f"{self.task_dir} has no task.yaml (expected a task directory from `dexforge generate`)")
        self.opts = opts or TrainOptions()
        self.cfg = load_scene(self.task_dir / "task.yaml")
        self.out = self.task_dir / "policy" / self.opts.mode
        self.out.mkdir(parents=True, exist_ok=True)
        self.sim = BatchSim.from_scene(self.cfg, self.opts.num_envs, seed=self.opts.seed)
        self.stages = mode_stages(self.cfg, self.opts.mode, self.sim)
        self._client = client
        self.init_state = self.sim.get_state()[:1].copy()  # [1, S] (scene reset; randomised per world on reset)
        lay = self.sim.layout
        # [J] nominal initial joint targets (the open hand of `release`), without world 0's reset jitter
        self.init_q = np.clip(lay.init_qpos[lay.qpos_adr], lay.joint_range[:, 0], lay.joint_range[:, 1])
        self.plan_libraries: dict[int, dict[str, Any]] = {}
        """Per MP stage: its segments' :class:`~dexforge.learn.plan_reuse.PlanLibrary` (kept across calls)."""

    @property
    def client(self):
        if self._client is None:
            from dexforge.fm import client_for_run

            self._client = client_for_run(self.out, self.opts.llm)
        return self._client

    def stage_dir(self, k: int) -> Path:
        return self.out / f"{k:02d}_{self.stages[k].name}"

    # -------------------------------------------------------------------------------------- stage env
    def stage_env(self, k: int, pool: np.ndarray | None, fns=None) -> StageEnv:
        rs = self.stages[k]
        self.sim.set_control_mode(rs.control_mode, action_type=_action_type(rs, self.opts, self.sim))
        if fns is None:
            fns = load_stage_functions(self.load_code(k), self.opts.weights.get(rs.name))
        if pool is None and rs.target:  # a first stage with a target: a pool of randomized resets (each with
            # its own target pose), so PPO sees as many worlds as the training pool has
            pool = self._reset_pool(max(self.opts.pool_episodes, self.sim.num_envs))
        targets = _targets_for_pool(self.sim, rs, pool) if (pool is not None and rs.target) else None
        prior = self.primitive_for(k) if (rs.method == "RL" and self.opts.prior) else None
        return StageEnv(self.sim, fns, control_mode=rs.control_mode, episode_steps=rs.episode_steps,
                        start_states=pool, targets=targets, seed=self.opts.seed + k, prior=prior,
                        residual_scale=tuple(self.opts.residual_scale))

    def primitive_for(self, k: int):
        """The primitive prior of stage ``k`` (every mode; ``no_subgoal``: the stage primitives on a schedule)."""
        from dexforge.recipes.priors import primitive_for

        return primitive_for(self.sim, self.stages[k], self.init_q)

    def plan_for(self, k: int):
        """Plan segments of motion-planning stage ``k`` (stand-off, then final approach / lift, then carry)."""
        from dexforge.recipes.priors import plan_segments

        return plan_segments(self.stages[k])

    def plan_library(self, k: int) -> dict[str, Any] | None:
        """The plan libraries of MP stage ``k`` (None with ``plan_reuse`` off)."""
        if not self.opts.plan_reuse:
            return None
        return self.plan_libraries.setdefault(k, {})

    def plan_stats(self) -> dict[str, dict[str, float]]:
        """Per MP stage segment: fresh plans, reused (shifted) plans, rejected shifts, seconds."""
        return {f"{self.stages[k].name}/{seg}": lib.stats() for k, libs in self.plan_libraries.items()
                for seg, lib in libs.items()}

    def start_pool(self, k: int) -> np.ndarray | None:
        """Start states of stage k: None (scene reset) for the first, else stage k-1's successful end states."""
        if k == 0:
            return None
        p = self.stage_dir(k - 1) / "end_states.npy"
        if not p.is_file():
            raise PolicyError(f"stage {k - 1} ({self.stages[k - 1].name}) has no end states; train it first")
        pool = np.load(p)
        if len(pool) == 0:
            raise PolicyError(f"stage {k - 1} ({self.stages[k - 1].name}) never succeeded; stage {k} has no start states")
        return pool

    # ---------------------------------------------------------------------------------------- codegen
    def previous_success(self, k: int) -> str:
        if k == 0:
            return "none (first stage)"
        prev = self.stages[k - 1]
        kind = "motion_planning YAML" if prev.method == "motion_planning" else "evaluate.py"
        code = ""
        p = self.stage_dir(k - 1) / "evaluate.py"
        if p.is_file():
            code = "\nIts evaluate code:\n```python\n" + p.read_text() + "\n```"
        tgt = f"\nTarget: {json.dumps(prev.target)}" if prev.target else ""
        return f"(source type: {kind}) stage '{prev.name}': {prev.success_text}{tgt}{code}"

    def load_code(self, k: int) -> StageCode:
        p = self.stage_dir(k) / "code.json"
        if not p.is_file():
            raise PolicyError(f"stage {k} has no generated code yet ({p}); run `dexforge train`")
        return StageCode(**json.loads(p.read_text()))

    def generate_code(self, k: int, pool: np.ndarray | None) -> StageCode:
        from dexforge.scene.io import dump_scene

        sdir = self.stage_dir(k)
        if self.opts.resume and (sdir / "code.json").is_file():
            return self.load_code(k)
        rs = self.stages[k]
        prompt = StagePrompt(rs.name, rs.instruction, self.cfg.instruction or rs.instruction, rs.control_mode,
                             dump_scene(self.cfg), rs.success_text, self.previous_success(k), rs.facts)
        from dexforge.rewards.templates import render_obs, render_reward, render_success

        boot = StageCode(render_reward(rs.facts), render_success(rs.facts), render_obs(rs.facts))
        env = self.stage_env(k, pool, fns=load_stage_functions(boot))  # real start states for validation
        code = generate_stage_code(self.client, prompt, self.sim, env.view, max_rounds=self.opts.max_rounds)
        sdir.mkdir(parents=True, exist_ok=True)
        atomic_write_json(sdir / "code.json", code.to_dict())
        for name, src in (("reward.py", code.reward), ("evaluate.py", code.success), ("obs_extra.py", code.obs)):
            atomic_write_text(sdir / name, src)
        return code

    # ------------------------------------------------------------------------------------------ train
    def train(self) -> dict[str, Any]:
        """Every stage in order: code, MP execution or PPO, then the successful end states for the next."""
        from dexforge.learn.eval import rollout_stage
        from dexforge.learn.train import StagePolicy, train_stage

        t0 = time.perf_counter()
        rows, total_steps = [], 0
        steps_per_stage = self.opts.timesteps * (len(self.cfg.stages) if self.opts.mode == "no_subgoal" else 1)
        for k, rs in enumerate(self.stages):
            sdir = self.stage_dir(k)
            pool = self.start_pool(k)
            code = self.generate_code(k, pool)
            fns = load_stage_functions(code, self.opts.weights.get(rs.name))
            env = self.stage_env(k, pool, fns)
            row: dict[str, Any] = {"stage": rs.name, "method": rs.method, "control_mode": rs.control_mode,
                                   "action_type": self.sim.control.action_type}
            train_steps = 0
            if rs.method == "RL":
                res = train_stage(env, sdir, timesteps=steps_per_stage, cfg=self.opts.ppo, resume=self.opts.resume,
                                  seed=self.opts.seed + k, progress=self.opts.progress,
                                  checkpoint_every=max(steps_per_stage // 4, 1))
                train_steps = res.new_timesteps
                row.update(timesteps=res.timesteps, train_seconds=round(res.seconds, 1))
            m = max(self.opts.pool_episodes, 1)
            pool_in = self._reset_pool(m) if pool is None else pool[np.arange(m) % len(pool)]
            env = self.stage_env(k, pool_in, fns)
            if rs.method == "RL":
                ro = rollout_stage(env, pool_in, policy=StagePolicy(sdir))
            else:
                ro = rollout_stage(env, pool_in, plan_target=self.plan_for(k), plan_library=self.plan_library(k))
                row["plan_failures"] = ro.plan_failures[:3]
            ends = ro.end_states[ro.success]
            sdir.mkdir(parents=True, exist_ok=True)
            np.save(sdir / "end_states.npy", ends)
            total_steps += train_steps + ro.env_steps
            row.update(pool_success_rate=round(ro.success_rate, 4), pool_successes=int(ro.success.sum()),
                       env_steps=train_steps + ro.env_steps)
            atomic_write_json(sdir / "stage.json", row)
            rows.append(row)
            if len(ends) == 0:
                row["chain_broken"] = True
                break
        metrics = {"mode": self.opts.mode, "stages": rows, "train_env_steps": total_steps,
                   "train_seconds": round(time.perf_counter() - t0, 1),
                   "completed_stages": sum(1 for r in rows if r["pool_successes"] > 0), "num_stages": len(self.stages)}
        self._update_metrics(train=metrics)
        return metrics

    # ------------------------------------------------------------------------------------------- eval
    def chain(self, episodes: int, *, record: bool = False, zero_residual: bool = False,
              reset_offset: int = 0) -> dict[str, Any]:
        """Run the whole chain from ``episodes`` scene resets; per-stage and task success.

        ``zero_residual``: RL stages act with action 0 (with the default prior: the primitive alone) instead of
        their trained policy. ``reset_offset``: first reset seed offset (distinct worlds per collection batch).
        """
        from dexforge.learn.eval import rollout_stage, zero_policy
        from dexforge.learn.train import StagePolicy

        pool = self._reset_pool(episodes, offset=reset_offset)
        alive = np.arange(episodes)  # episode id of each pool row
        per_stage, env_steps = [], 0
        trajs: dict[int, list[dict[str, np.ndarray]]] = {i: [] for i in range(episodes)}
        for k, rs in enumerate(self.stages):
            if len(pool) == 0:
                per_stage.append({"stage": rs.name, "entered": 0, "succeeded": 0, "success_rate": 0.0})
                continue
            env = self.stage_env(k, pool)
            if rs.method == "RL":
                if zero_residual:
                    pol = zero_policy(env.action_dim)
                elif not (self.stage_dir(k) / "model.zip").is_file():
                    raise PolicyError(f"stage {k} ({rs.name}) has no trained model; run `dexforge train` first")
                else:
                    pol = StagePolicy(self.stage_dir(k))
                ro = rollout_stage(env, pool, policy=pol, record=record)
            else:
                ro = rollout_stage(env, pool, plan_target=self.plan_for(k), record=record,
                                   plan_library=self.plan_library(k))
            env_steps += ro.env_steps
            per_stage.append({"stage": rs.name, "method": rs.method, "entered": int(len(pool)),
                              "succeeded": int(ro.success.sum()), "success_rate": round(ro.success_rate, 4)})
            if record and ro.traj is not None:
                for r, ep in enumerate(alive):
                    trajs[int(ep)].append(ro.traj[r])
            pool, alive = ro.end_states[ro.success], alive[ro.success]
        out = {"episodes": int(episodes), "success_rate": round(len(alive) / max(episodes, 1), 4),
               "per_stage": per_stage, "env_steps": int(env_steps)}
        if record:
            out["_trajs"] = {int(e): trajs[int(e)] for e in alive}
        return out

    def _reset_pool(self, m: int, offset: int = 0) -> np.ndarray:
        """``m`` scene-reset states (randomization applied per world; ``offset`` shifts the reset seeds)."""
        n = self.sim.num_envs
        out = []
        for s in range(0, m, n):
            self.sim.reset(seed=self.opts.seed + 1000 + offset + s)
            out.append(self.sim.get_state())
        return np.concatenate(out)[:m]

    def evaluate(self, episodes: int = 64) -> dict[str, Any]:
        """The chain from ``episodes`` held-out resets (reset seeds apart from the training pool's)."""
        res = self.chain(episodes, reset_offset=EVAL_RESET_OFFSET)
        self._update_metrics(eval=res)
        return res

    def collect(self, n_success: int, dataset_id: str, *, max_episodes: int | None = None,
                batch: int | None = None, progress: bool = False,
                max_seconds: float | None = None) -> dict[str, Any]:
        """Chain rollouts until ``n_success`` successful whole-task episodes; export them as a Minari dataset.

        ``batch``: episodes per chain call (default: the sim's worlds); every call starts from fresh resets.
        ``max_seconds``: stop starting new batches after this wall time (``complete`` False if N is not met).
        """
        import gymnasium as gym

        from dexforge.learn.datasets import EpisodeRecord, export_minari

        t0 = time.perf_counter()
        episodes: list[EpisodeRecord] = []
        env_steps, tried = 0, 0
        limit = max_episodes or max(4 * n_success, self.sim.num_envs)
        batch = max(int(batch or self.sim.num_envs), 1)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=n_success, desc="collect", unit="ep")
        while len(episodes) < n_success and tried < limit:
            if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
                break
            res = self.chain(min(batch, limit - tried), record=True, reset_offset=COLLECT_RESET_OFFSET + tried)
            env_steps += res["env_steps"]
            tried += res["episodes"]
            before = len(episodes)
            for parts in res["_trajs"].values():
                episodes.append(_join(parts, len(episodes)))
                if len(episodes) >= n_success:
                    break
            if bar is not None:
                bar.update(len(episodes) - before)
                bar.set_postfix(tried=tried, env_steps=env_steps)
        if bar is not None:
            bar.close()
        t_roll = time.perf_counter() - t0
        if not episodes:
            raise PolicyError(f"no successful episode in {tried} chained rollouts; train longer before collecting")
        d_obs = episodes[0].observations.shape[1]
        d_act = episodes[0].actions.shape[1]
        lim = self.sim.robot_joint_limits
        ds = export_minari(
            dataset_id, episodes,
            observation_space=gym.spaces.Box(-np.inf, np.inf, (d_obs,), np.float32),
            action_space=gym.spaces.Box(lim[:, 0].astype(np.float32), lim[:, 1].astype(np.float32), (d_act,), np.float32),
            task=self.cfg.instruction, env_steps=env_steps,
            extra_metadata={"mode": self.opts.mode, "action": "joint position targets [J]", "episodes_tried": tried},
        )
        out = {"dataset_id": dataset_id, "episodes": len(episodes), "complete": len(episodes) >= n_success,
               "env_steps": int(env_steps), "episodes_tried": int(tried), "total_episodes": int(ds.total_episodes),
               "rollout_seconds": round(t_roll, 1), "seconds": round(time.perf_counter() - t0, 1),
               "plans": self.plan_stats()}
        self._update_metrics(collect=out)
        return out

    def _update_metrics(self, **kw) -> None:
        from dexforge.report import RunDir

        rd = RunDir(self.out)
        rd.write_config({"task_dir": str(self.task_dir), **_plain(asdict(self.opts))})
        rd.update_metrics(**kw)


def _join(parts: list[dict[str, np.ndarray]], idx: int):
    """Concatenate per-stage trajectories of one episode into an EpisodeRecord (Minari layout)."""
    from dexforge.learn.datasets import EpisodeRecord

    obs = [parts[0]["obs"]] + [p["obs"][1:] for p in parts[1:]]
    st = [parts[0]["states"]] + [p["states"][1:] for p in parts[1:]]
    acts = np.concatenate([p["targets"] for p in parts if len(p["targets"])])
    rew = np.concatenate([p["rewards"] for p in parts])
    t = len(acts)
    term = np.zeros(t, dtype=bool)
    term[-1] = True
    success = np.zeros(t + 1, dtype=bool)
    success[-1] = True
    return EpisodeRecord(observations=np.concatenate(obs).astype(np.float32), actions=acts.astype(np.float32),
                         rewards=rew, terminations=term, truncations=np.zeros(t, dtype=bool),
                         infos={"state": np.concatenate(st), "success": success}, env_id=idx, seed=None)


def _plain(v):
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


# ---------------------------------------------------------------------------------------- dexforge run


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


def run_instruction(opts: RunOptions) -> dict[str, Any]:
    """The main job: one task from ``instruction`` through to a policy, its evaluation and a dataset."""
    from dexforge.report import RunDir
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

    out = Path(opts.out)
    rd = RunDir(out)
    rd.write_config({"command": "run", **_plain({k: str(v) if isinstance(v, Path) else v for k, v in asdict(opts).items()})})
    t0 = time.perf_counter()
    gen_dir = out / "tasks"
    summary = generate_tasks(GenerateOptions(out=gen_dir, instruction=opts.instruction, llm=opts.llm, seed=opts.seed,
                                             resume=opts.resume))
    ok = [t for t in summary.tasks if t.error is None]
    if not ok:
        raise PolicyError(f"task generation failed: {summary.tasks[0].error if summary.tasks else 'no task'}")
    task_dir = gen_dir / ok[0].task_dir
    t_gen = time.perf_counter() - t0
    runner = TaskRunner(task_dir, TrainOptions(mode=opts.mode, timesteps=opts.timesteps, num_envs=opts.num_envs,
                                               llm=opts.llm, resume=opts.resume, progress=opts.progress,
                                               seed=opts.seed))
    train = runner.train()
    t_train = time.perf_counter() - t0 - t_gen
    ev = runner.evaluate(opts.episodes)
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
        res["collect"] = runner.collect(opts.collect, ds_id, progress=opts.progress)
    res["seconds"] = round(time.perf_counter() - t0, 1)
    try:
        res["artifacts"] = write_run_report(out, runner, res)
    except Exception as exc:  # noqa: BLE001 - a missing GL context must not lose the results
        res["report_error"] = f"{type(exc).__name__}: {exc}"
    rd.update_metrics(**{k: v for k, v in res.items() if k != "artifacts"})
    return res


def _curve_png(path: Path, series: dict[str, list[float]], title: str) -> Path:
    """Training curves per logged reward term and the success rate (matplotlib, Agg backend)."""
    from dexforge.errors import require

    matplotlib = require("matplotlib", "rl")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    rewards = {k: v for k, v in series.items() if k.startswith("reward/") and len(v) > 0}
    success = series.get("rollout/success_rate", [])
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), dpi=100)
    for key, ys in rewards.items():
        axes[0].plot(np.arange(1, len(ys) + 1), ys, label=key.removeprefix("reward/"), lw=1.4)
    axes[0].set_title(f"{title}: reward terms (mean per step)", fontsize=9)
    axes[0].set_xlabel("PPO update")
    if rewards:
        axes[0].legend(fontsize=7, loc="best")
    axes[1].plot(np.arange(1, len(success) + 1), success, color="tab:green", lw=1.6)
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_title("success rate (training rollouts)", fontsize=9)
    axes[1].set_xlabel("PPO update")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    import os

    os.replace(tmp, path)
    return path


def write_run_report(out: Path, runner: TaskRunner, res: dict[str, Any]) -> dict[str, Any]:
    """Curves (PNG), one rollout video (MP4) and ``report.html`` in ``out``."""
    import mujoco

    from dexforge.render import RenderSettings, SceneRenderer, write_video
    from dexforge.report.html import Section, write_report

    art = out / "artifacts"
    art.mkdir(parents=True, exist_ok=True)
    images, videos = [], []
    for k, rs in enumerate(runner.stages):
        tj = runner.stage_dir(k) / "training.json"
        if tj.is_file():
            hist = json.loads(tj.read_text())["history"]
            keys = sorted({key for h in hist for key in h if key.startswith("reward/") or key == "rollout/success_rate"})
            series = {key: [h.get(key, np.nan) for h in hist] for key in keys}
            series = {key: [v for v in vals if np.isfinite(v)] for key, vals in series.items()}
            images.append(_curve_png(art / f"curve_{k:02d}_{rs.name}.png", series, rs.name))
    chain = runner.chain(min(runner.sim.num_envs, 8), record=True)
    eps = list(chain["_trajs"].values())
    if eps:
        states = np.concatenate([eps[0][0]["states"]] + [p["states"][1:] for p in eps[0][1:]])
    else:  # no success: show the first stage's attempt from a reset
        states = runner._reset_pool(1)
    model = runner.sim.model
    data = mujoco.MjData(model)
    cams = [c.name for c in runner.cfg.camera_configs()]
    frames = []
    with SceneRenderer(model, RenderSettings(width=320, height=240)) as r:
        for s in states[:: max(1, len(states) // 150)]:
            mujoco.mj_setState(model, data, s, mujoco.mjtState.mjSTATE_INTEGRATION)
            mujoco.mj_forward(model, data)
            # every camera side by side: one view is usually occluded by the arm
            frames.append(np.concatenate([r.rgb(data, cam) for cam in cams], axis=1))
    videos.append(write_video(art / "rollout.mp4", frames, fps=20))
    ev = res["eval"]
    sections = [
        Section("Evaluation", text=f"success rate {ev['success_rate']:.3f} over {ev['episodes']} chained episodes",
                table=ev["per_stage"]),
        Section("Training", table=[{k: v for k, v in r.items() if k != "plan_failures"} for r in res["train"]["stages"]],
                images=images),
        Section("Rollout" + (" (successful)" if eps else " (no successful episode; first attempt)"), videos=videos),
        Section("Generated code", links=[p for k in range(len(runner.stages))
                                         for p in sorted(runner.stage_dir(k).glob("*.py"))]),
    ]
    if "collect" in res:
        sections.append(Section("Dataset", table=[res["collect"]]))
    rep = write_report(out / "report.html", f"dexforge run: {runner.cfg.instruction}", sections,
                       summary={"mode": runner.opts.mode, "success_rate": ev["success_rate"],
                                "seconds": res.get("seconds", 0.0)})
    return {"report": str(rep), "video": str(videos[0]), "curves": [str(p) for p in images]}
