"""Rolling a collapsed PPO run back to its best iterate (``PPOConfig.keep_best``).

The training episodes' success rate is tracked over a window of iterations (counted once every world has had
time to finish a whole episode: before that only the quick successes have ended, so the rate is biased high),
and each new high writes ``best_<checkpoint>``. At the end, when the success of the most recent episodes has
fallen at least ``drop`` below that high, the run's policy is the best iterate (``training.json``
``best.use_best``), otherwise the last. :func:`dexforge.learn.ppo.load_policy` (``best=True``) follows that.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

MIN_EPISODES = 8
"""Finished episodes a window needs before its success rate counts."""


def _rate(rows: list[tuple[float, float]]) -> float | None:
    n = sum(e for _, e in rows)
    return sum(s for s, _ in rows) / n if n >= MIN_EPISODES else None


class BestIterate:
    """Windowed training success; ``update`` per iteration (``save`` writes the checkpoint at a new high).

    ``start_env_steps``: iterations up to this many env steps are not counted (the task's episode length times
    its worlds). A resumed run replays ``history``: the window and the high come back (the file is on disk)."""

    def __init__(self, on: bool, window: int, drop: float, path: Path, history: list[dict[str, float]],
                 start_env_steps: float = 0.0):
        self.on, self.path, self.window, self.drop = bool(on), path, max(int(window), 1), float(drop)
        self.start = float(start_env_steps)
        self.rows: list[tuple[float, float]] = []  # (successes, episodes) per counted iteration
        self.rate, self.env_steps = -1.0, None
        for row in history:
            self.update(row, None)

    def update(self, row: dict[str, float], save: Callable[[Path], None] | None) -> None:
        if not self.on or float(row["env_steps"]) <= self.start:
            return
        eps = float(row.get("rollout/episodes", 0.0))
        self.rows.append((float(row.get("rollout/success_rate", 0.0)) * eps, eps))
        rate = _rate(self.rows[-self.window:])
        if rate is not None and rate > self.rate + 1e-9:  # the earliest iterate of each new high
            self.rate, self.env_steps = rate, float(row["env_steps"])
            if save is not None:
                save(self.path)

    def final_rate(self) -> float | None:
        """Success of the most recent iterations that hold ``MIN_EPISODES`` finished episodes (at least
        ``window`` iterations); None if all counted iterations together hold fewer."""
        for k in range(self.window, len(self.rows) + 1):
            r = _rate(self.rows[-k:])
            if r is not None:
                return r
        return None

    def summary(self) -> dict[str, float | bool | None] | None:
        """None when off or no window had enough episodes; else the high, the final rate and whether the policy
        is the best iterate (the final rate is known and fell by ``drop`` or more)."""
        if not self.on or self.env_steps is None:
            return None
        final = self.final_rate()
        use = final is not None and self.rate - final >= self.drop - 1e-9
        return {"env_steps": self.env_steps, "success_rate": round(self.rate, 4),
                "final_success_rate": None if final is None else round(final, 4), "window": self.window,
                "use_best": bool(use)}
