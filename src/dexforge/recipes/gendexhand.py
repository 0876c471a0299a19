"""GenDexHand policy generation: the task runner (each stage's environment, prior and generated code; the
options and the stages a mode runs are in :mod:`.gendexhand_stages`). The other parts live beside it: stage
running (:mod:`.gendexhand_train`), chaining and evaluation (:mod:`.gendexhand_chain`), collection (:mod:`.gendexhand_collect`), the report
(:mod:`.gendexhand_report`) and ``dexforge run`` (:mod:`.gendexhand_run`). Atomic actions (reward code,
priors, plan segments, control modes) come from the registry (:mod:`dexforge.actions`).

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
    <k>_<stage>/model.zip, training.json, tb/    RL stages (model.zip: a torch checkpoint)
    <k>_<stage>/end_states.npy, stage.json                          successful end states, counts
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.actions.stage import check_prior
from dexforge.learn.stage_env import StageEnv
from dexforge.recipes.gendexhand_stages import (  # noqa: F401 - re-exported: callers import them from here
    COLLECT_RESET_OFFSET,
    EVAL_RESET_OFFSET,
    MODES,
    STAGE_STEPS,
    TASK_STEPS,
    PolicyError,
    RunStage,
    StageFailedError,
    TrainOptions,
    mode_stages,
)
from dexforge.rewards.codegen import StageCode, StagePrompt, generate_stage_code, load_stage_functions
from dexforge.utils.io import atomic_write_json, atomic_write_text


def _action_type(rs: RunStage, opts: TrainOptions, sim) -> str:
    """``delta`` (joint residuals; every stage with a prior) or ``ee_delta`` (palm-space deltas) for an RL stage
    without a prior that moves the arm, when ``opts.ee_control`` or the action's ``ActionConfig.action_type``
    asks for it."""
    from dexforge.actions import get_action
    from dexforge.sim.control import free_joints

    arm = set(sim.layout.groups.get("arm", np.zeros(0)).tolist())
    moves_arm = bool(arm & set(free_joints(sim.layout, rs.control_mode).tolist()))
    wants = opts.ee_control or (not rs.facts.actions and get_action(rs.facts.action).default_config().action_type
                                == "ee_delta")
    return "ee_delta" if (wants and opts.prior == "none" and moves_arm and rs.method == "RL") else "delta"


def _targets_for_pool(sim, rs: RunStage, pool: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Target palm pose [M, 3], [M, 4] for each start state (:func:`~dexforge.actions.goals.stage_goal`:
    the grasp pose for approach stages; it moves with the objects)."""
    if not rs.target:
        return None
    from dexforge.actions.goals import stage_goal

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
        from dataclasses import replace

        from dexforge.scene.io import load_scene
        from dexforge.sim import BatchSim

        self.task_dir = Path(task_dir)
        if not (self.task_dir / "task.yaml").is_file():
            raise PolicyError(f"{self.task_dir} has no task.yaml (expected a task directory from `dexforge generate`)")
        self.opts = opts or TrainOptions()
        self.opts = replace(self.opts, prior=check_prior(self.opts.prior))
        self.cfg = load_scene(self.task_dir / "task.yaml")
        self.out = self.task_dir / "policy" / self.opts.mode
        self.out.mkdir(parents=True, exist_ok=True)
        self.sim = BatchSim.from_scene(self.cfg, self.opts.num_envs, seed=self.opts.seed)
        self.stages = mode_stages(self.cfg, self.opts.mode, self.sim, prior=self.opts.prior,
                                  stage_steps=self.opts.stage_steps)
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
        prior = self.primitive_for(k) if (rs.method == "RL" and self.opts.prior != "none") else None
        return StageEnv(self.sim, fns, control_mode=rs.control_mode, episode_steps=rs.episode_steps,
                        start_states=pool, targets=targets, seed=self.opts.seed + k, prior=prior,
                        residual_scale=self.residual_scale(k))

    def residual_scale(self, k: int) -> tuple[float, float]:
        """(arm, other joints) residual at action 1 of stage ``k``: the option, else the action's default."""
        if self.opts.residual_scale is not None:
            return tuple(self.opts.residual_scale)
        from dexforge.actions.stage import residual_scale

        return residual_scale(self.stages[k].facts.action)

    def primitive_for(self, k: int):
        """The primitive prior of stage ``k`` (every mode; ``no_subgoal``: the stage primitives on a schedule)."""
        from dexforge.actions.stage import primitive_for

        prior = self.opts.prior if self.opts.prior != "none" else "tuned"
        return primitive_for(self.sim, self.stages[k], self.init_q, prior=prior)

    def plan_for(self, k: int):
        """Plan segments of motion-planning stage ``k`` (its action module's segments)."""
        from dexforge.actions.stage import plan_segments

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
        from dexforge.actions.codegen import render_obs, render_reward, render_success

        boot = StageCode(render_reward(rs.facts), render_success(rs.facts), render_obs(rs.facts))
        env = self.stage_env(k, pool, fns=load_stage_functions(boot))  # real start states for validation
        code = generate_stage_code(self.client, prompt, self.sim, env.view, max_rounds=self.opts.max_rounds,
                                   trial=self.opts.trial_run)
        sdir.mkdir(parents=True, exist_ok=True)
        atomic_write_json(sdir / "code.json", code.to_dict())
        for name, src in (("reward.py", code.reward), ("evaluate.py", code.success), ("obs_extra.py", code.obs)):
            atomic_write_text(sdir / name, src)
        return code

    # ------------------------------------------------------------------------------- train / chain / collect
    def log(self, msg: str) -> None:
        """One progress line on stderr (flushed), when ``opts.log``."""
        if self.opts.log:
            import sys

            print(f"[dexforge {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    def train(self) -> dict[str, Any]:
        """Every stage in order (:func:`~dexforge.recipes.gendexhand_train.train_stages`)."""
        from dexforge.recipes.gendexhand_train import train_stages

        return train_stages(self)

    def chain(self, episodes: int, *, record: bool = False, zero_residual: bool = False,
              reset_offset: int = 0) -> dict[str, Any]:
        """The whole chain from ``episodes`` scene resets (:func:`~dexforge.recipes.gendexhand_chain.chain`)."""
        from dexforge.recipes.gendexhand_chain import chain

        return chain(self, episodes, record=record, zero_residual=zero_residual, reset_offset=reset_offset)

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

    def collect(self, n_success: int, dataset_id: str, **kw) -> dict[str, Any]:
        """Successful whole-task episodes as a Minari dataset (:func:`~dexforge.recipes.gendexhand_collect.collect`)."""
        from dexforge.recipes.gendexhand_collect import collect

        out = collect(self, n_success, dataset_id, **kw)
        self._update_metrics(collect=out)
        return out

    def _update_metrics(self, **kw) -> None:
        from dexforge.report import RunDir

        rd = RunDir(self.out)
        rd.write_config({"task_dir": str(self.task_dir), **_plain(asdict(self.opts))})
        rd.update_metrics(**kw)


def _plain(v):
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def __getattr__(name: str):
    """``RunOptions``, ``run_instruction`` and ``write_run_report`` moved to their own modules; importing them
    from here keeps working (lazily: those modules import this one)."""
    if name in ("RunOptions", "run_instruction"):
        from dexforge.recipes import gendexhand_run

        return getattr(gendexhand_run, name)
    if name == "write_run_report":
        from dexforge.recipes import gendexhand_report

        return gendexhand_report.write_run_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
