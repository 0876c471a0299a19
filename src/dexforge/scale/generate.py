"""``dexforge generate --num N --executor local|ray``: the proposals are made in order by the driver (each
depends on the earlier ones, for novelty), then every proposed task is configured, rendered-and-refined and
decomposed by a worker. The result is the same set of tasks as the sequential run (tested)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from dexforge.scale.executors import EXECUTORS
from dexforge.scale.jobs import Resources


def build_job(opts, index: int, task_dir: str, proposal: dict[str, Any]):
    """Worker side: build one proposed task (``tasks.pipeline.build_task``) with a client of its own."""
    from dexforge.fm import get_client
    from dexforge.tasks.errors import TaskGenError
    from dexforge.tasks.library import library_context
    from dexforge.tasks.pipeline import build_task
    from dexforge.tasks.proposal import Proposal

    client = get_client(opts.llm)
    try:
        return build_task(client, index, opts, Proposal.model_validate(proposal), Path(task_dir),
                          library=library_context())
    except TaskGenError as exc:  # the task's own verdict: returned, not retried
        return exc
    finally:
        client.set_transcript(None)


def executor_build_map(executor: str, *, address: str | None = None, workers: int | None = None,
                       retries: int = 1, log: Callable[[str], None] = print):
    """A ``build_map`` for :func:`dexforge.tasks.pipeline.generate_tasks` that runs the builds on ``executor``.
    A crashed worker or an unexpected exception is retried ``retries`` times; a ``TaskGenError`` is final."""

    def build_map(opts, items) -> Iterator[tuple[int, Any]]:
        if not items:
            return
        ex = EXECUTORS.get(executor)(address=address, workers=workers, cpus_per_job=1.0)
        by_key = {str(i): (i, p, d) for i, p, d in items}
        attempts = dict.fromkeys(by_key, 0)

        def submit(key: str) -> None:
            i, p, d = by_key[key]
            attempts[key] += 1
            ex.submit(key, build_job, (opts, i, str(d), p.model_dump(mode="json")), Resources())

        try:
            for key in by_key:
                submit(key)
            while ex.pending():
                for key, ok, value in ex.poll(timeout=5.0):
                    if not ok and attempts[key] <= retries:
                        log(f"[generate] retry task {int(key) + 1}: {type(value).__name__}: {value}")
                        submit(key)
                        continue
                    yield by_key[key][0], value
        finally:
            ex.shutdown()

    return build_map
