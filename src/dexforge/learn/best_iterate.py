"""Rolling a collapsed PPO run back to its best iterate (``PPOConfig.keep_best``).

The training episodes' success rate is tracked over a window of iterations; each new high writes
``best_<checkpoint>``. At the end, when the final window's success has fallen at least ``rollback_drop`` below that
high, the run's policy is the best iterate (``training.json`` ``best.use_best``), otherwise the last.
:func:`dexforge.learn.ppo.load_policy` (``best=True``) follows that decision.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

MIN_EPISODES = 8
"""Finished episodes a window needs before its success rate counts."""


class BestIterate:
    """Windowed training success; ``update`` per iteration (``save`` writes the checkpoint at a new high)."""

    def __init__(self, on: bool, window: int, drop: float, path: Path, history: list[dict[str, float]]):
        self.on, self.path, self.window, self.drop = bool(on), path, max(int(window), 1), float(drop)
        self.rows: list[tuple[float, float]] = []  # (successes, episodes) of the last `window` iterations
        self.rate, self.env_steps = -1.0, None
        for row in history:  # a resumed run: the window and the high come back (the file is on disk)
            self.update(row, None)

    def _window_rate(self) -> float | None:
        n = sum(e for _, e in self.rows)
        return sum(s for s, _ in self.rows) / n if n >= MIN_EPISODES else None

    def update(self, row: dict[str, float], save: Callable[[Path], None] | None) -> None:
        if not self.on:
            return
        eps = float(row.get("rollout/episodes", 0.0))
        self.rows = (self.rows + [(float(row.get("rollout/success_rate", 0.0)) * eps, eps)])[-self.window:]
        rate = self._window_rate()
        if rate is not None and rate > self.rate + 1e-9:  # the earliest iterate of each new high
            self.rate, self.env_steps = rate, float(row["env_steps"])
            if save is not None:
                save(self.path)

    def summary(self) -> dict[str, float | bool | None] | None:
        """None when off or no window had enough episodes; else the high, the final window's rate and whether
        the policy is the best iterate (the final rate fell by ``drop`` or more, or has too few episodes to
        tell after a high above 0)."""
        if not self.on or self.env_steps is None:
            return None
        final = self._window_rate()
        use = self.rate > 0.0 and (final is None or self.rate - final >= self.drop - 1e-9)
        return {"env_steps": self.env_steps, "success_rate": round(self.rate, 4),
                "final_success_rate": None if final is None else round(final, 4), "window": self.window,
                "use_best": bool(use)}
