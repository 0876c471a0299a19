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
from dataclasses import asdict, dataclass, field

import numpy as np

from dexforge.grasp.hand import (
    FINGER_ORDER,
    IX_JOINTS,
    IX_ROT,
    NX,
    HandObject,
    hand_object,
    so3_right_jacobian,
)
from dexforge.grasp.init import InitialSample, sample_initial
from dexforge.grasp.metric import (
    DEFAULT_MU,
    DEFAULT_NS,
    cone_edges_jacobian,
    cross3,
    ferrari_canny,
    min_weight_lp,
    primitive_wrenches,
)

ALGORITHMS = ("LD_SLSQP", "LD_MMA", "LN_COBYLA")
"""nlopt algorithms the synthesizer accepts (measured against each other in ``bench/bench_grasp.py``)."""


@dataclass(frozen=True)
class GraspConfig:
    """Tolerances and budgets of the functional grasp optimization."""

    l_min: float = 1e-3
    """Minimum min-weight metric (l* <= 1/16 for 4 contacts x 4 cone edges)."""
    delta_dist: float = 0.006
    """Activation contact to p_act, m (the bar is 1 cm)."""
    delta_angle_deg: float = 20.0
    """Pad facing direction to d_act, degrees."""
    contact_tol: float = 1.5e-3
    """|pad distance| accepted as touching, m."""
    penetration_margin: float = 2e-3
    """Deepest accepted hand/object (and hand/hand) penetration, m."""
    mu: float = DEFAULT_MU
    """Friction coefficient of the metric's cones."""
    ns: int = DEFAULT_NS
    """Edges per friction cone."""
    algorithm: str = "LD_SLSQP"
    """nlopt algorithm (one of :data:`ALGORITHMS`)."""
    max_evals: int = 60
    """Objective evaluations per attempt."""
    ik_candidates: int = 12
    """(pre-shape, roll) candidates the IK sampler solves per attempt (the best one is kept)."""
    settle_iters: int = 25
    """Damped-least-squares iterations that project the IK sample onto the constraints before nlopt."""
    settle_reject: float = 0.005
    """Resample without running nlopt when the settled sample still violates a constraint by more (m)."""
    polish_evals: int = 10
    """Evaluations nlopt may spend raising l* after its first feasible point."""
    stall_evals: int = 15
    """Abandon an attempt whose merit (violation / contact_tol + l* shortfall / l_min) has not improved by
    3 % in this many evaluations before any feasible point."""
    max_attempts: int = 30
    """Attempts (resampled q0) per requested grasp before giving up on it."""
    table: bool = False
    """Keep the hand above the support plane z = 0 the object stands on (an obstacle, not a contact)."""
    pos_bound: float = 0.05
    """Hand translation box around the IK sample, m."""
    rot_bound: float = 0.6
    """Hand rotation-vector box around the IK sample, rad."""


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


