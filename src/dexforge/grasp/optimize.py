"""One optimization attempt of functional grasp synthesis: the problem's values and gradients at x
(:class:`GraspProblem`), the Levenberg–Marquardt settle onto the constraints, then nlopt."""

from __future__ import annotations

import numpy as np

from dexforge.grasp.config import GraspConfig
from dexforge.grasp.hand import FINGER_ORDER, IX_ROT, NX, HandObject, so3_right_jacobian
from dexforge.grasp.init import InitialSample
from dexforge.grasp.metric import cone_edges_jacobian, cross3, min_weight_lp, primitive_wrenches


class GraspProblem:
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
        c = h.contacts(Jr, hessian=metric or cfg.max_support_nz is not None)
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
        side = np.array([j for j in range(4) if j != k])
        val = {
            "l": lval, "grad_l": grad_l,
            "contact": c.dist.copy(), "grad_contact": np.einsum("ki,kix->kx", c.normal, c.jac_centre),
            "pen": pen, "grad_pen": pen_grad,
            "act_dist": float(np.linalg.norm(e)), "act_sq": float(e @ e), "grad_act_sq": 2 * e @ c.jac_point[k],
            "act_cos": float(c.pad_dir[k] @ self.d_act), "grad_act_cos": self.d_act @ c.jac_pad_dir[k],
            "nz": c.normal[side, 2].copy(), "grad_nz": c.jac_normal[side, 2, :].copy(),
            "side_z": c.point[side, 2].copy(), "grad_side_z": c.jac_point[side, 2, :].copy(),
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
                    and v["act_cos"] >= self.cos_angle - 1e-6 and _nz_excess(v, cfg) <= 1e-6
                    and _height_excess(v, cfg) <= 1e-5)


def _height_excess(v: dict, cfg: GraspConfig) -> float:
    """How far (m) the side pads' contacts lie above ``max_side_height`` (0 when met or unset)."""
    if cfg.max_side_height is None:
        return 0.0
    return float(max(np.max(v["side_z"] - cfg.max_side_height), 0.0))


def _nz_excess(v: dict, cfg: GraspConfig) -> float:
    """How far the side pads' outward normals point up beyond ``max_support_nz`` (0 when met or unset)."""
    if cfg.max_support_nz is None:
        return 0.0
    return float(max(np.max(v["nz"] - cfg.max_support_nz), 0.0))


def _bounds(h: HandObject, s: InitialSample, cfg: GraspConfig) -> tuple[np.ndarray, np.ndarray]:
    pb, rb = (cfg.table_pos_bound, cfg.table_rot_bound) if cfg.table else (cfg.pos_bound, cfg.rot_bound)
    lo = np.concatenate([s.x0[:3] - pb, np.full(3, -rb), h.joint_range[:, 0]])
    hi = np.concatenate([s.x0[:3] + pb, np.full(3, rb), h.joint_range[:, 1]])
    return lo, hi


def _settle_residual(prob: GraspProblem, x: np.ndarray, cfg: GraspConfig, cos_half: float):
    v = prob.eval(x, metric=False)
    c = v["contacts"]
    k = prob.k_act
    pen_res = np.minimum(v["pen"] + 0.5 * cfg.penetration_margin, 0.0)  # [H]
    al = v["act_cos"] - cos_half
    r = np.concatenate([v["contact"], pen_res, c.point[k] - prob.p_act, [ALIGN_SCALE * min(al, 0.0)]])
    J = np.vstack([v["grad_contact"], v["grad_pen"] * (pen_res < 0)[:, None], c.jac_point[k],
                   ALIGN_SCALE * (al < 0) * v["grad_act_cos"][None]])
    if cfg.max_support_nz is not None:  # side pads down to (a little below) the allowed normal
        ex = v["nz"] - (cfg.max_support_nz - 0.05)
        r = np.concatenate([r, ALIGN_SCALE * np.maximum(ex, 0.0)])
        J = np.vstack([J, ALIGN_SCALE * (ex > 0)[:, None] * v["grad_nz"]])
    if cfg.max_side_height is not None:  # side contacts down to (a little below) the allowed height
        ez = v["side_z"] - (cfg.max_side_height - 0.003)
        r = np.concatenate([r, np.maximum(ez, 0.0)])
        J = np.vstack([J, (ez > 0)[:, None] * v["grad_side_z"]])
    return v, r, J


def settle(prob: GraspProblem, x: np.ndarray, cfg: GraspConfig) -> np.ndarray:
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


def _geometric_ok(v: dict, prob: GraspProblem, cfg: GraspConfig) -> bool:
    return bool(np.all(np.abs(v["contact"]) <= cfg.contact_tol) and np.all(v["pen"] >= -cfg.penetration_margin)
                and v["act_dist"] <= cfg.delta_dist and v["act_cos"] >= prob.cos_angle and _nz_excess(v, cfg) == 0
                and _height_excess(v, cfg) == 0)


def _violation(v: dict, prob: GraspProblem, cfg: GraspConfig) -> float:
    """Largest geometric constraint violation (m; alignment as ALIGN_SCALE * cos gap)."""
    return float(max(np.abs(v["contact"]).max(), -v["pen"].min() - cfg.penetration_margin,
                     v["act_dist"] - cfg.delta_dist, ALIGN_SCALE * (prob.cos_angle - v["act_cos"]),
                     ALIGN_SCALE * _nz_excess(v, cfg), _height_excess(v, cfg), 0.0))


def optimize_attempt(prob: GraspProblem, cfg: GraspConfig) -> np.ndarray:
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
    n_side = 3 if cfg.max_support_nz is not None else 0
    n_low = 3 if cfg.max_side_height is not None else 0
    n_extra = (8 if two_sided else 0) + n_side + n_low
    act_r = 0.8 * cfg.delta_dist

    def ineq(result, z, grad):
        v = prob.eval(z * S)
        result[0] = L_SCALE * (cfg.l_min - v["l"])
        result[1] = C_SCALE * (v["act_sq"] - act_r**2) / (2 * act_r)  # ~ metres near the boundary
        result[2] = C_SCALE * ALIGN_SCALE * (prob.cos_angle - v["act_cos"])
        result[3:3 + n_pen] = C_SCALE * (-v["pen"] - cfg.penetration_margin)
        if two_sided:
            result[3 + n_pen:3 + n_pen + 8] = C_SCALE * np.concatenate([v["contact"] - tol, -v["contact"] - tol])
        end = result.size - n_low
        if n_side:
            result[end - n_side:end] = C_SCALE * ALIGN_SCALE * (v["nz"] - cfg.max_support_nz)
        if n_low:
            result[end:] = C_SCALE * (v["side_z"] - cfg.max_side_height)
        if grad.size:
            grad[0] = -L_SCALE * v["grad_l"] * S
            grad[1] = C_SCALE * v["grad_act_sq"] / (2 * act_r) * S
            grad[2] = -C_SCALE * ALIGN_SCALE * v["grad_act_cos"] * S
            grad[3:3 + n_pen] = -C_SCALE * v["grad_pen"] * S
            if two_sided:
                grad[3 + n_pen:3 + n_pen + 8] = C_SCALE * np.vstack([v["grad_contact"], -v["grad_contact"]]) * S
            if n_side:
                grad[end - n_side:end] = C_SCALE * ALIGN_SCALE * v["grad_nz"] * S
            if n_low:
                grad[end:] = C_SCALE * v["grad_side_z"] * S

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


__all__ = ["GraspProblem", "optimize_attempt", "settle"]
