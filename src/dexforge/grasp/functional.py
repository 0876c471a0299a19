"""Functional grasp synthesis (CoDex Eq. 2, after Frogger): maximize the min-weight metric l*(q) over the
floating LEAP hand's pose and 16 joints, subject to

* ``l*(q) >= l_min`` (force closure with margin);
* every fingertip pad on the object surface: ``s(FK_i(q)) = 0`` (pad-centre distance minus pad radius);
* no hand/object or hand/hand penetration deeper than ``penetration_margin``;
* the activation finger's contact point within ``delta_dist`` of ``p_act`` and its pad facing ``d_act``
  within ``delta_angle`` (``n_pad . d_act >= cos delta_angle``; ``d_act`` is the press direction, the
  negative surface normal, so this is the paper's ``n_pad . (-d_act)`` with ``n_pad`` the outward normal
  of the surface the pad presses on).

Solved with nlopt (``LD_SLSQP`` by default, analytic gradients from ``mj_jac`` and the LP duals) from
closed-form IK samples (:mod:`dexforge.grasp.init`); an attempt that ends infeasible is resampled.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from dexforge.grasp.config import ALGORITHMS, GraspConfig
from dexforge.grasp.hand import FINGER_ORDER, IX_JOINTS, HandObject, hand_object
from dexforge.grasp.init import sample_initial
from dexforge.grasp.metric import ferrari_canny
from dexforge.grasp.optimize import GraspProblem, optimize_attempt


@dataclass
class FunctionalGrasp:
    """One synthesized grasp (the contract the CoDex recipe reads)."""

    object_id: str
    finger: str
    """Activation finger (thumb, index, middle, ring)."""
    feasible: bool
    metric: float
    """Min-weight l* (0 when not in force closure)."""
    ferrari_canny: float
    activation_distance: float
    """Activation finger's contact point to p_act, m."""
    activation_angle: float
    """Pad facing direction to d_act, degrees."""
    seconds: float
    """Wall time for this grasp, including the failed attempts before it."""
    cpu_seconds: float
    """Process CPU time for the same span (what the grasp costs on a loaded machine)."""
    attempts: int
    """Attempts spent on this grasp (1 = first try)."""
    q: np.ndarray
    """Hand pose and joints [23]: position [3] and quaternion [4] (w, x, y, z) of the LEAP ``leap_base``
    body (the published hand base, the arm-flange mount of ``franka_leap``) in the object frame (the
    object at the origin in its rest pose), then the 16 joints in ``leap.HAND_JOINTS`` order."""
    contact_dist: np.ndarray = field(default_factory=lambda: np.zeros(4))
    """Pad-to-surface distance per finger [4] (FINGER_ORDER), m."""
    max_penetration: float = 0.0
    """Deepest hand/object penetration found by MuJoCo's collision at q, m (>= 0)."""
    table: bool = False
    """Synthesized with the support plane z = 0 as an obstacle."""

    def joints_by_name(self) -> dict[str, float]:
        """The 16 hand joints keyed by their LEAP names (``if_mcp`` ...), as the robot registry names them."""
        from dexforge.assets.robots.leap import HAND_JOINTS

        return {j: float(v) for j, v in zip(HAND_JOINTS, self.q[7:], strict=True)}

    def summary(self) -> dict:
        """The JSON fields of ``dexforge codex grasp --json``."""
        return {"feasible": bool(self.feasible), "metric": round(float(self.metric), 6),
                "activation_distance": round(float(self.activation_distance), 5),
                "activation_angle": round(float(self.activation_angle), 3), "seconds": round(float(self.seconds), 4),
                "cpu_seconds": round(float(self.cpu_seconds), 4),
                "finger": self.finger, "attempts": int(self.attempts)}

    def to_dict(self) -> dict:
        d = asdict(self)
        d["q"] = np.asarray(self.q).tolist()
        d["contact_dist"] = np.asarray(self.contact_dist).tolist()
        return d


def _finish(h: HandObject, prob: GraspProblem, x: np.ndarray, feasible: bool, seconds: tuple[float, float],
            attempts: int, cfg: GraspConfig) -> FunctionalGrasp:
    from dexforge.grasp.verify import verify_in_mujoco

    v = prob.eval(x)
    c = v["contacts"]
    qpos = h.qpos(prob.s.ref_pos, prob.s.ref_quat, x)
    q = np.concatenate([qpos[h.free_qadr:h.free_qadr + 7], x[IX_JOINTS]])
    check = verify_in_mujoco(h, q, contact_tol=cfg.contact_tol, penetration_margin=cfg.penetration_margin)
    fc = ferrari_canny(c.point, -c.normal, center=h.object_com, rho=h.rho, mu=cfg.mu, ns=cfg.ns)
    ok = feasible and check.ok
    ang = float(np.degrees(np.arccos(np.clip(v["act_cos"], -1, 1))))
    return FunctionalGrasp(object_id=h.object_id, finger=prob.s.finger, feasible=ok, metric=max(v["l"], 0.0),
                           ferrari_canny=fc, activation_distance=v["act_dist"], activation_angle=ang,
                           seconds=seconds[0], cpu_seconds=seconds[1], attempts=attempts, q=q, contact_dist=check.pad_distance,
                           max_penetration=check.max_penetration, table=h.table)


