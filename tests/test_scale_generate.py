"""``generate --num N --executor``: proposals in order on the driver, builds on workers, the same tasks."""

from __future__ import annotations

import json

from dexforge.scale.generate import executor_build_map
from dexforge.tasks.pipeline import GenerateOptions, generate_tasks


def _tasks(out):
    return {p.parent.name: p.read_text() for p in sorted(out.glob("*/task.yaml"))}


def test_parallel_generation_builds_the_same_tasks_as_the_sequential_run(tmp_path):
    kw = dict(num=2, seed=3, render=False, proposal_samples=3, novelty_encoder=False)
    seq = generate_tasks(GenerateOptions(out=tmp_path / "seq", **kw))
    logs: list[str] = []
    par = generate_tasks(GenerateOptions(out=tmp_path / "par", **kw),
                         build_map=executor_build_map("local", workers=2, log=logs.append))
    assert [t.task_dir for t in par.tasks] == [t.task_dir for t in seq.tasks]
    assert [t.index for t in par.tasks] == [0, 1] and all(t.error is None for t in par.tasks)
    a, b = _tasks(tmp_path / "seq"), _tasks(tmp_path / "par")
    assert len(a) == 2 and a == b  # identical scenes, stages and randomization
    m = json.loads((tmp_path / "par" / "metrics.json").read_text())
    assert m["num_tasks"] == 2
    # the run's transcript holds every task's exchanges, proposal and build alike
    rows = [json.loads(line) for line in (tmp_path / "par" / "transcript.jsonl").read_text().splitlines()]
    assert {r["task"] for r in rows} == set(a)
    assert {r["prompt_id"] for r in rows} >= {"task_propose", "scene_config"}
