"""Output checks for generated functions: shapes, dtypes, finite values, contract-specific rules.

Every failure raises :class:`SandboxRejection` (stage "check") with a reason a model can act on.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import Any

from dexforge.sandbox.errors import SandboxRejection


def _fail(msg: str) -> None:
    raise SandboxRejection(msg, stage="check")


def as_numpy(x: Any, name: str = "value"):
    """numpy/torch/list/scalar -> ndarray (detached); refuses other types."""
    import numpy as np

    torch = sys.modules.get("torch")  # never import torch just to check (slow, and limits are on)
    if torch is not None and isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    if isinstance(x, (np.ndarray, np.generic, list, tuple, int, float, bool)):
        a = np.asarray(x)
        if a.dtype == object:
            _fail(f"{name} must be numeric, got an object array")
        return a
    _fail(f"{name} must be an array or tensor, got {type(x).__name__}")


def check_shape(x: Any, shape: Sequence[int | None], name: str = "value"):
    """``shape`` entries of None match any size. Returns the ndarray."""
    a = as_numpy(x, name)
    want = tuple(shape)
    ok = a.ndim == len(want) and all(w is None or w == s for w, s in zip(want, a.shape, strict=False))
    if not ok:
        pretty = "[" + ", ".join("*" if w is None else str(w) for w in want) + "]"
        _fail(f"{name} must have shape {pretty}, got {list(a.shape)}")
    return a


def check_finite(x: Any, name: str = "value"):
    import numpy as np

    a = as_numpy(x, name)
    if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
        bad = int(np.size(a) - np.count_nonzero(np.isfinite(a)))
        _fail(f"{name} has {bad} non-finite value(s) (NaN/inf); guard divisions and norms with a small epsilon")
    return a


def check_dtype(x: Any, kind: str, name: str = "value"):
    """kind: "bool", "float" (float or int accepted), "int"."""
    a = as_numpy(x, name)
    k = a.dtype.kind
    ok = {"bool": k == "b", "float": k in "fiu", "int": k in "iu"}.get(kind)
    if ok is None:
        raise ValueError(f"unknown dtype kind {kind!r}")
    if not ok:
        _fail(f"{name} must be {kind}, got dtype {a.dtype}")
    return a


def check_outputs(value: Any, *, shape: Sequence[int | None] | None = None, dtype: str | None = None,
                  finite: bool = True, name: str = "value"):
    """One-call helper: shape, dtype, finiteness. Returns the ndarray."""
    a = as_numpy(value, name)
    if shape is not None:
        check_shape(a, shape, name)
    if dtype is not None:
        check_dtype(a, dtype, name)
    if finite:
        check_finite(a, name)
    return a


# -- contract checks (used by trial runs; signature: check(result, *args)) -----------------------------

def check_reward(result: Any, env: Any, action: Any = None) -> None:
    n = int(env.num_envs)
    if not (isinstance(result, tuple) and len(result) == 2):
        _fail("compute_dense_reward must return a tuple (total, terms): total [N] and a dict of [N] terms; "
              f"got {type(result).__name__}")
    total, terms = result
    check_outputs(total, shape=(n,), dtype="float", name="total reward")
    if not isinstance(terms, Mapping):
        _fail(f"the second value (terms) must be a dict of name -> [N] arrays, got {type(terms).__name__}")
    if not terms:
        _fail("terms is empty; return the reward components, e.g. {'reach': r_reach, 'lift': r_lift}")
    for k, v in terms.items():
        if not isinstance(k, str):
            _fail(f"term names must be strings, got {k!r}")
        check_outputs(v, shape=(n,), dtype="float", name=f"terms[{k!r}]")


def check_success(result: Any, env: Any) -> None:
    import numpy as np

    n = int(env.num_envs)
    if not isinstance(result, Mapping) or not {"success", "fail"} <= set(result):
        _fail('evaluate must return a dict with keys "success" and "fail" (boolean [N] each)')
    s = check_outputs(result["success"], shape=(n,), dtype="bool", name='"success"')
    f = check_outputs(result["fail"], shape=(n,), dtype="bool", name='"fail"')
    both = np.flatnonzero(s & f)
    if both.size:
        _fail(f'"success" and "fail" are both true for env(s) {both.tolist()}; enforce success = success & ~fail')


def check_obs(result: Any, env: Any) -> None:
    n = int(env.num_envs)
    if not isinstance(result, Mapping) or not result:
        _fail("obs_extra must return a non-empty dict of name -> [N, D] arrays")
    for k, v in result.items():
        check_outputs(v, shape=(n, None), dtype="float", name=f"obs_extra[{k!r}]")


def check_keypoint(result: Any, keypoints: Any, *, original: Mapping[str, Any] | None = None) -> None:
    """IKER contract: ``None`` (task done) or (object, indices, grasp_mode, coordinates)."""
    import numpy as np

    if result is None:
        return
    if not (isinstance(result, tuple) and len(result) == 4):
        _fail("get_interaction_data must return (object_to_interact, keypoint_indices_to_interact, grasp_mode, "
              f"keypoint_coordinates), or None when done; got {type(result).__name__}"
              + (f" of length {len(result)}" if isinstance(result, tuple) else ""))
    obj, idx, grasp, coords = result
    if not isinstance(obj, (str, int)):
        _fail(f"object_to_interact must be a name (string), got {type(obj).__name__}")
    if isinstance(idx, (str, int)):
        idx = [idx]
    if not isinstance(idx, (list, tuple)) or not idx:
        _fail("keypoint_indices_to_interact must be a non-empty list of keypoint ids")
    if not isinstance(grasp, (bool, np.bool_)) and grasp not in (0, 1):
        _fail(f"grasp_mode must be True (grasp) or False (push), got {grasp!r}")
    if not isinstance(coords, Mapping):
        _fail(f"keypoint_coordinates must be the dict of id -> [x, y, z], got {type(coords).__name__}")
    base = original if original is not None else keypoints
    ids = {str(k) for k in base}
    for i in idx:
        if str(i) not in ids:
            _fail(f"keypoint id {i!r} in keypoint_indices_to_interact does not exist (ids: {sorted(ids, key=_num)})")
    missing = ids - {str(k) for k in coords}
    if missing:
        _fail(f"keypoint_coordinates lost keypoint(s) {sorted(missing, key=_num)}; return every keypoint")
    moving = {str(i) for i in idx}
    for k, v in coords.items():
        a = check_outputs(v, shape=(3,), dtype="float", name=f"keypoint_coordinates[{k!r}]")
        if original is not None and str(k) in original and str(k) not in moving:
            if not np.allclose(a, np.asarray(original[str(k)], dtype=float), atol=1e-9):
                _fail(f"keypoint {k!r} moved but is not in keypoint_indices_to_interact; only the interacted "
                      "object's keypoints may change")


def check_pose(result: Any, poses: Any, *, original: Mapping[str, Any] | None = None) -> None:
    if not (isinstance(result, tuple) and len(result) == 3):
        _fail("get_final_poses must return (object_to_interact, grasp_mode, object_poses)")
    obj, grasp, out = result
    if not isinstance(out, Mapping):
        _fail("object_poses must be the dict of label -> [x, y, z, roll, pitch, yaw]")
    base = original if original is not None else poses
    if str(obj) not in {str(k) for k in base}:
        _fail(f"object_to_interact {obj!r} is not one of the labels {sorted(map(str, base), key=_num)}")
    for k, v in out.items():
        check_outputs(v, shape=(6,), dtype="float", name=f"object_poses[{k!r}]")


def check_guidance(result: Any, traj: Any, ctx: Any = None) -> None:
    import torch

    b = int(traj.shape[0])
    if not isinstance(result, torch.Tensor):
        _fail(f"guidance_energy must return a torch tensor [B], got {type(result).__name__}")
    check_outputs(result, shape=(b,), dtype="float", name="energy")
    if not result.requires_grad:
        _fail("energy does not depend differentiably on traj (requires_grad is False); avoid .detach(), "
              ".item(), .numpy() and non-differentiable ops on the path to the result")
    traj.grad = None
    result.sum().backward()
    g = traj.grad
    if g is None:
        _fail("no gradient reached traj; build the energy from traj with torch operations")
    check_finite(g, "gradient of energy w.r.t. traj")
    if float(g.abs().sum()) == 0.0:
        _fail("the gradient of energy w.r.t. traj is zero everywhere; the energy cannot guide sampling")


def _num(s: str):
    return (0, int(s)) if str(s).isdigit() else (1, str(s))
