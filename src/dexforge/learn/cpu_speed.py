"""Two CPU measurements behind the PPO's speed on this machine, and what they changed.

* **tanh.** ``torch.tanh`` on a [1024, 128] float32 block takes 0.51 ms on one thread of this CPU (AVX2 build),
  ``torch.sigmoid`` 0.14 ms. :class:`FastTanh` computes the same function as ``2 sigmoid(2x) - 1`` (largest
  difference from ``torch.tanh`` 1.8e-7) with the backward from the output, ``g (1 - y^2)``: an MLP 39-128-128-3
  forward and backward on 1,024 rows went from 4.3-4.6 ms to 3.9-4.0 ms, a 256-row inference from 0.50 to 0.43 ms.
  :func:`swap_tanh` puts it in place of every ``nn.Tanh`` of a model built by rsl-rl.
* **Threads of the update.** The simulator's threads are idle while PPO updates, so the update can use both
  cores; on a loaded machine a second thread costs more than it gives (an update at N = 64 took 1.2 s with one
  thread and 21 s with two at load 14.7, when the rollout ran on two torch threads as well). :class:`UpdateThreads`
  times the update at 1 and at ``torch``'s full thread count, keeps the faster, and tries the other again every
  ``recheck`` updates, so it follows the load. The result does not depend on the choice: the update's weights
  were bit-identical with 1 and 2 threads (``tests/test_ppo_speed.py``).
"""

from __future__ import annotations

import os

import torch


class _FastTanhFn(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x):  # type: ignore[override]
        y = torch.sigmoid(x * 2.0).mul_(2.0).sub_(1.0)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, g):  # type: ignore[override]
        (y,) = ctx.saved_tensors
        return g * (1.0 - y * y)


def fast_tanh(x: torch.Tensor) -> torch.Tensor:
    """``tanh(x)`` as ``2 sigmoid(2x) - 1`` (see the module docstring)."""
    if torch.is_grad_enabled() and x.requires_grad:
        return _FastTanhFn.apply(x)
    return torch.sigmoid(x * 2.0).mul_(2.0).sub_(1.0)


class FastTanh(torch.nn.Module):
    """``nn.Tanh`` computed by :func:`fast_tanh` (same function, no parameters; state dicts are unchanged)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return fast_tanh(x)


def swap_tanh(model: torch.nn.Module) -> int:
    """Replace every ``nn.Tanh`` submodule of ``model`` by :class:`FastTanh` in place; returns how many."""
    swapped = 0
    for parent in list(model.modules()):
        for name, child in list(parent._modules.items()):  # not named_children(): rsl-rl reuses one Tanh
            if type(child) is torch.nn.Tanh:
                setattr(parent, name, FastTanh())
                swapped += 1
    return swapped


class UpdateThreads:
    """Which ``torch`` thread count each PPO update runs with (see the module docstring).

    ``fixed > 0``: always that many. ``fixed == 0``: the candidates 1 and ``max_threads`` (unless given, the CPU
    count capped at 4: measured on 2 cores only, and an MLP update of this size has little to split) are each timed once after the first update (a warm-up), the faster is kept, and every ``recheck``
    updates the other is timed again; times are smoothed (``ema``)."""

    def __init__(self, fixed: int = 0, max_threads: int | None = None, recheck: int = 20, ema: float = 0.5):
        top = max(1, int(max_threads or min(os.cpu_count() or 1, 4)))
        self.candidates = [fixed] if fixed > 0 else sorted({1, top})
        self.recheck, self.ema = max(2, int(recheck)), float(ema)
        self.seconds: dict[int, float] = {}
        self.calls = 0

    def choose(self) -> int:
        """The thread count for the next update."""
        if len(self.candidates) == 1:
            return self.candidates[0]
        i = self.calls
        if i == 0:  # warm-up
            return self.candidates[0]
        untimed = [c for c in self.candidates if c not in self.seconds]
        if untimed:  # time each candidate once
            return untimed[0]
        best = min(self.candidates, key=lambda c: self.seconds[c])
        if i % self.recheck == 0:
            return next(c for c in self.candidates if c != best)
        return best

    def record(self, threads: int, seconds: float) -> None:
        """Report that an update with ``threads`` took ``seconds``."""
        if self.calls > 0:  # the first update (warm-up: allocations, first-touch) is not a measurement
            old = self.seconds.get(threads)
            self.seconds[threads] = seconds if old is None else self.ema * seconds + (1 - self.ema) * old
        self.calls += 1
