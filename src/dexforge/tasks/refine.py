"""The render-and-refine loop: render 3 views, check, ask the critic, apply its directives, repeat.

Round k renders ``renders/round_<k>/<camera>.png`` of the initial state, runs every physical check,
and (while rounds remain) asks ``scene_critique`` with the images, the object names and the simulator's
measurements. The reply's directives are parsed and applied numerically; a malformed directive or one
naming an unknown object is sent back as feedback (re-ask). The loop ends when the critic answers
``none`` or after ``max_rounds`` critiques; the last round is always checked and rendered.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from dexforge.scene.config import SceneConfig
from dexforge.tasks.checks import SceneReport, run_checks
from dexforge.tasks.directives import apply_directives, parse_directives
from dexforge.tasks.errors import DirectiveError, TaskGenError

MAX_REFINE = 3
RENDER_SIZE = (320, 240)


@dataclass
class RefineResult:
    """The refined config and the per-round record (what refine.json holds)."""

    config: SceneConfig
    rounds: list[dict] = field(default_factory=list)

    @property
    def passed_before(self) -> bool:
        return bool(self.rounds and self.rounds[0]["passed"])

    @property
    def passed_after(self) -> bool:
        return bool(self.rounds and self.rounds[-1]["passed"])

    @property
    def infeasible(self) -> list[dict]:
        """The last round's failed ``feasible`` checks (stage, object, reason), empty when feasible/unchecked."""
        if not self.rounds:
            return []
        return [c for c in self.rounds[-1].get("checks", []) if c["name"] == "feasible" and not c["passed"]]

    def to_dict(self) -> dict:
        return {
            "passed_before": self.passed_before,
            "passed_after": self.passed_after,
            "num_rounds": len(self.rounds),
            "num_directives": sum(len(r.get("directives", [])) for r in self.rounds),
            "feasibility_checked": any(c["name"] == "feasible" for r in self.rounds for c in r.get("checks", [])),
            "infeasible": self.infeasible,
            "rounds": self.rounds,
        }


def _render(cfg: SceneConfig, built, out_dir: Path, size) -> list[str]:
    from dexforge.render.multiview import render_scene_views

    paths = render_scene_views(cfg, out_dir, width=size[0], height=size[1], built=built, data=built.make_data(),
                               fit=True)
    return [str(p) for p in paths.values()]


def ask_directives(client, cfg: SceneConfig, report: SceneReport, *, images, task_description: str,
                   joint_requirements: dict[str, str], round_index: int, max_attempts: int = 3,
                   targets: list[dict] | None = None):
    """(reply text, directives, new config): the critic's answer, parsed and applied; re-asks on errors."""
    names = ", ".join(o.name for o in cfg.objects)
    variables = {"task_description": task_description, "object_names": names,
                 "views": ", ".join(cfg.camera_configs()[i].name for i in range(len(cfg.cameras))),
                 "round_index": str(round_index), "measurements": report.text()}
    context = {"scene": cfg.model_dump(mode="json", exclude_none=True), "checks": report.to_dict(),
               "joint_requirements": joint_requirements, "stage_targets": targets or []}
    feedback, last = None, ""
    for attempt in range(max_attempts):
        reply = client.ask("scene_critique", variables, images=images, context=context, feedback=feedback,
                           attempt=attempt)
        last = reply.text
        try:
            directives = parse_directives(reply.text)
            new = apply_directives(cfg, directives)
            return reply.text, directives, new
        except DirectiveError as exc:
            feedback = (f"{exc}. Write one directive per line inside a ```directives block, e.g. "
                        f"'apple scale 0.5' or 'bowl move_x -0.1', using only these objects: {names}.")
    raise TaskGenError(f"the critic gave no usable directives after {max_attempts} attempts; last reply:\n{last[:1500]}")


def refine_scene(client, cfg: SceneConfig, *, task_description: str, joint_requirements: dict[str, str] | None = None,
                 renders_dir: str | Path | None = None, max_rounds: int = MAX_REFINE, render_size=RENDER_SIZE,
                 stage_targets: Callable[[SceneConfig], list[dict]] | None = None,
                 on_round: Callable[[dict], None] | None = None) -> RefineResult:
    """Run the loop; ``renders_dir`` None skips rendering (the critic then gets no images).

    ``stage_targets(cfg)`` (:func:`dexforge.tasks.feasibility.stage_targets` of the scene's stages) turns on
    the kinematic feasibility check: once a round passes every physical check, every stage target must have
    an IK solution and a collision-free plan, else the critic is asked to move or rotate the object.
    ``on_round(record)`` is called after every round (progress lines)."""
    from dexforge.errors import DexforgeError
    from dexforge.scene.builder import build_scene

    req = dict(joint_requirements or {})
    result = RefineResult(config=cfg)
    for k in range(max_rounds + 1):
        t0 = time.perf_counter()
        try:
            built = build_scene(cfg)
        except DexforgeError as exc:
            result.rounds.append({"round": k, "passed": False, "error": str(exc), "checks": [], "directives": []})
            break
        report = run_checks(cfg, joint_requirements=req, built=built)
        targets = None
        if stage_targets is not None and report.passed:  # cheap checks first: plan only a sound scene
            from dexforge.tasks.feasibility import check_feasibility

            targets = stage_targets(cfg)
            report.checks.extend(check_feasibility(cfg, targets))
        images = _render(cfg, built, Path(renders_dir) / f"round_{k}", render_size) if renders_dir else []
        rec = {"round": k, "passed": report.passed, **{k2: v for k2, v in report.summary().items() if k2 != "passed"},
               "checks": [c.to_dict() for c in report.checks], "images": [Path(p).name for p in images],
               "directives": []}
        if k == max_rounds:
            rec["seconds"] = round(time.perf_counter() - t0, 3)
            result.rounds.append(rec)
            if on_round is not None:
                on_round(rec)
            break
        text, directives, new = ask_directives(client, cfg, report, images=images, task_description=task_description,
                                               joint_requirements=req, round_index=k + 1, targets=targets)
        rec["critique"] = text
        rec["directives"] = [d.to_dict() for d in directives]
        rec["seconds"] = round(time.perf_counter() - t0, 3)
        result.rounds.append(rec)
        if on_round is not None:
            on_round(rec)
        if not directives:
            break
        cfg = new
        result.config = cfg
    return result
