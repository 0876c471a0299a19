"""End-to-end generation: propose -> configure (3 candidates) -> render-and-refine -> decompose -> write.

Run directory (DESIGN.md contract)::

    DIR/config.yaml            what was run
    DIR/transcript.jsonl       every model exchange of every task
    DIR/metrics.json           pass rates before/after refinement, seconds per task, per-task rows
    DIR/<task_name>/task.yaml  scene + stages
    DIR/<task_name>/proposal.json, configure.json, refine.json, transcript.jsonl, summary.json
    DIR/<task_name>/renders/round_<k>/<camera>.png

``summary.json`` is written last: a task directory that has it is finished, and ``resume`` skips it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from dexforge.scene.config import RandomizationConfig, SceneConfig
from dexforge.tasks.configure import configure_scene, robot_context
from dexforge.tasks.decompose import decompose
from dexforge.tasks.errors import TaskGenError
from dexforge.tasks.feasibility import refined_stages, stage_targets
from dexforge.tasks.instruction import InstructionRefused
from dexforge.tasks.library import library_context
from dexforge.tasks.proposal import Proposal
from dexforge.tasks.propose import propose_from_instruction, propose_task
from dexforge.tasks.randomization import apply_default, default_randomization
from dexforge.tasks.refine import MAX_REFINE, refine_scene
from dexforge.utils.io import append_jsonl, atomic_write_json, atomic_write_text


@dataclass
class GenerateOptions:
    """Options of ``dexforge generate``."""

    out: Path
    """Run directory."""
    num: int = 1
    """Number of tasks."""
    instruction: str | None = None
    """Human instruction (every task then expands it, with a different seed)."""
    seed: int = 0
    llm: str | None = None
    """Backend spec (``heuristic`` default)."""
    max_refine: int = MAX_REFINE
    """Largest number of critique rounds per task."""
    robot: str = "ur10e_shadow"
    resume: bool = False
    render: bool = True
    """False skips the PNG renders (tests/benchmarks of the checks only)."""
    feasibility: bool = True
    """Check an IK solution and a collision-free plan to every stage target in the refine loop
    (:mod:`dexforge.tasks.feasibility`); a task that stays infeasible is reported as an error."""
    proposal_samples: int = 12
    """Independent proposals drawn per task; the most novel one (vs. the batch) is kept."""
    novelty_encoder: bool = True
    """Measure novelty with all-MiniLM-L6-v2 when the ``text`` extra is installed (else word overlap)."""
    randomization: RandomizationConfig | None = field(default_factory=default_randomization)
    """Domain randomization written into each generated task whose configured scene has none
    (:func:`~dexforge.tasks.randomization.default_randomization`: free objects +-1.5 cm / +-0.15 rad yaw,
    robot joints +-0.015 rad); ``None`` keeps the configured scene's (all zero: identical worlds)."""


@dataclass
class TaskOutcome:
    index: int
    task_dir: str
    task_name: str
    passed_before: bool
    passed_after: bool
    rounds: int
    seconds: float
    description: str = ""
    error: str | None = None
    substitutions: list[str] = field(default_factory=list)
    """Stand-ins chosen within the request (also in task.yaml and proposal.json)."""

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class RunSummary:
    out: Path
    tasks: list[TaskOutcome] = field(default_factory=list)

    def metrics(self) -> dict:
        ok = [t for t in self.tasks if t.error is None]
        n = len(self.tasks)
        return {
            "num_tasks": n,
            "num_failed_generation": n - len(ok),
            "frac_pass_before_refine": round(sum(t.passed_before for t in ok) / n, 4) if n else 0.0,
            "frac_pass_after_refine": round(sum(t.passed_after for t in ok) / n, 4) if n else 0.0,
            "mean_rounds": round(sum(t.rounds for t in ok) / max(len(ok), 1), 3),
            "seconds_per_task": round(sum(t.seconds for t in self.tasks) / max(n, 1), 3),
            "tasks": [t.to_dict() for t in self.tasks],
        }


