"""IKER's RL task: reward terms, the VecTask contract, the heuristic grasp, the pre-push start, programs."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from dexforge.keypoints import reward as R
from dexforge.keypoints.camera import IKER_CAMERA
from dexforge.keypoints.programs import ask_keypoint_program, validate_keypoint_result
from dexforge.keypoints.proposal import propose_keypoints
from dexforge.keypoints.task import KeypointTask, TaskConfig
from dexforge.keypoints.tracking import KeypointTracker
from dexforge.learn.vec_task import VecTask, check_step_output
from dexforge.recipes.iker_scenarios import SCENARIOS
from dexforge.sandbox import SandboxRejection
from dexforge.scene.builder import build_scene


def _stage(name: str, i: int = 0):
    from dexforge.fm.client import get_client

    scene = SCENARIOS[name].config(i)
    built = build_scene(scene)
    data = built.make_data()
    kps = propose_keypoints(built, data, IKER_CAMERA.name, 640, 480)
    tr = KeypointTracker(kps)
    kp = tr.as_dict(tr.world_from_data(built, data))
    owners = dict(zip(kps.ids, kps.objects, strict=True))
    poses = {n: np.concatenate([data.xpos[o.body_id], data.xquat[o.body_id]]) for n, o in built.objects.items()}
    prog = ask_keypoint_program(get_client("heuristic", cache=False), scene.instruction, kp, owners, built, poses)
    return scene, built, kps, kp, owners, poses, prog


def test_reward_terms_values():
    kp = np.zeros((2, 3, 3))
    tg = np.zeros((1, 3, 3))
    tg[0, :, 0] = 0.1
    assert np.allclose(R.alignment(kp, tg), [0.1, 0.1])
    d = R.direction(np.zeros((2, 3)), np.array([[0.01, 0, 0], [-0.01, 0, 0]]), np.array([[1.0, 0, 0]]), 0.05)
    assert np.allclose(d, [0.2, -0.2])
    assert np.allclose(R.force(np.array([[30.0, 40.0], [1.0, 2.0]]), 60.0), [10.0, 0.0])
    assert np.allclose(R.drop(np.array([[0, 0, -0.2], [0, 0, 0.1]]), -0.05), [1, 0])
    assert np.allclose(R.combine({"a": np.ones(2), "b": np.full(2, 2.0)}, {"a": -1.0, "b": 0.5}), [0.0, 0.0])


def test_program_validation_rejects_foreign_keypoints_and_outside_workspace():
    kp = {"1": np.zeros(3), "2": np.ones(3) * 0.1, "3": np.array([0.2, 0.0, 0.0])}
    owners = {"1": "cube", "2": "cube", "3": "rack"}
    ok = validate_keypoint_result(("cube", ["1", "2"], True, {**kp, "1": np.array([0.1, 0.0, 0.05])}), kp, owners)
    assert ok.object == "cube" and ok.ids == ["1", "2"] and np.allclose(ok.targets["1"], [0.1, 0, 0.05])
    with pytest.raises(SandboxRejection, match="not on 'cube'"):
        validate_keypoint_result(("cube", ["1", "3"], True, kp), kp, owners)
    with pytest.raises(SandboxRejection, match="outside the workspace"):
        validate_keypoint_result(("cube", ["1"], True, {**kp, "1": np.array([2.0, 0, 0])}), kp, owners)
    with pytest.raises(SandboxRejection, match="not an object"):
        validate_keypoint_result(("ghost", ["1"], True, kp), kp, owners)


class _ScriptedClient:
    """A model that first moves another object's keypoint, then answers correctly."""

    def __init__(self, good: str, bad: str):
        self.replies, self.feedback = [bad, good], []

    def ask(self, prompt_id, variables, *, feedback=None, attempt=0, **kw):
        self.feedback.append(feedback)
        return SimpleNamespace(text=f"```python\n{self.replies[min(attempt, 1)]}```")


def test_bad_program_is_reasked_with_error_and_code():
    scene, built, kps, kp, owners, poses, prog = _stage("book_push", 1)
    other = next(i for i in kp if i not in prog.ids)
    bad = prog.code.replace("    return object_to_interact", f'    kp["{other}"] = kp["{other}"] + 0.05\n    return '
                            "object_to_interact")
    client = _ScriptedClient(prog.code, bad)
    got = ask_keypoint_program(client, scene.instruction, kp, owners, built, poses)
    assert client.feedback[0] is None and "only the interacted object's keypoints may change" in client.feedback[1]
    assert "Your previous code was" in client.feedback[1]
    assert got.object == prog.object and got.ids == prog.ids


