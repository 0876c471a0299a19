"""Zero-copy torch tensors over the numpy state API (``sim.torch.fingertip_pos``)."""

from __future__ import annotations

import warnings

import numpy as np


def as_tensor(x):
    """``torch.from_numpy`` (shares memory); scalars and bools pass through numpy first."""
    import torch

    a = np.asarray(x)
    if not a.flags.writeable:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return torch.from_numpy(a)
    return torch.from_numpy(a)


class TorchView:
    """Attribute/method proxy: every array the :class:`~dexforge.sim.batch.BatchSim` state API returns,
    as a CPU torch tensor sharing the numpy buffer."""

    def __init__(self, sim):
        self._sim = sim

    def __getattr__(self, name: str):
        value = getattr(self._sim, name)
        if callable(value):

            def call(*args, **kwargs):
                out = value(*args, **kwargs)
                return as_tensor(out) if isinstance(out, np.ndarray) else out

            return call
        return as_tensor(value) if isinstance(value, np.ndarray) else value
