"""Apply a robot's :attr:`RobotInfo.solver` settings to a spec's ``MjOption``.

``MjSpec.attach`` keeps the parent's options, so the scene builder copies the robot's solver settings onto
the scene spec with :func:`apply_solver`.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco

from dexforge.errors import AssetError

_ENUMS = {
    "integrator": (mujoco.mjtIntegrator, "mjINT_"),
    "cone": (mujoco.mjtCone, "mjCONE_"),
    "jacobian": (mujoco.mjtJacobian, "mjJAC_"),
    "solver": (mujoco.mjtSolver, "mjSOL_"),
}


def apply_solver(spec: mujoco.MjSpec, solver: Mapping[str, float | str]) -> None:
    """Set ``spec.option.<key> = value`` for each entry; enum options accept their MJCF names
    (``integrator: implicitfast``, ``cone: elliptic``, ``solver: newton``)."""
    for key, value in solver.items():
        if key in _ENUMS:
            enum, prefix = _ENUMS[key]
            try:
                value = getattr(enum, prefix + str(value).upper())
            except AttributeError:
                raise AssetError(f"solver option {key}={value!r} is not a MuJoCo {key} name") from None
        if not hasattr(spec.option, key):
            raise AssetError(f"unknown MjOption field '{key}' in robot solver settings")
        setattr(spec.option, key, value)