def test_task_contract_grasp_carries_object():
    scene, built, kps, kp, owners, poses, prog = _stage("shoe_place", 0)
    assert prog.grasp
    task = KeypointTask(scene, kps, prog.object, prog.ids, np.array([prog.targets[i] for i in prog.ids]), True,
                        TaskConfig(num_envs=4, episode_steps=8))
    assert isinstance(task, VecTask)
    obs = task.reset()
    assert obs.shape == (4, task.num_obs) and task.num_actions == 6
    ee0, c0 = task.sim.ee_pose[:, :3].copy(), task.centre().copy()
    act = torch.zeros(4, 6)
    act[:, 0] = 1.0  # +x at 2 cm per step
    for _ in range(5):
        out = task.step(act)
        check_step_output(task, out)
    dx_ee = task.sim.ee_pose[:, 0] - ee0[:, 0]
    dx_obj = task.centre()[:, 0] - c0[:, 0]
    assert np.all(dx_ee > 0.04) and np.allclose(dx_obj, dx_ee, atol=0.01)  # the object moves with the gripper
    assert set(out[3]["terms"]) == set(task.cfg.reward.weights)


def test_push_start_is_behind_the_object():
    scene, built, kps, kp, owners, poses, prog = _stage("book_push", 1)
    assert not prog.grasp
    targets = np.array([prog.targets[i] for i in prog.ids])
    task = KeypointTask(scene, kps, prog.object, prog.ids, targets, False, TaskConfig(num_envs=3, randomize=False))
    task.reset()
    c = task.centre()
    u = targets.mean(0) - c[0]
    rel = task.sim.ee_pose[:, :3] - c
    assert np.all(rel[:, :2] @ u[:2] < 0)  # the gripper starts on the far side from the target
    assert np.all(task.sim.ee_pose[:, 2] < 0.1)  # and low, at pushing height
    assert np.all(task.distance() > 0.05)


def test_multi_config_worlds_play_their_configuration():
    scene, built, kps, kp, owners, poses, prog = _stage("book_push", 1)
    ids = prog.ids
    local = kps.local[kps.index(ids)]
    from dexforge.keypoints.pose import keypoints_at_pose

    starts, targets = [], []
    for dy in (0.0, -0.1):
        st = {n: p.copy() for n, p in poses.items() if built.objects[n].free_qpos_adr is not None}
        st[prog.object][1] += dy
        starts.append(st)
        tp = st[prog.object].copy()
        tp[0] += 0.1
        targets.append(keypoints_at_pose(local, tp))
    task = KeypointTask(scene, kps, prog.object, ids, np.array(targets), False,
                        TaskConfig(num_envs=4, randomize=False), starts=starts)
    task.reset()
    assert task.num_configs == 2 and task.config_of.tolist() == [0, 1, 0, 1]
    y = task.sim.object_pose(prog.object)[:, 1]
    assert np.allclose(y[1] - y[0], -0.1, atol=1e-6) and np.allclose(y[2], y[0])
    assert np.allclose(task.distance(), 0.1, atol=1e-6)  # each world's own target, 10 cm ahead


def test_rollout_stops_a_finished_world_where_it_is():
    """Once a world has succeeded its commanded pose is held at the EE: the lead left in the command
    (the policy kept pushing +x at full speed) does not carry the object on (without the hold: 4 cm more)."""
    scene, built, kps, kp, owners, poses, prog = _stage("shoe_place", 0)
    task = KeypointTask(scene, kps, prog.object, prog.ids, np.array([kp[i] for i in prog.ids]), True,
                        TaskConfig(num_envs=2, episode_steps=25, randomize=False, grasp_noise=0.0, grasp_yaw=0.0),
                        auto_reset=False)
    task.reset()
    task.target = task.keypoints().copy() + np.array([0.04, 0.0, 0.0])  # [N, k, 3] 4 cm ahead of the grasped object
    ee_x = []

    def push(obs):
        ee_x.append(task.sim.ee_pose[:, 0].copy())
        return np.tile([1.0, 0, 0, 0, 0, 0], (len(obs), 1))

    out = task.rollout(push)
    assert out["reached"].all()  # passed through the 5 cm ball, 5 steps inside it
    ee_x = np.array(ee_x)  # [steps, N]
    assert np.all(np.diff(ee_x[:6], axis=0) > 0.005)  # it was moving +x when it finished
    assert np.all(np.abs(ee_x[-1] - ee_x[6]) < 0.01)  # and then stayed


def test_straight_push_slides_the_thin_book_to_its_target():
    """The push start (fingertips 30 % up the 2 cm book, clear of the table) and the book's cover friction let a
    plain +x push slide it; with rubber friction on both sides of the finger it jammed (8 mm in 27 steps)."""
    scene, built, kps, kp, owners, poses, prog = _stage("book_push", 0)
    targets = np.array([prog.targets[i] for i in prog.ids])
    task = KeypointTask(scene, kps, prog.object, prog.ids, targets, False, TaskConfig(num_envs=2, randomize=False),
                        auto_reset=False)
    task.reset()
    d0 = task.distance().copy()
    assert np.all(task.sim.ee_pose[:, 2] - task.tip_drop > 0.004)  # fingertips above the table
    act = torch.zeros(2, 6)
    act[:, 0] = 0.6
    for _ in range(14):
        task.step(act)
    assert np.all(d0 > 0.1) and np.all(task.distance() < 0.05)
