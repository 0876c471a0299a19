import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("DEXFORGE_LLM", "heuristic")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Each test session gets its own dexforge cache dir (fm cache, coacd cache)."""
    cache = tmp_path_factory.getbasetemp() / "dexforge_cache"
    cache.mkdir(exist_ok=True)
    monkeypatch.setenv("DEXFORGE_CACHE", str(cache))
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
