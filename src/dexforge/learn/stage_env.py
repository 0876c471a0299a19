"""One GenDexHand stage on the N worlds of a :class:`~dexforge.sim.BatchSim` (numpy API; evaluation and the
:class:`~dexforge.learn.stage_task.StageTask` tensor adapter build on it).

The stage environment owns the stage's control mode, its generated functions, the pool of start states (the
previous stage's successful end states) and per-world episode bookkeeping. Worlds that end (success, failure
or the step limit) restart from a start state drawn from the pool.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dexforge.errors import ConfigError
from dexforge.rewards.codegen import StageFunctions
from dexforge.rewards.env_view import EnvView, StateSnapshot
from dexforge.sim.safe_step import safe_step


def refreeze(sim, ids: np.ndarray) -> None:
    """Hold the frozen joints of worlds ``ids`` at their current (restored) values (``BatchSim.refreeze``)."""
    sim.refreeze(np.asarray(ids, dtype=np.int64))


class StageEnv:
    """One stage on all N worlds of a sim: start pool, control mode, reward/success/obs, auto-reset.

    ``start_states``: [M, S] rows of ``sim.get_state()`` to start episodes from (None: the scene's reset).
    ``targets``: optional (pos [M, 3], quat [M, 4]) target palm pose per start state.
    """

    def __init__(self, sim, fns: StageFunctions, *, control_mode: str, episode_steps: int = 200,
                 start_states: np.ndarray | None = None, targets: tuple[np.ndarray, np.ndarray] | None = None,
                 seed: int = 0, success_bonus: float | None = None, prior=None,
                 residual_scale: tuple[float, float] = (0.02, 0.15), action_type: str | None = None):
        if episode_steps < 1:
            raise ConfigError("must be >= 1", "episode_steps")
        self.sim = sim
        self.fns = fns
        self.num_envs = sim.num_envs
        self.episode_steps = int(episode_steps)
        self.control_mode = control_mode
        self.start_states = None if start_states is None else np.asarray(start_states, dtype=np.float64)
        if self.start_states is not None and len(self.start_states) == 0:
            raise ConfigError("the start-state pool is empty (the previous stage had no successful episode)",
                              "start_states")
        self.targets = targets
        self.success_bonus = float(sum(w for w in fns.weights.values() if w > 0)) if success_bonus is None else success_bonus
        """Reward per remaining step paid on success (default: the largest per-step reward, sum of positive
        weights), so that terminating in success is never worse than lingering."""
        self.rng = np.random.default_rng(seed)
        self.prior = prior
        """Optional :class:`~dexforge.control.primitives.Primitive`: the action becomes a bounded residual on
        its joint targets (zero action = the primitive alone); needs the ``delta`` action type."""
        self.residual_scale = residual_scale
        """Residual at action 1 (rad or m) for (arm joints, other joints)."""
        self.view = EnvView(sim)
        self.start_index = np.zeros(self.num_envs, dtype=np.int64)  # [N] pool row of each world's episode
        self.steps = np.zeros(self.num_envs, dtype=np.int64)  # [N] steps in the current episode
        self.ep_return = np.zeros(self.num_envs)  # [N]
        self.term_sums: dict[str, float] = {}
        self.term_count = 0
        self.finished: list[dict[str, Any]] = []
        """Episodes finished since the last :meth:`pop_finished`: ``success``, ``fail``, ``length``, ``return``."""
        self.action_type = action_type or sim.control.action_type
        """``delta`` | ``absolute`` | ``ee_delta`` (per action, from the action registry; None keeps the sim's)."""
        sim.set_control_mode(control_mode, action_type=self.action_type)
        if prior is not None and sim.control.action_type != "delta":
            raise ConfigError("a primitive prior needs joint residual actions (action_type 'delta')", "prior")
        self.action_dim = sim.action_dim
        self.reset_worlds(np.arange(self.num_envs))
        self.obs_dim = self.observe().shape[1]

    # ------------------------------------------------------------------------------------------ core
    def reset_worlds(self, ids: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Restart worlds ``ids`` from pool rows ``rows`` (random when None)."""
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        sim = self.sim
        sim.reset(ids)
        if self.start_states is not None:
            if rows is None:
                rows = self.rng.integers(0, len(self.start_states), size=len(ids))
            sim.set_state(self.start_states[rows], ids)
            refreeze(sim, ids)
            sim.episode_step[ids] = 0
            self.start_index[ids] = rows
        if self.targets is not None:
            r = self.start_index[ids] if self.start_states is not None else np.zeros(len(ids), dtype=np.int64)
            self.view.set_target(self.targets[0][r], self.targets[1][r], ids)
        if self.prior is not None:
            self.prior.reset(ids)
        self.view.refresh()
        self.view.mark_start(ids, StateSnapshot.capture(sim))
        self.steps[ids] = 0
        self.ep_return[ids] = 0.0

    def observe(self) -> np.ndarray:
        """Flat float32 observations [N, D]: the sim's base observation + the stage's ``obs_extra``."""
        from dexforge.sim.gym_env import observe

        self.view.refresh()
        return observe(self.sim, lambda _sim: {k: _np(v) for k, v in self.fns.obs(self.view).items()})

    def reward(self, action: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Weighted total [N] (config weights over the code's terms, else the code's total) and the terms."""
        import torch

        total, terms = self.fns.reward(self.view, torch.from_numpy(np.asarray(action, dtype=np.float64)))
        terms_np = {k: _np(v).astype(np.float64).reshape(self.num_envs) for k, v in terms.items()}
        if self.fns.weights:
            tot = sum(self.fns.weights.get(k, 0.0) * v for k, v in terms_np.items())
            total_np = np.asarray(tot, dtype=np.float64).reshape(self.num_envs)
        else:
            total_np = _np(total).astype(np.float64).reshape(self.num_envs)
        return total_np, terms_np

    def evaluate(self) -> tuple[np.ndarray, np.ndarray]:
        out = self.fns.success(self.view)
        s = _np(out["success"]).astype(bool).reshape(self.num_envs)
        f = _np(out["fail"]).astype(bool).reshape(self.num_envs)
        return s & ~f, f

    def step(self, action: np.ndarray, *, auto_reset: bool = True):
        """Step every world. Returns obs [N, D] (reset ones for finished worlds when ``auto_reset``), reward [N],
        terminated [N], truncated [N], success [N], terminal obs [N, D] and terminal states [N, S]."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(self.num_envs, self.action_dim), -1, 1)
        if self.prior is not None:
            self._residual_step(a)
        else:
            safe_step(self.sim, a)
        self.view.refresh()
        rew, terms = self.reward(a)
        success, fail = self.evaluate()
        for k, v in terms.items():
            self.term_sums[k] = self.term_sums.get(k, 0.0) + float(v.mean())
        self.term_count += 1
        self.steps += 1
        self.ep_return += rew
        terminated = success | fail
        if self.success_bonus and success.any():
            # ending an episode in success must beat collecting per-step reward until the limit
            rew = rew + success * self.success_bonus * (self.episode_steps - self.steps + 1)
        truncated = (self.steps >= self.episode_steps) & ~terminated
        done = terminated | truncated
        obs = self.observe()
        term_obs = obs.copy()
        term_states = self.sim.get_state()
        ids = np.flatnonzero(done)
        if len(ids):
            self.finished.extend({"success": s, "fail": f, "length": n, "return": r} for s, f, n, r in zip(
                success[ids].tolist(), fail[ids].tolist(), self.steps[ids].tolist(), self.ep_return[ids].tolist(),
                strict=True))
        if auto_reset and len(ids):
            self.reset_worlds(ids)
            obs = self.observe()
        return obs, rew, terminated, truncated, success, term_obs, term_states

    def _residual_step(self, a: np.ndarray) -> None:
        """Joint targets = the prior's targets + ``residual_scale`` * action on the free joints (not cumulative)."""
        sim = self.sim
        free = sim.free_joint_ids
        arm = np.isin(free, np.asarray(sim.layout.groups.get("arm", []), dtype=np.int64))
        scale = np.where(arm, self.residual_scale[0], self.residual_scale[1])  # [A]
        t = self.prior.targets()  # [N, J]
        t[:, free] += a * scale
        sim.set_joint_targets(t)
        sim.step()

    def pop_stats(self) -> dict[str, float]:
        """Mean reward terms per step and success rate of finished episodes since the last call."""
        out = {f"reward/{k}": v / max(self.term_count, 1) for k, v in self.term_sums.items()}
        if self.finished:
            out["rollout/success_rate"] = float(np.mean([e["success"] for e in self.finished]))
            out["rollout/fail_rate"] = float(np.mean([e["fail"] for e in self.finished]))
            out["rollout/episodes"] = float(len(self.finished))
        self.term_sums, self.term_count, self.finished = {}, 0, []
        return out


def _np(x) -> np.ndarray:
    if hasattr(x, "detach"):
        return x.detach().cpu().numpy()
    return np.asarray(x)