def progress(line: str) -> None:
    """A progress line on stderr (stdout stays machine-readable under ``--json``), flushed at once."""
    import sys

    print(line, file=sys.stderr, flush=True)


def _unique_dir(out: Path, name: str, taken: set[str]) -> Path:
    cand, k = name, 2
    while cand in taken or (out / cand / "summary.json").exists():
        cand, k = f"{name}_{k}", k + 1
    return out / cand


def write_task(task_dir: Path, cfg: SceneConfig) -> Path:
    from dexforge.scene.io import save_scene

    return save_scene(cfg, task_dir / "task.yaml")


def task_seed(opts: GenerateOptions, index: int) -> int:
    return opts.seed * 100003 + index


def generate_one(client, index: int, opts: GenerateOptions, *, library: list[dict], used: list[dict],
                 taken: set[str], novelty=None) -> TaskOutcome:
    """Propose task ``index`` and build it (configure, render-and-refine, decompose, write)."""
    t0 = time.perf_counter()
    proposal, task_dir = propose_one(client, index, opts, library=library, used=used, taken=taken, novelty=novelty)
    return build_task(client, index, opts, proposal, task_dir, library=library, t0=t0)


def propose_one(client, index: int, opts: GenerateOptions, *, library: list[dict], used: list[dict],
                taken: set[str], novelty=None) -> tuple[Proposal, Path]:
    """The proposal of task ``index`` and its (new, named) task directory with ``proposal.json``. A proposal
    depends only on the earlier proposals (``used``, ``novelty``), so a batch can propose every task first and
    build them in parallel (``generate_tasks(build_map=...)``)."""
    robot = robot_context(opts.robot)
    seed = task_seed(opts, index)
    pending = opts.out / ".pending" / "transcript.jsonl"  # the proposal comes before the task dir is named
    if pending.exists():
        pending.unlink()
    client.set_transcript(pending)
    if opts.instruction:
        proposal = propose_from_instruction(client, opts.instruction, library=library, robot=robot, seed=seed)
    else:
        proposal = propose_task(client, library=library, robot=robot, seed=seed, used=used,
                                samples=opts.proposal_samples, novelty=novelty)
    task_dir = _unique_dir(opts.out, proposal.task_name, taken)
    taken.add(task_dir.name)
    task_dir.mkdir(parents=True, exist_ok=True)
    if pending.exists():
        for line in pending.read_text(encoding="utf-8").splitlines():
            if line.strip():
                append_jsonl(task_dir / "transcript.jsonl", json.loads(line))
        pending.unlink()
    client.set_transcript(task_dir / "transcript.jsonl")
    atomic_write_json(task_dir / "proposal.json", proposal.model_dump(mode="json"))
    return proposal, task_dir


