"""Scripted door demonstrator: opens the door to the commanded hinge angle and holds it there; the
collector's stats and success filter. A few 200-step episodes (≈ 1 s each)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion.data import collect_door_demos  # noqa: E402
from dexforge.diffusion.envs import LAYOUTS, make_env  # noqa: E402
from dexforge.diffusion.scripted import DoorScript, DoorScriptConfig  # noqa: E402
from dexforge.errors import ConfigError  # noqa: E402

HINGE = LAYOUTS["door"].goal_idx[0]


def _run(goal: float, reset_seed: int = 3, steps: int = 200) -> tuple[np.ndarray, str]:
    e = make_env("door", max_episode_steps=steps)
    e.reset(seed=reset_seed)
    pol = DoorScript(e, DoorScriptConfig(goal=goal), np.random.default_rng(0))
    hinge = []
    for _ in range(steps):
        e.step(pol.act())
        hinge.append(float(e.unwrapped.data.qpos[28]))
    e.close()
    return np.asarray(hinge), pol.phase


def test_script_stops_at_the_commanded_angle_and_holds():
    """Two goals 0.1 rad apart on the same door: each is reached and held over the last 20 steps, and the
    final angles differ by about the goal difference (a goal-dependent stop, not a pull until it stalls)."""
    lo, _ = _run(1.47)
    hi, _ = _run(1.57)
    assert np.all(np.abs(lo[-20:] - 1.47) <= 0.05)
    assert np.all(np.abs(hi[-20:] - 1.57) <= 0.05)
    assert abs((hi[-1] - lo[-1]) - 0.1) < 0.05
    assert lo.max() < 1.47 + 0.08  # no large overshoot past the goal


def test_leaf_frame_round_trip():
    e = make_env("door")
    e.reset(seed=0)
    pol = DoorScript(e, DoorScriptConfig(), np.random.default_rng(0))
    for r, s in ((0.31, 0.15), (0.5, -0.1), (0.7, 0.3)):
        np.testing.assert_allclose(pol.leaf_coords(pol.leaf_point(r, s)), (r, s), atol=1e-9)
    # turning the door by 90° about the hinge moves a point on the leaf by r*sqrt(2) horizontally
    p0, p1 = pol.leaf_point(0.4, 0.0), pol.leaf_point(0.4, 0.0, angle=float(e.unwrapped.data.qpos[28]) + np.pi / 2)
    assert abs(np.linalg.norm((p1 - p0)[:2]) - 0.4 * np.sqrt(2)) < 1e-9
    e.close()


def test_collector_stats_and_success_filter():
    ds, st = collect_door_demos(n_episodes=4, seed=0, keep_failures=True)
    assert st["attempts"] == 4 and st["kept"] == len(ds.lengths) == 4
    assert st["success_rate"] == pytest.approx(float(np.mean(ds.success)))
    assert 0.0 <= st["success_rate_task"] <= 1.0 and st["final_hinge_std"] >= 0.0
    for i in np.nonzero(ds.success)[0]:  # a success holds within tol of a target inside the goal band
        tail = ds.states[i, ds.lengths[i] - 19 : ds.lengths[i] + 1, HINGE]  # [20] last 20 hinge angles
        assert tail.max() - tail.min() <= 2 * st["tol"]
        assert 1.57 - 0.1 - 0.05 <= tail[-1] <= 1.57 + 0.1 + 0.05
    with pytest.raises(ConfigError):
        collect_door_demos(n_episodes=1, tol=0.0)
