"""Executors: where the jobs of a batch run. One registry, read by ``dexforge run-batch --executor``.

An executor runs ``fn(*args)`` for each submitted job and reports each end as ``(key, ok, value)``, where
``value`` is the returned dict or the raised exception. Retries and resume live in the driver
(:mod:`dexforge.scale.batch`), so both executors behave the same way on failure.

- ``local``: a process pool (spawned workers) sized to the cores: ``cores // cpus_per_job`` workers.
- ``ray``: one Ray task per job with the job's declared ``num_cpus`` / ``num_gpus``; connects to ``address``
  (``auto`` or ``ray://host:10001``) or, with none, starts a local instance (or uses one already initialised,
  as the tests do with ``ray.init(num_cpus=2)``).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections.abc import Callable
from typing import Any, Protocol

from dexforge.errors import ConfigError, require
from dexforge.registry import Registry
from dexforge.scale.jobs import Resources


class Executor(Protocol):
    name: str

    def submit(self, key: str, fn: Callable[..., dict], args: tuple, resources: Resources) -> None: ...

    def poll(self, timeout: float | None = None) -> list[tuple[str, bool, Any]]:
        """Block until at least one job ended (or ``timeout``); return the ended ones."""
        ...

    def pending(self) -> int: ...

    def shutdown(self) -> None: ...


EXECUTORS: Registry[Callable[..., Executor]] = Registry("executor")


def default_workers(cpus_per_job: float) -> int:
    return max(1, int((os.cpu_count() or 1) // max(cpus_per_job, 1e-9)))


class LocalExecutor:
    """A ``concurrent.futures`` process pool of spawned workers. A worker that dies (killed, out of memory)
    breaks the pool: its jobs are reported as failed and the pool is rebuilt for the next submission."""

    name = "local"

    def __init__(self, *, workers: int | None = None, cpus_per_job: float = 1.0, **_: Any):
        self.workers = int(workers) if workers else default_workers(cpus_per_job)
        self._pool: cf.ProcessPoolExecutor | None = None
        self._futures: dict[cf.Future, str] = {}

    def _get_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"))
        return self._pool

    def submit(self, key: str, fn, args: tuple, resources: Resources) -> None:
        if resources.num_gpus > 0:
            pass  # the local pool does not schedule GPUs; a GPU job simply uses the machine's device
        try:
            fut = self._get_pool().submit(fn, *args)
        except cf.process.BrokenProcessPool:
            self._pool = None
            fut = self._get_pool().submit(fn, *args)
        self._futures[fut] = key

    def poll(self, timeout: float | None = None) -> list[tuple[str, bool, Any]]:
        if not self._futures:
            return []
        done, _ = cf.wait(list(self._futures), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out = []
        broken = False
        for fut in done:
            key = self._futures.pop(fut)
            exc = fut.exception()
            if exc is None:
                out.append((key, True, fut.result()))
            else:
                broken |= isinstance(exc, cf.process.BrokenProcessPool)
                out.append((key, False, exc))
        if broken:
            self._pool = None
        return out

    def pending(self) -> int:
        return len(self._futures)

    def shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


class RayExecutor:
    """One Ray task per job, scheduled on the job's declared resources."""

    name = "ray"

    def __init__(self, *, address: str | None = None, num_cpus: int | None = None, **_: Any):
        ray = require("ray", "scale")
        self._ray = ray
        self._owns = False
        if not ray.is_initialized():
            kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                kw["address"] = address
            elif num_cpus:
                kw["num_cpus"] = int(num_cpus)
            ray.init(**kw)
            self._owns = True
        self._remote_fns: dict[Callable, Any] = {}
        self._refs: dict[Any, str] = {}

    def submit(self, key: str, fn, args: tuple, resources: Resources) -> None:
        total = self._ray.cluster_resources()
        for what, need in (("CPU", resources.num_cpus), ("GPU", resources.num_gpus)):
            if need > total.get(what, 0.0):  # Ray would queue the job forever
                raise ConfigError(f"job {key} asks for {need:g} {what} but the Ray cluster has "
                                  f"{total.get(what, 0.0):g}", "--cpus-per-task" if what == "CPU" else "--gpus-per-task")
        remote = self._remote_fns.get(fn)
        if remote is None:
            remote = self._remote_fns[fn] = self._ray.remote(fn)
        # max_retries=0: the driver counts every attempt itself (same policy as the local pool)
        ref = remote.options(num_cpus=resources.num_cpus, num_gpus=resources.num_gpus, max_retries=0,
                             retry_exceptions=False, name=f"dexforge:{key}").remote(*args)
        self._refs[ref] = key

    def poll(self, timeout: float | None = None) -> list[tuple[str, bool, Any]]:
        if not self._refs:
            return []
        ready, _ = self._ray.wait(list(self._refs), num_returns=1, timeout=timeout)
        out = []
        for ref in ready:
            key = self._refs.pop(ref)
            try:
                out.append((key, True, self._ray.get(ref)))
            except Exception as exc:  # noqa: BLE001 - RayTaskError wraps the job's own exception
                out.append((key, False, getattr(exc, "cause", None) or exc))
        return out

    def pending(self) -> int:
        return len(self._refs)

    def shutdown(self) -> None:
        for ref in list(self._refs):
            try:
                self._ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001
                pass
        self._refs.clear()
        if self._owns:
            self._ray.shutdown()


EXECUTORS.register("local", LocalExecutor)
EXECUTORS.register("ray", RayExecutor)
