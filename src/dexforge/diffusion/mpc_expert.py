"""Pen and block demonstrators: sampling-based MPC (MPPI) with the simulator itself as the model.

At every env step the planner samples ``K`` perturbed action sequences around its current plan, rolls them
out from the env's exact physics state with :func:`mujoco.rollout.rollout` (C, optional threads), scores
them with a dense task cost (orientation error to the goal, a drop / drift penalty, action smoothness),
moves the plan to the exponentially weighted mean of the samples (MPPI), executes its first action through
the real env's ``step()`` and shifts the plan by one step as the next warm start. The recorded actions are
therefore valid env actions in [-1, 1] and the recorded states are exactly what a policy would observe.

Actions are mapped to ``ctrl`` the way each env does it (both are absolute position targets):
Adroit ``ctrl = act_mean + a * act_rng``; Shadow hand (``relative_control=False``)
``ctrl = clip(center + a * half_range, ctrlrange)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from dexforge.diffusion.mpc_costs import BlockCost, PenCost, make_cost, sequence_cost
from dexforge.errors import ConfigError, DexforgeError


@dataclass(frozen=True)
class MPCConfig:
    """Sampling-based MPC (MPPI) settings; defaults per env come from :func:`default_config`."""

    n_samples: int = 32
    """K: action sequences sampled per iteration (sample 0 is always the unperturbed plan)."""
    horizon: int = 8
    """H: planning horizon in env steps."""
    iterations: int = 1
    """MPPI updates per executed env step (each samples K new sequences around the updated plan)."""
    first_iterations: int = 3
    """MPPI updates before the first action of an episode (the plan starts cold)."""
    sigma: float = 0.25
    """Std of the action perturbation, in env action units ([-1, 1] spans the actuator range)."""
    hold_sigma_scale: float = 1.0
    """Multiplier on ``sigma`` while the env's success test holds at the current state (finer search
    when holding the goal)."""
    n_knots: int = 3
    """Perturbations are drawn at this many knots over the horizon and linearly interpolated (smooth noise)."""
    temperature: float = 0.1
    """MPPI temperature relative to the batch's cost spread: w = exp(-(C - min C) / (T (mean C - min C)))."""
    w_orient: float = 1.0
    """Weight of the orientation error (pen: 1 - cos of the axis angle; block: rotation angle in rad)."""
    w_pos: float = 20.0
    """Weight of the squared object position error beyond ``pos_margin`` (pen: to the goal ball centre;
    block: drift from its start)."""
    pos_margin: float = 0.0
    """Position error (m) that costs nothing; the cost is w_pos * max(0, |error| - pos_margin)^2."""
    w_drop: float = 10.0
    """Penalty per step while the object is below ``drop_height`` (dropped)."""
    drop_height: float = 0.075
    """Object height (m, world z) below which it counts as dropped (pen: the env's own 0.075 bar)."""
    w_vel: float = 0.0
    """Weight of the squared object angular velocity (damps spinning past the goal)."""
    w_success: float = 0.0
    """Bonus (cost reduction) per step in which the env's own success test holds (rewards staying there)."""
    w_smooth: float = 0.05
    """Weight of the squared change between consecutive actions (includes the last executed action)."""
    terminal_weight: float = 4.0
    """Multiplier on the final step's orientation and (``lookahead``-extrapolated) position cost."""
    lookahead: float = 0.0
    """Seconds of constant-velocity extrapolation of the object position in the final step's position cost
    (sees a slide off the hand coming beyond the horizon)."""
    episode_steps: int = 100
    """Env steps per recorded episode (pen: D4RL's 100; block: 100, twice the env's registered 50)."""
    n_threads: int = 1
    """Threads for ``mujoco.rollout`` (1 is fastest on 2 shared cores; more helps on an idle machine)."""
    plan_substeps: int | None = None
    """Physics steps per env step inside the planner's model copy (the timestep grows to keep an env step's
    duration); None = the env's own frame skip and timestep. Execution always uses the real env."""

    def __post_init__(self):
        if self.n_samples < 2 or self.horizon < 1 or self.iterations < 1 or self.episode_steps < 1:
            raise ConfigError("MPCConfig needs n_samples >= 2 and horizon, iterations, episode_steps >= 1",
                              path="mpc")
        if self.sigma <= 0 or self.temperature <= 0:
            raise ConfigError("MPCConfig sigma and temperature must be > 0", path="mpc")