class _Problem:
    """Values and gradients of the objective and constraints at one x (cached: nlopt asks for each)."""

    def __init__(self, h: HandObject, s: InitialSample, p_act, d_act, cfg: GraspConfig):
        self.h, self.s, self.cfg = h, s, cfg
        self.p_act, self.d_act = np.asarray(p_act, float), np.asarray(d_act, float)
        self.k_act = FINGER_ORDER.index(s.finger)
        self._key = None
        self.cos_angle = float(np.cos(np.radians(cfg.delta_angle_deg)))
        self.evals = 0

    def eval(self, x: np.ndarray, *, metric: bool = True) -> dict:
        """Values and gradients at x; ``metric=False`` (the settle) skips l* and the surface Hessian."""
        key = (x.tobytes(), metric)
        if key == self._key:
            return self._val
        self.evals += 1
        h, cfg = self.h, self.cfg
        h.set_qpos(h.qpos(self.s.ref_pos, self.s.ref_quat, x))
        Jr = so3_right_jacobian(x[IX_ROT])
        c = h.contacts(Jr, hessian=metric)
        pen, pen_grad = h.penetration(Jr)
        if metric:
            # metric: inward normals = -outward; W [6, 16]
            W = primitive_wrenches(c.point, -c.normal, center=h.object_com, rho=h.rho, mu=cfg.mu, ns=cfg.ns)
            lp = min_weight_lp(W)
            lval = lp.value
            grad_l = self._metric_grad(lp, c, W) if lp.value > -1 else np.zeros(NX)
        else:
            lval, grad_l = -np.inf, np.zeros(NX)
        k = self.k_act
        e = c.point[k] - self.p_act
        val = {
            "l": lval, "grad_l": grad_l,
            "contact": c.dist.copy(), "grad_contact": np.einsum("ki,kix->kx", c.normal, c.jac_centre),
            "pen": pen, "grad_pen": pen_grad,
            "act_dist": float(np.linalg.norm(e)), "act_sq": float(e @ e), "grad_act_sq": 2 * e @ c.jac_point[k],
            "act_cos": float(c.pad_dir[k] @ self.d_act), "grad_act_cos": self.d_act @ c.jac_pad_dir[k],
            "contacts": c,
        }
        self._key, self._val = key, val
        return val

    def _metric_grad(self, lp, c, W) -> np.ndarray:
        """dl*/dx = sum_kj (dl*/dW_kj) dW_kj/dx with W from contact points and normals."""
        cfg, h = self.cfg, self.h
        G = lp.grad_w  # [6, m]
        m = W.shape[1]
        ns = cfg.ns
        Gf = G[:3].T.reshape(4, ns, 3)  # [4, ns, 3] dl/df
        Gt = G[3:].T.reshape(4, ns, 3) / h.rho  # [4, ns, 3] dl/d(arm x f)
        f = W[:3].T.reshape(4, ns, 3)  # [4, ns, 3]
        arm = c.point - h.object_com  # [4, 3]
        # d(arm x f) = d arm x f + arm x df;  a.(d arm x f) = d arm.(f x a);  a.(arm x df) = df.(a x arm)
        g_arm = cross3(f, Gt).sum(axis=1)  # [4, 3] dl/d arm
        g_f = Gf + cross3(Gt, arm[:, None, :])  # [4, ns, 3] dl/df total
        # f_kj = F(n_in_k) with n_in = -n_out; the tangent frame turns with the normal
        Df = cone_edges_jacobian(-c.normal, cfg.mu, ns)  # [4, ns, 3, 3]
        g_n = -np.einsum("kjc,kjcd->kd", g_f, Df)  # [4, 3] dl/d(outward normal)
        assert m == 4 * ns
        return np.einsum("kc,kcx->x", g_arm, c.jac_point) + np.einsum("kc,kcx->x", g_n, c.jac_normal)

    def feasible(self, v: dict) -> bool:
        """All constraints met at an evaluation made with ``metric=True``."""
        cfg = self.cfg
        return bool(v["l"] >= cfg.l_min and np.all(np.abs(v["contact"]) <= cfg.contact_tol)
                    and np.all(v["pen"] >= -cfg.penetration_margin - 1e-4) and v["act_dist"] <= cfg.delta_dist
                    and v["act_cos"] >= self.cos_angle - 1e-6)


def _bounds(h: HandObject, s: InitialSample, cfg: GraspConfig) -> tuple[np.ndarray, np.ndarray]:
    lo = np.concatenate([s.x0[:3] - cfg.pos_bound, np.full(3, -cfg.rot_bound), h.joint_range[:, 0]])
    hi = np.concatenate([s.x0[:3] + cfg.pos_bound, np.full(3, cfg.rot_bound), h.joint_range[:, 1]])
    return lo, hi


def _settle_residual(prob: _Problem, x: np.ndarray, cfg: GraspConfig, cos_half: float):
    v = prob.eval(x, metric=False)
    c = v["contacts"]
    k = prob.k_act
    pen_res = np.minimum(v["pen"] + 0.5 * cfg.penetration_margin, 0.0)  # [H]
    al = v["act_cos"] - cos_half
    r = np.concatenate([v["contact"], pen_res, c.point[k] - prob.p_act, [ALIGN_SCALE * min(al, 0.0)]])
    J = np.vstack([v["grad_contact"], v["grad_pen"] * (pen_res < 0)[:, None], c.jac_point[k],
                   ALIGN_SCALE * (al < 0) * v["grad_act_cos"][None]])
    return v, r, J


