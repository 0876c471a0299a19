"""Compatibility shim for gymnasium-robotics' Shadow-hand envs on mujoco >= 3.12.

``gymnasium_robotics.utils.mujoco_utils.get_joint_qpos`` / ``get_joint_qvel`` assert
``model.jnt_type[i] in (mjtJoint.mjJNT_HINGE, mjtJoint.mjJNT_SLIDE)``; newer mujoco returns plain
integers from ``jnt_type`` and enum members no longer compare equal inside a tuple ``in`` test, so every
Shadow-hand env (``HandManipulateBlockRotateZ`` included) fails on reset. We replace those two helpers
with versions that compare integer codes. The shim is idempotent, patches module attributes only (no
fork, no file edits) and must run before the env is made (``make_env`` does this)."""

from __future__ import annotations

_APPLIED = False


def apply_shadow_hand_shim() -> bool:
    """Patch the gymnasium-robotics joint helpers in place; returns True once applied."""
    global _APPLIED
    if _APPLIED:
        return True
    import sys

    import mujoco
    from gymnasium_robotics.utils import mujoco_utils

    free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)

    def _ndim(jtype: int, free_dim: int) -> int:
        if jtype == free:
            return free_dim
        if jtype == ball:
            return 4 if free_dim == 7 else 3
        if jtype not in (hinge, slide):
            raise ValueError(f"unsupported joint type code {jtype}")
        return 1

    def get_joint_qpos(model, data, name):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid == -1:
            raise KeyError(f"joint '{name}' is not part of the model")
        adr = model.jnt_qposadr[jid]
        return data.qpos[adr : adr + _ndim(int(model.jnt_type[jid]), 7)].copy()

    def get_joint_qvel(model, data, name):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid == -1:
            raise KeyError(f"joint '{name}' is not part of the model")
        adr = model.jnt_dofadr[jid]
        return data.qvel[adr : adr + _ndim(int(model.jnt_type[jid]), 6)].copy()

    patches = {"get_joint_qpos": get_joint_qpos, "get_joint_qvel": get_joint_qvel}
    for attr, fn in patches.items():
        setattr(mujoco_utils, attr, fn)
    # modules that did ``from ...mujoco_utils import name`` hold their own reference
    for modname, mod in list(sys.modules.items()):
        if modname.startswith("gymnasium_robotics") and mod is not None and mod is not mujoco_utils:
            for attr, fn in patches.items():
                if hasattr(mod, attr):
                    setattr(mod, attr, fn)
    _APPLIED = True
    return True