def build_task(client, index: int, opts: GenerateOptions, proposal: Proposal, task_dir: Path, *,
               library: list[dict], t0: float | None = None) -> TaskOutcome:
    """Configure, render-and-refine and decompose a proposed task into ``task_dir`` (``task.yaml``,
    ``summary.json``, ...). Runs in-process or in a worker of an executor."""
    t0 = time.perf_counter() if t0 is None else t0
    robot = robot_context(opts.robot)
    seed = task_seed(opts, index)
    client.set_transcript(task_dir / "transcript.jsonl")
    by_id = {o["id"]: o for o in library}
    objects = {o.asset: by_id[o.asset] for o in proposal.objects}
    cfg, selection = configure_scene(client, proposal, objects=objects, robot=robot, seed=seed)
    atomic_write_json(task_dir / "configure.json", selection)
    for note in proposal.substitutions:  # printed as they happen: the user must see every stand-in
        progress(f"[generate] {task_dir.name}: substitution: {note}")
    cfg = cfg.model_copy(update={"name": task_dir.name, "instruction": opts.instruction or proposal.description,
                                 "description": proposal.description,
                                 "substitutions": list(proposal.substitutions)})
    def targets_of(c: SceneConfig) -> list[dict]:
        return stage_targets(decompose(client, proposal, c, objects=objects, robot=robot), articulate=True)

    result = refine_scene(client, cfg, task_description=proposal.description,
                          joint_requirements=selection["joint_requirements"],
                          renders_dir=task_dir / "renders" if opts.render else None, max_rounds=opts.max_refine,
                          stage_targets=targets_of if opts.feasibility else None,
                          on_round=lambda r: progress(
                              f"[generate] {task_dir.name}: refine round {r['round']}: "
                              + ("every check passes" if r["passed"] else "failed " + ", ".join(r.get("failed", [])))
                              + f", {len(r.get('directives', []))} directive(s), {r.get('seconds', 0):.1f} s"))
    atomic_write_json(task_dir / "refine.json", result.to_dict())
    # with the palm variants (yaw / pitch) the feasibility check needed on the final scene
    stages = refined_stages(decompose(client, proposal, result.config, objects=objects, robot=robot), result)
    final = apply_default(result.config.model_copy(update={"stages": stages}), opts.randomization)
    write_task(task_dir, final)
    out = TaskOutcome(index=index, task_dir=task_dir.name, task_name=proposal.task_name,
                      passed_before=result.passed_before, passed_after=result.passed_after,
                      rounds=len(result.rounds), seconds=round(time.perf_counter() - t0, 3),
                      description=proposal.description, substitutions=list(proposal.substitutions),
                      error=infeasible_message(task_dir, result.infeasible))
    atomic_write_json(task_dir / "summary.json", {**out.to_dict(), "template": proposal.template,
                                                  "assets": [o.asset for o in proposal.objects]})
    return out


def infeasible_message(task_dir: Path, failed: list[dict]) -> str | None:
    """The error of a task whose stage targets stay out of the arm's reach after refinement (None: fine)."""
    if not failed:
        return None
    what = "; ".join(f"{c['data'].get('stage', '?')} ({c['object']}): {c['data'].get('reason')}" for c in failed)
    return (f"kinematically infeasible after refinement: {what}. The critic found no nearby spot with a plan; "
            f"move the object closer to the robot in {task_dir / 'task.yaml'} and run `dexforge refine "
            f"{task_dir}`, or try another --seed")


def _append_transcript(run_dir: Path, task_dir: Path) -> None:
    src = task_dir / "transcript.jsonl"
    if not src.exists():
        return
    for line in src.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        row = json.loads(line)
        row["task"] = task_dir.name
        row["images"] = [f"{task_dir.name}/{p}" for p in row.get("images", [])]
        append_jsonl(run_dir / "transcript.jsonl", row)


def _load_finished(out: Path) -> dict[int, tuple[TaskOutcome, dict]]:
    done = {}
    for s in sorted(out.glob("*/summary.json")):
        d = json.loads(s.read_text(encoding="utf-8"))
        extra = {"template": d.pop("template", ""), "assets": d.pop("assets", [])}
        t = TaskOutcome(**{k: d[k] for k in TaskOutcome.__dataclass_fields__ if k in d})
        done[t.index] = (t, extra)
    return done


