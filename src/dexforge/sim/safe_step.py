"""``safe_step``: one control step that survives an IK failure (the action is dropped for that step)."""

from __future__ import annotations

import numpy as np


def safe_step(sim, action: np.ndarray) -> bool:
    """``sim.step(action)``; when palm-space IK finds no solution, hold the targets for this step instead.

    Returns False when the action had to be dropped. Only mink's ``NoSolutionFound`` is caught (one-off IK
    targets); every other error propagates.
    """
    try:
        sim.step(action)
        return True
    except Exception as exc:  # noqa: BLE001 - mink raises its own NoSolutionFound
        if type(exc).__name__ != "NoSolutionFound":
            raise
        sim.step()
        return False
