"""Scene configuration: three candidate YAMLs per proposal (temperature 0.3), scored, the best kept.

The evaluator is numeric: a candidate that fails schema validation or cannot be built scores 0; a valid
one scores ``1 + 0.5 * adherence + 0.5 * fraction of physical checks passed``, where adherence is the
fraction of proposal objects present with the proposed asset (minus extras). Ties go to the lower index.
"""

from __future__ import annotations

import functools

import yaml

from dexforge.scene.config import SceneConfig
from dexforge.tasks.checks import run_checks
from dexforge.tasks.errors import TaskGenError
from dexforge.tasks.library import format_library
from dexforge.tasks.proposal import Proposal

CONFIG_TEMPERATURE = 0.3
NUM_CANDIDATES = 3

REFERENCE_SCENE = {
    "name": "put_apple_in_bowl",
    "instruction": "Put the apple into the bowl.",
    "robot": {"name": "ur10e_shadow", "base_pos": [-0.5, 0.0, 0.0]},
    "objects": [
        {"name": "bowl", "asset": "everyday/bowl", "pos": [0.05, 0.15, 0.0], "quat": [1, 0, 0, 0], "scale": 1.0},
        {"name": "apple", "asset": "everyday/apple", "pos": [0.0, -0.1, 0.0], "quat": [1, 0, 0, 0], "scale": 1.0},
        {"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.05, -0.45, 0.0], "quat": [0.92, 0, 0, 0.38],
         "scale": 1.0, "joint_state": {"door_hinge": 0.0}},
    ],
}


@functools.lru_cache(maxsize=16)
def _robot_context_cached(name: str, base_pos: tuple, base_quat: tuple) -> dict:
    from dexforge.assets.robots import ROBOTS
    from dexforge.scene.builder import build_scene
    from dexforge.scene.config import RobotConfig
    from dexforge.tasks.geometry import robot_keepout

    cfg = SceneConfig(robot=RobotConfig(name=name, base_pos=base_pos, base_quat=base_quat))
    built = build_scene(cfg)
    data = built.make_data()
    info = ROBOTS.get(name).info
    return {
        "name": name,
        "description": info.description,
        "base_pos": list(base_pos),
        "base_quat": list(base_quat),
        "palm_pos": [round(float(v), 4) for v in data.site_xpos[built.robot.palm_site_id]],
        "keepout": robot_keepout(built, data, cfg.table.top_z + 1.0),
        "joint_groups": sorted(info.joint_groups),
        "num_fingers": len(info.fingertip_sites),
        "floating": info.floating,
    }


def robot_context(name: str = "ur10e_shadow", base_pos=(-0.5, 0.0, 0.0), base_quat=(1.0, 0.0, 0.0, 0.0)) -> dict:
    """What the placement solver and the decomposer need to know about the robot (cached)."""
    return dict(_robot_context_cached(name, tuple(float(v) for v in base_pos), tuple(float(v) for v in base_quat)))


def adherence(p: Proposal, cfg: SceneConfig) -> float:
    """Fraction of proposal objects present with the proposed asset, minus 0.25 per unrequested object."""
    have = {o.name: o.asset for o in cfg.objects}
    want = {o.name: o.asset for o in p.objects}
    hit = sum(1 for n, a in want.items() if have.get(n) == a)
    extra = sum(1 for n in have if n not in want)
    return max(0.0, hit / max(len(want), 1) - 0.25 * extra)


def _parse_candidate(value, robot: dict) -> SceneConfig:
    from dexforge.scene.io import parse_scene_dict

    if not isinstance(value, dict):
        raise ValueError("the scene must be a YAML mapping")
    value = dict(value)
    value.pop("stages", None)  # decomposition writes the stages
    rb = dict(value.get("robot") or {})
    rb["name"] = robot["name"]  # the robot is the run's choice, not the model's
    rb["base_pos"] = robot["base_pos"]
    rb.setdefault("base_quat", robot.get("base_quat", [1, 0, 0, 0]))
    value["robot"] = rb
    return parse_scene_dict(value, source="scene candidate")


def configure_scene(client, proposal: Proposal, *, objects: dict[str, dict], robot: dict, seed: int,
                    num_candidates: int = NUM_CANDIDATES, temperature: float = CONFIG_TEMPERATURE,
                    max_attempts: int = 2) -> tuple[SceneConfig, dict]:
    """(best config, selection record with every candidate's validity, checks, adherence, score, reason)."""
    from dexforge.fm import FMParseError, ask_yaml
    from dexforge.tasks.propose import proposal_yaml

    req = {n: s for n, s in proposal.joint_requirements().items() if objects[proposal.asset_of(n)].get("articulated_joints")}
    context = {"proposal": proposal.model_dump(mode="json"), "objects": objects, "robot": robot,
               "table": SceneConfig().table.model_dump(mode="json"), "seed": seed, "joint_requirements": req}
    variables = {"proposal": proposal_yaml(proposal), "object_catalog": format_library(list(objects.values())),
                 "reference_yaml": yaml.safe_dump(REFERENCE_SCENE, sort_keys=False, width=100),
                 "robot_base": str(list(robot["base_pos"])), "reach_m": "0.8"}
    records, configs = [], []
    for k in range(num_candidates):
        parsed: list[SceneConfig] = []

        def _check(value, _parsed=parsed):
            _parsed[:] = [_parse_candidate(value, robot)]

        rec: dict = {"index": k}
        try:
            ask_yaml(client, "scene_config", variables, validate=_check, max_attempts=max_attempts, sample=k,
                     temperature=temperature, context=context)
        except FMParseError as exc:
            rec.update(valid=False, error=exc.reason, score=0.0)
            records.append(rec)
            configs.append(None)
            continue
        cfg = parsed[0]
        report = run_checks(cfg, joint_requirements=req)
        if report.error:
            rec.update(valid=False, error=report.error, score=0.0)
            records.append(rec)
            configs.append(None)
            continue
        frac = sum(c.passed for c in report.checks) / max(len(report.checks), 1)
        adh = adherence(proposal, cfg)
        rec.update(valid=True, checks_passed=report.passed, num_failed=len(report.failures),
                   failed=report.summary()["failed"], check_fraction=round(frac, 4), adherence=round(adh, 4),
                   score=round(1.0 + 0.5 * adh + 0.5 * frac, 4))
        records.append(rec)
        configs.append(cfg)
    best = max(range(len(records)), key=lambda i: (records[i]["score"], -i))
    if configs[best] is None:
        raise TaskGenError("no valid scene configuration among the candidates: "
                           + "; ".join(f"#{r['index']}: {r.get('error')}" for r in records))
    b = records[best]
    reason = (f"candidate {best} scores {b['score']}: valid schema, {b['check_fraction']:.0%} of physical checks "
              f"pass ({b['num_failed']} failed), adherence {b['adherence']:.2f}")
    others = [r for r in records if r["index"] != best]
    if others:
        reason += "; others: " + ", ".join(
            f"#{r['index']} {'invalid (' + str(r.get('error'))[:80] + ')' if not r['valid'] else 'score ' + str(r['score'])}"
            for r in others)
    return configs[best], {"candidates": records, "best": best, "reason": reason, "joint_requirements": req}