def activation_site(object_id: str) -> tuple[np.ndarray, np.ndarray]:
    """(p_act [3], d_act [3]) from the object's annotated ``activation`` / ``actuation_dir`` sites."""
    h = hand_object(object_id)
    p, _ = h.site("activation")
    _, d = h.site("actuation_dir")
    return p, d


def synthesize(object_id: str, p_act=None, d_act=None, *, num: int = 1, seed: int = 0,
               config: GraspConfig | None = None, finger: str | None = None,
               progress: Callable[[int, FunctionalGrasp], None] | None = None) -> list[FunctionalGrasp]:
    """``num`` functional grasps of ``object_id`` with a finger at ``p_act`` pressing along ``d_act``.

    Args:
        object_id: object registry id (the object sits at the origin in its rest pose, its frame).
        p_act, d_act: activation point [3] and press direction [3] in the object frame; default: the
            object's annotated ``activation`` site and the +z axis of its ``actuation_dir`` site.
        num: grasps to return (each is the first feasible attempt after the previous one, so the list is
            diverse by construction: independent random fingers, pre-shapes and rolls).
        seed: RNG seed (deterministic given the seed).
        config: tolerances and budgets.
        finger: force the activation finger (default: random per attempt, as in the paper).
        progress: called with (index, grasp) after each grasp (the CLI prints a line per grasp).

    Returns one grasp per request; a request that found no feasible grasp in ``max_attempts`` returns the
    best infeasible attempt with ``feasible=False``.
    """
    cfg = config or GraspConfig()
    if cfg.algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm '{cfg.algorithm}' not in {ALGORITHMS}")
    if finger is not None and finger not in FINGER_ORDER:
        raise ValueError(f"finger '{finger}' not in {FINGER_ORDER}")
    if num < 1:
        raise ValueError(f"num must be >= 1, got {num}")
    h = hand_object(object_id, cfg.table)
    if p_act is None or d_act is None:
        p0, d0 = activation_site(object_id)
        p_act = p0 if p_act is None else p_act
        d_act = d0 if d_act is None else d_act
    p_act = np.asarray(p_act, float).reshape(3)
    d_act = np.asarray(d_act, float).reshape(3)
    nd = np.linalg.norm(d_act)
    if not np.isfinite(nd) or nd < 1e-9:
        raise ValueError(f"d_act must be a non-zero direction, got {d_act.tolist()}")
    d_act = d_act / nd
    if not np.all(np.isfinite(p_act)):
        raise ValueError(f"p_act must be finite, got {p_act.tolist()}")
    off = h.point_distance(p_act)
    if abs(off) > cfg.max_p_act_offset:
        raise ValueError(f"p_act {np.round(p_act, 4).tolist()} is {100 * off:.1f} cm from the surface of "
                         f"'{object_id}' (object frame; accepted: {100 * cfg.max_p_act_offset:.1f} cm)")
    rng = np.random.default_rng(seed)
    out: list[FunctionalGrasp] = []
    for _ in range(num):
        t0, c0 = time.perf_counter(), time.process_time()
        fallback = None
        for attempt in range(1, cfg.max_attempts + 1):
            s = sample_initial(h, p_act, d_act, rng, finger=finger, candidates=cfg.ik_candidates,
                               max_support_nz=cfg.max_support_nz)
            prob = GraspProblem(h, s, p_act, d_act, cfg)
            x = optimize_attempt(prob, cfg)
            feasible = prob.feasible(prob.eval(x))
            if feasible:
                g = _finish(h, prob, x, True, (time.perf_counter() - t0, time.process_time() - c0), attempt, cfg)
                if g.feasible:
                    out.append(g)
                    break
            if fallback is None:
                fallback = (prob, x)
        else:
            prob, x = fallback
            out.append(_finish(h, prob, x, False, (time.perf_counter() - t0, time.process_time() - c0),
                               cfg.max_attempts, cfg))
        if progress is not None:
            progress(len(out) - 1, out[-1])
    return out


__all__ = ["ALGORITHMS", "FunctionalGrasp", "GraspConfig", "activation_site", "synthesize"]