def default_config(env: str) -> MPCConfig:
    """Tuned defaults for ``env`` ("pen" or "block")."""
    if env == "pen":
        return MPCConfig(n_samples=32, horizon=30, n_knots=4, sigma=0.25, w_orient=1.0, w_pos=50.0, lookahead=0.2,
                         w_success=3.0, hold_sigma_scale=0.3, episode_steps=100, plan_substeps=1)
    if env == "block":
        return MPCConfig(n_samples=32, horizon=10, n_knots=4, sigma=0.5, w_orient=1.0, w_pos=100.0,
                         drop_height=0.04, w_drop=10.0, episode_steps=100, plan_substeps=4)
    raise ConfigError(f"no MPC demonstrator for env '{env}'; choose pen or block", path="--env")


# --------------------------------------------------------------------------------------------- simulator
class SimRollout:
    """Batched open-loop rollouts of the env's own MjModel from the env's current physics state."""

    def __init__(self, e, env: str, n_threads: int = 1, plan_substeps: int | None = None):
        import copy

        import mujoco

        self._mj = mujoco
        self.env = env
        self.u = e.unwrapped
        m = self.u.model
        env_skip = int(self.u.frame_skip if env == "pen" else self.u.n_substeps)
        self.frame_skip = env_skip
        self.model = m
        if plan_substeps is not None and plan_substeps != env_skip:
            if plan_substeps < 1:
                raise ConfigError("plan_substeps must be >= 1", path="plan_substeps")
            self.model = copy.copy(m)  # a coarser-step copy; the env's model (and its goal) stays untouched
            self.model.opt.timestep = m.opt.timestep * env_skip / plan_substeps
            self.frame_skip = int(plan_substeps)
        if env == "block" and getattr(self.u, "relative_control", False):
            raise DexforgeError("the block MPC demonstrator needs relative_control=False (absolute targets)")
        lo, hi = m.actuator_ctrlrange[:, 0].copy(), m.actuator_ctrlrange[:, 1].copy()
        if env == "pen":
            self.center, self.half = np.asarray(self.u.act_mean, float), np.asarray(self.u.act_rng, float)
        else:
            self.center, self.half = (hi + lo) / 2.0, (hi - lo) / 2.0
        self.lo, self.hi = lo, hi
        self.spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.nstate = mujoco.mj_stateSize(m, self.spec)
        self.datas = [mujoco.MjData(self.model) for _ in range(max(1, n_threads))]
        self._q0 = 1  # the full-physics state starts with time (1), then qpos (nq), qvel (nv)

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    def to_ctrl(self, actions: np.ndarray) -> np.ndarray:
        """Env actions [..., A] -> ctrl [..., nu], exactly as the env's step maps them."""
        a = np.clip(actions, -1.0, 1.0)
        ctrl = self.center + a * self.half
        return np.clip(ctrl, self.lo, self.hi)

    def current_action(self) -> np.ndarray:
        """The env action that reproduces the ctrl currently applied (a 'hold' action), [A]."""
        a = (np.asarray(self.u.data.ctrl, float) - self.center) / np.maximum(self.half, 1e-9)
        return np.clip(a, -1.0, 1.0)

    def state(self) -> np.ndarray:
        """The env's full physics state [nstate]."""
        s = np.empty(self.nstate)
        self._mj.mj_getState(self.u.model, self.u.data, s, self.spec)
        return s

    def rollout(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Roll out env actions [K, H, A] from the current state; returns qpos [K, H, nq], qvel [K, H, nv]
        at the end of each env step."""
        from mujoco import rollout

        K, H, _ = actions.shape
        ctrl = np.repeat(self.to_ctrl(actions), self.frame_skip, axis=1)  # [K, H*fs, nu]
        s0 = self.state()[None]  # [1, nstate]
        warm = np.asarray(self.u.data.qacc_warmstart, float)[None]  # [1, nv]
        st, _ = rollout.rollout(self.model, self.datas, s0, ctrl, initial_warmstart=warm)  # [K, H*fs, nstate]
        st = st[:, self.frame_skip - 1 :: self.frame_skip]  # [K, H, nstate]
        nq, nv = self.model.nq, self.model.nv
        return st[..., self._q0 : self._q0 + nq], st[..., self._q0 + nq : self._q0 + nq + nv]


# --------------------------------------------------------------------------------------------- MPPI
class MPPI:
    """Receding-horizon MPPI over env actions with the simulator as the model."""

    def __init__(self, e, env: str, cfg: MPCConfig, rng: np.random.Generator):
        self.e, self.env, self.cfg, self.rng = e, env, cfg, rng
        self.sim = SimRollout(e, env, cfg.n_threads, cfg.plan_substeps)
        self.cost = make_cost(env, e, cfg)
        self.A = int(e.action_space.shape[0])
        self.reset()

    def reset(self) -> None:
        """Start a new episode: re-read the goal, plan = hold the current controls."""
        self.cost.refresh_goal(self.e)
        self.prev = self.sim.current_action()  # [A]
        self.plan = np.tile(self.prev, (self.cfg.horizon, 1))  # [H, A]
        self._started = False
        self._sigma_scale = 1.0
        self.last_costs: np.ndarray | None = None

    def _noise(self) -> np.ndarray:
        """Smooth perturbations [K, H, A] (sample 0 is zero)."""
        c = self.cfg
        n = max(2, min(c.n_knots, c.horizon))
        knots = self.rng.standard_normal((c.n_samples, n, self.A)) * (c.sigma * self._sigma_scale)  # [K, n, A]
        x = np.linspace(0.0, n - 1.0, c.horizon)
        i0 = np.minimum(np.floor(x).astype(int), n - 2)
        f = (x - i0)[None, :, None]
        eps = knots[:, i0] * (1 - f) + knots[:, i0 + 1] * f  # [K, H, A]
        eps[0] = 0.0
        return eps

    def improve(self) -> float:
        """One MPPI update of the plan; returns the lowest sampled cost."""
        c = self.cfg
        samples = np.clip(self.plan[None] + self._noise(), -1.0, 1.0)  # [K, H, A]
        qpos, qvel = self.sim.rollout(samples)
        costs = sequence_cost(self.cost, qpos, qvel, samples, self.prev, c)  # [K]
        lo = costs.min()
        spread = max(float(costs.mean() - lo), 1e-9)
        w = np.exp(-(costs - lo) / (c.temperature * spread))
        w /= w.sum()
        self.plan = np.einsum("k,kha->ha", w, samples)
        self.last_costs = costs
        return float(lo)

    def act(self) -> np.ndarray:
        """Plan, return the first action [A] and shift the plan (warm start for the next step)."""
        n = self.cfg.iterations if self._started else max(self.cfg.iterations, self.cfg.first_iterations)
        d = self.sim.u.data
        now = self.cost.step_terms(d.qpos[None, None].copy(), d.qvel[None, None].copy())  # [1, 1] terms
        self._sigma_scale = self.cfg.hold_sigma_scale if now["success"][0, 0] > 0 else 1.0
        for _ in range(n):
            self.improve()
        self._started = True
        a = self.plan[0].copy()
        self.plan = np.concatenate([self.plan[1:], self.plan[-1:]], 0)
        self.prev = a
        return a.astype(np.float32)


def _observe(e):
    """The env's observation for its current state (after a goal change)."""
    u = e.unwrapped
    return u._get_obs()


# --------------------------------------------------------------------------------------------- episodes
def run_episode(env: str, e, cfg: MPCConfig, seed: int, goal_set: str = "full", *, planner=None,
                probe=None) -> dict:
    """One MPC episode through the env's own ``step()``; returns states [T+1, S], actions [T, A] and stats.

    ``planner(e, rng)`` builds the MPPI (default ``MPPI(e, env, cfg, rng)``); ``probe = (name, fn)`` tracks a
    scalar ``fn(e)`` per step and reports ``final_<name>`` and ``max_<name>`` (the hammer's nail depth)."""
    from dexforge.diffusion.envs import obs_to_state, set_goal

    e.reset(seed=seed)
    # the goal stream must differ from the env's own np_random (seeded with the same integer): a plain
    # default_rng(seed) would redraw the block's initial yaw as its goal; [seed, 7] is what reset_episode uses
    goal = set_goal(env, e, goal_set, np.random.default_rng([seed, 7]))
    obs = _observe(e)
    rng = np.random.default_rng([seed, 11])
    mpc = planner(e, rng) if planner is not None else MPPI(e, env, cfg, rng)
    states, actions, flags, probed = [obs_to_state(env, obs)], [], [], []
    t0, c0 = time.perf_counter(), time.process_time()
    info: dict = {}
    for _ in range(cfg.episode_steps):
        a = mpc.act()
        obs, _, term, trunc, info = e.step(a)
        actions.append(a)
        states.append(obs_to_state(env, obs))
        flags.append(bool(info.get("success", info.get("is_success", False))))
        if probe is not None:
            probed.append(float(probe[1](e)))
        if term:
            break
    first = next((i + 1 for i, f in enumerate(flags) if f), None)
    out = {"states": np.stack(states), "actions": np.stack(actions), "success": flags[-1],
           "success_any": any(flags), "success_steps": int(sum(flags)), "first_success_step": first,
           "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0, "goal": goal}
    if probe is not None:
        out[f"final_{probe[0]}"], out[f"max_{probe[0]}"] = probed[-1], max(probed)
    return out


def collect_mpc_demos(env: str, n_episodes: int, *, seed: int = 0, goal_set: str = "full",
                      keep_failures: bool = False, config: MPCConfig | None = None, planner=None, probe=None,
                      demonstrator: str = "mppi"):
    """Run the MPC demonstrator for ``n_episodes``; returns (TrajectoryDataset, stats).

    Success is the env's own flag (pen / hammer ``success``, block ``is_success``) at the final step.
    ``planner`` and ``probe`` are passed to :func:`run_episode` (the hammer's own MPPI and nail depth)."""
    from dexforge.diffusion.data import _pad
    from dexforge.diffusion.envs import GOAL_SETS, make_env

    if goal_set not in GOAL_SETS:
        raise ConfigError(f"unknown goal set '{goal_set}'; choose one of: {', '.join(GOAL_SETS)}", path="--goals")
    if n_episodes < 1:
        raise ConfigError("n_episodes must be >= 1", path="--episodes")
    cfg = config or default_config(env)
    e = make_env(env, max_episode_steps=cfg.episode_steps)
    S, A, L, ok, eps = [], [], [], [], []
    try:
        for ep in range(n_episodes):
            r = run_episode(env, e, cfg, seed=seed * 100_000 + ep, goal_set=goal_set, planner=planner, probe=probe)
            eps.append(r)
            if r["success"] or keep_failures:
                S.append(r["states"])
                A.append(r["actions"])
                L.append(len(r["actions"]))
                ok.append(r["success"])
    finally:
        e.close()
    stats = {
        "attempts": len(eps), "kept": len(S), "goal_set": goal_set, "demonstrator": demonstrator,
        "success_rate": float(np.mean([r["success"] for r in eps])),
        "success_any_rate": float(np.mean([r["success_any"] for r in eps])),
        "seconds_per_episode": float(np.mean([r["seconds"] for r in eps])),
        "cpu_seconds_per_episode": float(np.mean([r["cpu_seconds"] for r in eps])),
        "first_success_step_median": (float(np.median(firsts)) if (firsts := [r["first_success_step"] for r in eps
                                      if r["first_success_step"] is not None]) else None),
        "episode_steps": cfg.episode_steps, "config": cfg.__dict__.copy(),
        "goals": [np.asarray(r["goal"]).tolist() for r in eps], "episode_success": [bool(r["success"]) for r in eps],
    }
    if probe is not None:
        for k in (f"final_{probe[0]}", f"max_{probe[0]}"):
            stats[k + "s"] = [float(r[k]) for r in eps]
    if not S:
        raise DexforgeError(f"the {env} MPC demonstrator produced no successful episode in {len(eps)} tries; "
                            "rerun with more --episodes or --keep-failures")
    return _pad(S, A, L, ok, env=env, source="mppi"), stats


def collect_pen_demos(n_episodes: int, *, seed: int = 0, goal_set: str = "full", keep_failures: bool = False,
                      config: MPCConfig | None = None):
    """MPPI pen re-orientation demos (AdroitHandPen-v1); returns (TrajectoryDataset, stats)."""
    return collect_mpc_demos("pen", n_episodes, seed=seed, goal_set=goal_set, keep_failures=keep_failures,
                             config=config)


def collect_block_demos(n_episodes: int, *, seed: int = 0, goal_set: str = "full", keep_failures: bool = False,
                        config: MPCConfig | None = None):
    """MPPI block rotate-z demos (HandManipulateBlockRotateZ-v1); returns (TrajectoryDataset, stats)."""
    return collect_mpc_demos("block", n_episodes, seed=seed, goal_set=goal_set, keep_failures=keep_failures,
                             config=config)


__all__ = ["MPCConfig", "MPPI", "SimRollout", "PenCost", "BlockCost", "default_config", "sequence_cost",
           "run_episode", "collect_mpc_demos", "collect_pen_demos", "collect_block_demos"]