def generate_tasks(opts: GenerateOptions, *, client=None, on_task=None, build_map=None) -> RunSummary:
    """Generate ``opts.num`` tasks under ``opts.out`` (resuming finished ones when ``opts.resume``).

    ``build_map(opts, items)``, when given, builds the proposed tasks elsewhere (``dexforge.scale.generate`` runs
    them on a process pool or Ray): every task is proposed first, in order, with the same novelty selection as the
    sequential run, then ``build_map`` receives ``[(index, proposal, task_dir), ...]`` and yields
    ``(index, TaskOutcome | Exception)`` as builds end.
    """
    from dexforge.fm import get_client

    out = Path(opts.out)
    if out.exists() and any(out.glob("*/summary.json")) and not opts.resume:
        raise TaskGenError(f"{out} already holds generated tasks; pass --resume to continue that run or choose "
                           "another --out")
    out.mkdir(parents=True, exist_ok=True)
    cfg_doc = {"command": "generate", "num": opts.num, "instruction": opts.instruction, "seed": opts.seed,
               "llm": opts.llm or "heuristic", "max_refine": opts.max_refine, "robot": opts.robot,
               "render": opts.render,
               "randomization": None if opts.randomization is None else opts.randomization.model_dump(mode="json")}
    atomic_write_text(out / "config.yaml", yaml.safe_dump(cfg_doc, sort_keys=False))
    client = client or get_client(opts.llm)
    library = library_context()
    finished = _load_finished(out) if opts.resume else {}
    summary = RunSummary(out=out)
    used = [{"template": e["template"], "assets": e["assets"], "task_name": t.task_name, "description": t.description}
            for t, e in finished.values()]
    taken = {t.task_dir for t, _ in finished.values()}
    novelty = None
    if not opts.instruction and opts.proposal_samples > 1:
        from dexforge.tasks.novelty import NoveltyScorer

        novelty = NoveltyScorer(use_encoder=opts.novelty_encoder)
        for u in used:
            novelty.add(u["description"])
    if build_map is not None:
        return _generate_mapped(opts, client, library, finished, used, taken, novelty, summary, on_task, build_map)
    for i in range(opts.num):
        if i in finished:
            summary.tasks.append(finished[i][0])
            continue
        t0 = time.perf_counter()
        try:
            outcome = generate_one(client, i, opts, library=library, used=used, taken=taken, novelty=novelty)
        except InstructionRefused:
            raise  # the same sentence is refused for every task: stop, naming the word
        except TaskGenError as exc:
            outcome = TaskOutcome(index=i, task_dir="", task_name="", passed_before=False, passed_after=False,
                                  rounds=0, seconds=round(time.perf_counter() - t0, 3), error=str(exc))
        summary.tasks.append(outcome)
        if outcome.task_dir:
            _append_transcript(out, out / outcome.task_dir)
            s = json.loads((out / outcome.task_dir / "summary.json").read_text(encoding="utf-8"))
            used.append({"template": s.get("template", ""), "assets": s.get("assets", []),
                         "task_name": outcome.task_name, "description": outcome.description})
            if novelty is not None:
                novelty.add(outcome.description)
        summary.tasks.sort(key=lambda t: t.index)
        atomic_write_json(out / "metrics.json", {**summary.metrics(), "usage": client.usage_totals})
        if on_task is not None:
            on_task(outcome)
    client.set_transcript(None)
    atomic_write_json(out / "metrics.json", {**summary.metrics(), "usage": client.usage_totals})
    return summary


def _error_outcome(index: int, exc: BaseException, seconds: float = 0.0) -> TaskOutcome:
    return TaskOutcome(index=index, task_dir="", task_name="", passed_before=False, passed_after=False,
                       rounds=0, seconds=round(seconds, 3), error=f"{type(exc).__name__}: {exc}"
                       if not isinstance(exc, TaskGenError) else str(exc))


