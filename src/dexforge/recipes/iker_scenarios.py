"""IKER's four simulation scenarios (shoe place, shoe push, book push, book reorient) and the three-step
chain, each with 10 start configurations drawn from a seeded generator; the end configuration follows from
the instruction and the start (the keypoint program computes it). Within one scenario every configuration
has the same objects, the same fixed furniture pose and the same moved object, so one policy can be trained
over all ten (the bench does).

Layout: ``franka_gripper`` at x = -0.45 facing +x; the table spans x in [-0.55, 0.45], y in [-0.6, 0.6];
objects start in the reachable band x in [-0.15, 0.3]. Held-out variants (other objects, other side, other
wording) come from :func:`held_out`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dexforge.keypoints.camera import IKER_CAMERA
from dexforge.scene.config import SceneConfig

ROBOT_BASE = (-0.45, 0.0, 0.0)
"""Robot mount (m)."""
TABLE = {"size": [1.0, 1.2], "center": [-0.05, 0.0]}
"""Table top: x in [-0.55, 0.45], y in [-0.6, 0.6]."""
NUM_CONFIGS = 10


def _yaw(a: float) -> list[float]:
    return [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]


def _scene(name: str, instruction: str, objects: list[dict], episode_steps: int = 80) -> SceneConfig:
    return SceneConfig.model_validate({
        "name": name, "instruction": instruction,
        "robot": {"name": "franka_gripper", "base_pos": list(ROBOT_BASE)},
        "table": TABLE, "objects": objects, "cameras": ["top_down", IKER_CAMERA.model_dump()],
        "sim": {"sim_hz": 120, "control_hz": 20, "episode_steps": episode_steps},
    })


def shoe_place(i: int, rng: np.random.Generator) -> SceneConfig:
    sy = float(rng.uniform(0.1, 0.28)) * (1 if i % 2 == 0 else -1)
    objs = [
        {"name": "shoe_rack", "asset": "iker/shoe_rack", "pos": [0.27, 0.0, 0.0], "fixed": True},
        {"name": "left_shoe", "asset": "iker/shoe_left", "pos": [float(rng.uniform(-0.12, -0.02)), sy, 0.0],
         "quat": _yaw(float(rng.uniform(-0.3, 0.3)))},
        {"name": "right_shoe", "asset": "iker/shoe_right", "pos": [-0.14, -sy * 1.5, 0.0],
         "quat": _yaw(float(rng.uniform(-0.3, 0.3)))},
    ]
    return _scene(f"shoe_place_{i}", "place the left shoe on the shoe rack", objs)


def shoe_push(i: int, rng: np.random.Generator) -> SceneConfig:
    x0 = float(rng.uniform(0.0, 0.12))
    y0 = float(rng.uniform(0.0, 0.15))
    gap = float(rng.uniform(0.22, 0.30))  # the pair's target spacing is 0.12 m: 10-18 cm to push
    objs = [
        {"name": "left_shoe", "asset": "iker/shoe_left", "pos": [x0, y0, 0.0], "quat": _yaw(float(rng.uniform(-0.1, 0.1)))},
        {"name": "right_shoe", "asset": "iker/shoe_right", "pos": [x0 + float(rng.uniform(-0.05, 0.05)), y0 - gap, 0.0],
         "quat": _yaw(float(rng.uniform(-0.1, 0.1)))},
    ]
    return _scene(f"shoe_push_{i}", "push the right shoe next to the left shoe to make a pair", objs)


def book_push(i: int, rng: np.random.Generator) -> SceneConfig:
    y = float(rng.uniform(-0.12, 0.12))
    if i % 2 == 0:
        xb = float(rng.uniform(0.1, 0.2))
        objs = [{"name": "blue_book", "asset": "iker/book_medium", "pos": [xb, y + 0.2, 0.0]},
                {"name": "red_book", "asset": "iker/book_small", "pos": [xb - float(rng.uniform(0.08, 0.14)), y - 0.04, 0.0]}]
        return _scene(f"book_push_{i}", "push the red book so it is aligned with the blue book", objs)
    objs = [{"name": "blue_book", "asset": "iker/book_medium", "pos": [-0.1, y + 0.3 if y < 0 else y - 0.3, 0.0]},
            {"name": "red_book", "asset": "iker/book_small", "pos": [float(rng.uniform(0.02, 0.1)), y, 0.0]}]
    return _scene(f"book_push_{i}", "push the red book to the edge of the table", objs)


def book_reorient(i: int, rng: np.random.Generator) -> SceneConfig:
    objs = [
        {"name": "shelf", "asset": "iker/shelf", "pos": [0.28, 0.0, 0.0], "fixed": True},
        {"name": "book", "asset": "iker/book_medium",
         "pos": [float(rng.uniform(-0.1, 0.0)), float(rng.uniform(-0.22, 0.22)), 0.0],
         "quat": _yaw(float(rng.uniform(-0.25, 0.25)))},
    ]
    return _scene(f"book_reorient_{i}", "stand the book upright on the shelf", objs)


def chain(i: int, rng: np.random.Generator) -> SceneConfig:
    objs = [
        {"name": "shoe_rack", "asset": "iker/shoe_rack", "pos": [0.27, 0.0, 0.0], "fixed": True},
        {"name": "shoe_box", "asset": "iker/shoe_box", "pos": [0.27, float(rng.uniform(-0.06, 0.04)), 0.12]},
        {"name": "left_shoe", "asset": "iker/shoe_left", "pos": [float(rng.uniform(-0.12, -0.04)), 0.25, 0.0],
         "quat": _yaw(float(rng.uniform(-0.3, 0.3)))},
        {"name": "right_shoe", "asset": "iker/shoe_right", "pos": [float(rng.uniform(-0.12, -0.04)), -0.25, 0.0],
         "quat": _yaw(float(rng.uniform(-0.3, 0.3)))},
    ]
    return _scene(f"chain_{i}", "place both shoes on the shoe rack", objs, episode_steps=80)


@dataclass(frozen=True)
class Scenario:
    """One benchmark scenario."""

    name: str
    make: Callable[[int, np.random.Generator], SceneConfig]
    """Config index, generator -> scene (with its instruction)."""
    paper: dict[str, float]
    """IKER Table I, simulation, VLM-generated reward: ``keypoint`` and ``pose`` success."""

    def config(self, i: int, seed: int = 0) -> SceneConfig:
        """Start configuration ``i`` (deterministic in ``seed``)."""
        return self.make(i, np.random.default_rng([seed, i, sum(map(ord, self.name))]))


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("shoe_place", shoe_place, {"keypoint": 0.778, "pose": 0.353}),
    Scenario("shoe_push", shoe_push, {"keypoint": 0.716, "pose": 0.289}),
    Scenario("book_push", book_push, {"keypoint": 0.679, "pose": 0.374}),
    Scenario("book_reorient", book_reorient, {"keypoint": 0.858, "pose": 0.265}),
)}
CHAIN = Scenario("chain", chain, {"step1": 0.8, "step2": 0.5, "step3": 0.4})
"""The three-step chain (push the box aside, place shoe 1, place shoe 2); paper: 8 / 5 / 4 of 10."""


def held_out(i: int) -> SceneConfig:
    """Held-out scenes and wordings not used by the four scenarios (tests and docs)."""
    rng = np.random.default_rng([99, i])
    if i % 3 == 0:
        objs = [{"name": "shelf", "asset": "iker/shelf", "pos": [0.28, -0.1, 0.0], "fixed": True},
                {"name": "notebook", "asset": "iker/book_large", "pos": [-0.05, 0.2, 0.0]}]
        return _scene(f"held_out_{i}", "put the notebook onto the shelf", objs)
    if i % 3 == 1:
        objs = [{"name": "shoe_box", "asset": "iker/shoe_box", "pos": [0.15, 0.1, 0.0]},
                {"name": "sneaker", "asset": "iker/shoe_right", "pos": [-0.02, -0.12, 0.0]}]
        return _scene(f"held_out_{i}", "slide the sneaker in front of the shoe box", objs)
    objs = [{"name": "left_shoe", "asset": "iker/shoe_left", "pos": [0.05, 0.3, 0.0], "quat": _yaw(float(rng.uniform(-0.2, 0.2)))},
            {"name": "blue_book", "asset": "iker/book_medium", "pos": [0.12, -0.05, 0.0]}]
    return _scene(f"held_out_{i}", "move the left shoe to the left of the blue book", objs)


def held_out_check(i: int, final_poses: dict[str, list[float]]) -> bool:
    """Whether held-out scene ``i``'s instruction holds in ``final_poses`` (name -> [x, y, z, qw, qx, qy, qz],
    as in ``metrics.json``), judged from object poses and sizes only (not from keypoint targets)."""
    from dexforge.assets.objects.iker_assets import BOOKS, SHELF_BOARD_Z, SHELF_SIZE, SHOE_BOX_SIZE, SHOE_SIZE

    p = {n: np.asarray(v, dtype=float) for n, v in final_poses.items()}
    if i % 3 == 0:  # the notebook rests on the shelf board, inside the shelf
        nb, sh = p["notebook"], p["shelf"]
        return bool(nb[2] > SHELF_BOARD_Z - 0.01 and abs(nb[0] - sh[0]) < SHELF_SIZE[0] / 2
                    and abs(nb[1] - sh[1]) < SHELF_SIZE[1] / 2)
    if i % 3 == 1:  # the sneaker is in front of (towards the robot, -x) the box and roughly in line with it
        s, b = p["sneaker"], p["shoe_box"]
        return bool(s[0] < b[0] - SHOE_BOX_SIZE[0] / 2 and abs(s[1] - b[1]) < SHOE_BOX_SIZE[1] / 2 and s[2] < 0.03)
    s, b = p["left_shoe"], p["blue_book"]  # the left shoe is to the left (+y) of the book, beside it
    return bool(s[1] > b[1] + BOOKS["book_medium"][1] / 2 and abs(s[0] - b[0]) < SHOE_SIZE[0] / 2 and s[2] < 0.03)