def settle(prob: _Problem, x: np.ndarray, cfg: GraspConfig) -> np.ndarray:
    """Levenberg–Marquardt on the constraint residuals (the IK half of the initialization): pads onto the
    surface, penetrations out, the activation contact onto p_act and its pad towards d_act.

    Residuals (m): pad distances [4]; penetration beyond half the margin [H] (active ones); activation
    contact - p_act [3]; ``ALIGN_SCALE * (u . d_act - cos(delta_angle / 2))`` when negative [1]. A step is
    kept only if it lowers |r| (else the damping grows); steps are capped at ``SETTLE_MAX_STEP``.
    """
    lo, hi = _bounds(prob.h, prob.s, cfg)
    cos_half = float(np.cos(np.radians(cfg.delta_angle_deg / 2)))
    x = np.clip(x, lo, hi)
    v, r, J = _settle_residual(prob, x, cfg, cos_half)
    lam = SETTLE_DAMPING
    for _ in range(cfg.settle_iters):
        if _geometric_ok(v, prob, cfg):
            break
        dx = np.linalg.solve(J.T @ J + lam * np.eye(NX), -J.T @ r)
        dx = np.clip(dx, -SETTLE_MAX_STEP, SETTLE_MAX_STEP)
        x_new = np.clip(x + dx, lo, hi)
        v_new, r_new, J_new = _settle_residual(prob, x_new, cfg, cos_half)
        if r_new @ r_new < r @ r:
            x, v, r, J = x_new, v_new, r_new, J_new
            lam = max(lam / 3, 1e-7)
        else:
            lam *= 5
    return x


SETTLE_MAX_STEP = np.array([0.005] * 3 + [0.08] * 3 + [0.15] * 16)
"""Largest settle step per variable: 5 mm, 0.08 rad of hand rotation, 0.15 rad per joint."""
ALIGN_SCALE = 0.05
"""Metres per unit of (cos) misalignment in the settle residual."""
SETTLE_DAMPING = 1e-4
"""Levenberg damping of the settle step (m^2)."""


def _geometric_ok(v: dict, prob: _Problem, cfg: GraspConfig) -> bool:
    return bool(np.all(np.abs(v["contact"]) <= cfg.contact_tol) and np.all(v["pen"] >= -cfg.penetration_margin)
                and v["act_dist"] <= cfg.delta_dist and v["act_cos"] >= prob.cos_angle)


def _violation(v: dict, prob: _Problem, cfg: GraspConfig) -> float:
    """Largest geometric constraint violation (m; alignment as ALIGN_SCALE * cos gap)."""
    return float(max(np.abs(v["contact"]).max(), -v["pen"].min() - cfg.penetration_margin,
                     v["act_dist"] - cfg.delta_dist, ALIGN_SCALE * (prob.cos_angle - v["act_cos"]), 0.0))