def _generate_mapped(opts, client, library, finished, used, taken, novelty, summary, on_task, build_map):
    """``generate_tasks`` with the builds handed to ``build_map`` (see there)."""
    out = Path(opts.out)
    items = []
    for i in range(opts.num):
        if i in finished:
            summary.tasks.append(finished[i][0])
            continue
        proposal, task_dir = propose_one(client, i, opts, library=library, used=used, taken=taken, novelty=novelty)
        used.append({"template": proposal.template, "assets": [o.asset for o in proposal.objects],
                     "task_name": proposal.task_name, "description": proposal.description})
        if novelty is not None:
            novelty.add(proposal.description)
        items.append((i, proposal, task_dir))
        progress(f"[generate] proposed {i + 1}/{opts.num}: {task_dir.name}")
    client.set_transcript(None)
    for i, res in build_map(opts, items):
        outcome = res if isinstance(res, TaskOutcome) else _error_outcome(i, res)
        summary.tasks.append(outcome)
        if outcome.task_dir:
            _append_transcript(out, out / outcome.task_dir)
        summary.tasks.sort(key=lambda t: t.index)
        atomic_write_json(out / "metrics.json", {**summary.metrics(), "usage": client.usage_totals})
        if on_task is not None:
            on_task(outcome)
    atomic_write_json(out / "metrics.json", {**summary.metrics(), "usage": client.usage_totals})
    return summary


def load_task(task_dir: Path) -> tuple[SceneConfig, Proposal | None]:
    from dexforge.scene.io import load_scene

    cfg = load_scene(task_dir / "task.yaml")
    p = task_dir / "proposal.json"
    prop = Proposal.model_validate(json.loads(p.read_text(encoding="utf-8"))) if p.exists() else None
    return cfg, prop


def joint_requirements_for(cfg: SceneConfig, proposal: Proposal | None) -> dict[str, str]:
    """From the proposal's steps, else from stage instructions ('open the cabinet door' -> closed)."""
    from dexforge.assets.objects import OBJECTS

    art = {o.name for o in cfg.objects if o.asset in OBJECTS and OBJECTS.get(o.asset).info.joints}
    if proposal is not None:
        return {k: v for k, v in proposal.joint_requirements().items() if k in art}
    req: dict[str, str] = {}
    for st in cfg.stages:
        words = st.instruction.lower()
        for name in art:
            if name.replace("_", " ") in words or name in words:
                if any(w in words for w in ("open", "pull")):
                    req.setdefault(name, "closed")
                elif any(w in words for w in ("close", "shut", "push")):
                    req.setdefault(name, "open")
    return req


def refine_task_dir(task_dir: str | Path, *, llm: str | None = None, max_refine: int = MAX_REFINE,
                    client=None, render: bool = True) -> dict:
    """``dexforge refine``: re-run the loop on TASK_DIR/task.yaml; keep the original as task.orig.yaml."""
    from dexforge.fm import get_client

    task_dir = Path(task_dir)
    if not (task_dir / "task.yaml").is_file():
        raise TaskGenError(f"{task_dir} has no task.yaml (expected a directory written by `dexforge generate`)")
    cfg, prop = load_task(task_dir)
    client = client or get_client(llm, transcript=task_dir / "transcript.jsonl")
    original = (task_dir / "task.yaml").read_text(encoding="utf-8")
    if not (task_dir / "task.orig.yaml").exists():
        atomic_write_text(task_dir / "task.orig.yaml", original)
    req = joint_requirements_for(cfg, prop)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    renders = task_dir / "renders" / f"refine_{stamp}" if render else None
    desc = prop.description if prop else (cfg.instruction or cfg.name)
    result = refine_scene(client, cfg, task_description=desc, joint_requirements=req, renders_dir=renders,
                          max_rounds=max_refine, stage_targets=(lambda c: stage_targets(c.stages, articulate=True)) if cfg.stages else None)
    final = result.config.model_copy(update={"stages": refined_stages(cfg.stages, result)})
    write_task(task_dir, final)
    record = {**result.to_dict(), "renders": str(renders.relative_to(task_dir)) if renders else None,
              "joint_requirements": req}
    hist = task_dir / "refine.json"
    prev = json.loads(hist.read_text(encoding="utf-8")) if hist.exists() else {}
    runs = prev.get("reruns", []) + [record]
    atomic_write_json(hist, {**prev, "reruns": runs} if prev else {**record, "reruns": [record]})
    return record