def _optimize(prob: _Problem, cfg: GraspConfig) -> np.ndarray:
    """Settle, then nlopt; returns the best feasible x seen (or the settled x when none was)."""
    import nlopt

    h, s = prob.h, prob.s
    lo, hi = _bounds(h, s, cfg)
    x_start = settle(prob, s.x0, cfg) if cfg.settle_iters else s.x0
    best = {"x": x_start.copy(), "feasible": False, "l": -np.inf, "first": None}
    prob.status = "settled"
    v0 = prob.eval(x_start)
    if prob.feasible(v0):
        best.update(feasible=True, l=v0["l"], first=prob.evals)
    if _violation(v0, prob, cfg) > cfg.settle_reject:
        prob.status = "rejected after settle"
        return best["x"]
    S = X_SCALE  # nlopt works on z = x / S (unit-sized moves in every coordinate)
    opt = nlopt.opt(getattr(nlopt, cfg.algorithm), NX)
    opt.set_lower_bounds(lo / S)
    opt.set_upper_bounds(hi / S)

    stall = {"merit": np.inf, "at": prob.evals}

    def objective(z, grad):
        x = z * S
        v = prob.eval(x)
        merit = _violation(v, prob, cfg) / cfg.contact_tol + max(cfg.l_min - v["l"], 0.0) / cfg.l_min
        if merit < 0.97 * stall["merit"]:
            stall.update(merit=merit, at=prob.evals)
        elif best["first"] is None and prob.evals - stall["at"] >= cfg.stall_evals:
            opt.force_stop()  # no progress towards feasibility: resample instead
        if prob.feasible(v) and v["l"] > best["l"]:
            best.update(x=x.copy(), feasible=True, l=v["l"])
            if best["first"] is None:
                best["first"] = prob.evals
        if grad.size:
            grad[:] = L_SCALE * v["grad_l"] * S
        if best["first"] is not None and prob.evals - best["first"] >= cfg.polish_evals:
            opt.force_stop()
        return L_SCALE * v["l"]

    two_sided = cfg.algorithm == "LD_MMA"  # MMA takes inequalities only: |d| <= tol as two of them
    tol = 0.5 * cfg.contact_tol

    def eq_contact(result, z, grad):
        v = prob.eval(z * S)
        result[:] = C_SCALE * v["contact"]
        if grad.size:
            grad[:] = C_SCALE * v["grad_contact"] * S

    n_pen = h.hand_geoms.size
    n_extra = 8 if two_sided else 0
    act_r = 0.8 * cfg.delta_dist

    def ineq(result, z, grad):
        v = prob.eval(z * S)
        result[0] = L_SCALE * (cfg.l_min - v["l"])
        result[1] = C_SCALE * (v["act_sq"] - act_r**2) / (2 * act_r)  # ~ metres near the boundary
        result[2] = C_SCALE * ALIGN_SCALE * (prob.cos_angle - v["act_cos"])
        result[3:3 + n_pen] = C_SCALE * (-v["pen"] - cfg.penetration_margin)
        if two_sided:
            result[3 + n_pen:] = C_SCALE * np.concatenate([v["contact"] - tol, -v["contact"] - tol])
        if grad.size:
            grad[0] = -L_SCALE * v["grad_l"] * S
            grad[1] = C_SCALE * v["grad_act_sq"] / (2 * act_r) * S
            grad[2] = -C_SCALE * ALIGN_SCALE * v["grad_act_cos"] * S
            grad[3:3 + n_pen] = -C_SCALE * v["grad_pen"] * S
            if two_sided:
                grad[3 + n_pen:] = C_SCALE * np.vstack([v["grad_contact"], -v["grad_contact"]]) * S

    opt.set_max_objective(objective)
    if not two_sided:
        opt.add_equality_mconstraint(eq_contact, np.full(4, C_SCALE * tol))
    opt.add_inequality_mconstraint(ineq, np.full(3 + n_pen + n_extra, 1e-4))
    opt.set_maxeval(cfg.max_evals)
    opt.set_xtol_abs(1e-4)
    try:
        opt.optimize(np.clip(x_start, lo, hi) / S)
        prob.status = f"nlopt {opt.last_optimize_result()}"
    except (nlopt.ForcedStop, nlopt.RoundoffLimited, nlopt.exception, RuntimeError, ValueError) as exc:
        prob.status = type(exc).__name__  # the best feasible point seen so far is kept
    return best["x"]


X_SCALE = np.array([0.01] * 3 + [0.1] * 3 + [0.1] * 16)
"""Decision-variable scale for nlopt: 1 cm of hand translation, 0.1 rad of rotation or joint angle."""
C_SCALE = 100.0
"""Geometric constraints in cm for nlopt."""
L_SCALE = 10.0
"""The objective and the l* >= l_min constraint in units of 0.1 l*."""


def _finish(h: HandObject, prob: _Problem, x: np.ndarray, feasible: bool, seconds: tuple[float, float],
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
               config: GraspConfig | None = None, finger: str | None = None) -> list[FunctionalGrasp]:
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
    rng = np.random.default_rng(seed)
    out: list[FunctionalGrasp] = []
    for _ in range(num):
        t0, c0 = time.perf_counter(), time.process_time()
        fallback = None
        for attempt in range(1, cfg.max_attempts + 1):
            s = sample_initial(h, p_act, d_act, rng, finger=finger, candidates=cfg.ik_candidates)
            prob = _Problem(h, s, p_act, d_act, cfg)
            x = _optimize(prob, cfg)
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
    return out


__all__ = ["ALGORITHMS", "FunctionalGrasp", "GraspConfig", "activation_site", "synthesize"]
