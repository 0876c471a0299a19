"""Grasp quality metrics on point contacts with Coulomb friction: the min-weight metric l* and Ferrari–Canny.

Contacts are points ``p_i`` with *inward* unit normals ``n_i`` (the direction the finger pushes, into the
object). Each friction cone ``{f : |f_t| <= mu f_n}`` is linearized by ``ns`` edges

    f_ij = n_i + mu (cos phi_j t1_i + sin phi_j t2_i),     phi_j = 2 pi j / ns,

and each edge gives a primitive wrench ``w_ij = (f_ij, (p_i - c) x f_ij / rho)`` about the reference point
``c`` (the object's centre of mass), torques divided by a characteristic length ``rho`` so the metric does
not depend on the object's scale. ``W`` is the ``[6, m]`` matrix of primitive wrenches (``m = nc * ns``).

**Min-weight metric** (Frogger, Li et al. 2023): the linear program

    l*(W) = max_{alpha, l} l   s.t.  W alpha = 0,  1^T alpha = 1,  alpha_k >= l  for all k.

When ``W`` has rank 6, ``l* > 0`` exactly when a strictly positive combination of all primitive wrenches
cancels, i.e. the origin is interior to their convex hull: the linearized grasp is in force closure. A rank
< 6 ``W`` (e.g. two antipodal point contacts, which cannot resist torsion about their axis) can still
give ``l* > 0`` with the origin on the boundary of a flat hull, so :func:`min_weight_metric` reports 0
there. ``l* <= 1/m`` always (equal weights). Solved by a small dense two-phase simplex on an equivalent standard form (``_simplex_min_weight``); scipy's
HiGHS (``linprog(method="highs")``) is kept as the reference (``method="highs"``). Why our own: measured
here, one ``linprog`` call on this 17-variable LP costs 5-9 ms (load 4-5), 80 % of it scipy's input
checking and HiGHS option handling, and the optimizer solves it once per evaluation; the dense simplex
takes ~0.2 ms and agrees with HiGHS to 1e-9 (tests).

Its sensitivity comes from the LP duals (envelope theorem): with ``nu`` the equality multipliers of
``W alpha = 0`` (HiGHS ``eqlin.marginals`` of the minimisation of ``-l``), ``dl*/dW_kj = nu_k alpha_j``.

**Ferrari–Canny** (L2, "epsilon" quality): the radius of the largest origin-centred ball inside the convex
hull of the primitive wrenches (qhull through ``scipy.spatial.ConvexHull``), 0 when the origin is not
interior or the hull is degenerate (rank < 6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_MU = 0.5
"""Friction coefficient of the LEAP pads (``friction="0.5"`` in the hand's MJCF)."""
DEFAULT_NS = 4
"""Edges per linearized friction cone (Frogger's default)."""
RANK_TOL = 1e-9
"""Singular values below this count as zero in the wrench-space rank test."""
LSTAR_INFEASIBLE = -1.0
"""l* reported when the LP itself is infeasible (no weights with W alpha = 0, 1^T alpha = 1 exist)."""


@dataclass(frozen=True)
class MinWeightResult:
    """One solve of the min-weight LP."""

    value: float
    """l* (can be negative: no force closure); ``LSTAR_INFEASIBLE`` if the LP is infeasible."""
    alpha: np.ndarray
    """Optimal weights [m] (zeros if infeasible)."""
    dual: np.ndarray
    """Multipliers of ``W alpha = 0`` [6]: ``dl*/dW = outer(dual, alpha)``."""

    @property
    def grad_w(self) -> np.ndarray:
        """dl*/dW [6, m]."""
        return np.outer(self.dual, self.alpha)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis [..., 3] (broadcasting); ~5x cheaper than ``np.cross`` on small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def skew(v: np.ndarray) -> np.ndarray:
    """[..., 3] -> [..., 3, 3] with skew(a) @ b = a x b."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def _helper_axis(n: np.ndarray) -> np.ndarray:
    return np.where(np.abs(n[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))  # [..., 3]


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents orthogonal to each normal. normals [..., 3] -> (t1 [..., 3], t2 [..., 3])."""
    n = np.asarray(normals, dtype=float)
    t1 = cross3(n, _helper_axis(n))
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, cross3(n, t1)


def cone_edges(normals: np.ndarray, mu: float = DEFAULT_MU, ns: int = DEFAULT_NS) -> np.ndarray:
    """Friction-cone edge forces. normals [..., nc, 3] (inward, unit) -> [..., nc, ns, 3]."""
    if mu <= 0:
        raise ValueError(f"mu must be > 0, got {mu}")
    if ns < 3:
        raise ValueError(f"ns must be >= 3 (a pyramid), got {ns}")
    n = np.asarray(normals, dtype=float)
    t1, t2 = tangent_frames(n)
    phi = 2 * np.pi * np.arange(ns) / ns  # [ns]
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]  # [ns, 1]
    return n[..., None, :] + mu * (c * t1[..., None, :] + s * t2[..., None, :])


def cone_edges_jacobian(normals: np.ndarray, mu: float = DEFAULT_MU, ns: int = DEFAULT_NS) -> np.ndarray:
    """d f_ij / d n_i of :func:`cone_edges` (tangent frames included). normals [nc, 3] -> [nc, ns, 3, 3].

    With ``t1 = (n x h) / |n x h|`` and ``t2 = n x t1`` (``h`` the fixed helper axis of
    :func:`tangent_frames`): ``dt1 = (I - t1 t1^T) (-[h]x dn) / |n x h|``, ``dt2 = -[t1]x dn + [n]x dt1``.
    """
    n = np.asarray(normals, dtype=float)  # [nc, 3]
    h = _helper_axis(n)
    nh = cross3(n, h)
    t1 = nh / np.linalg.norm(nh, axis=-1, keepdims=True)
    P1 = np.eye(3) - t1[:, :, None] * t1[:, None, :]  # [nc, 3, 3]
    Dt1 = -(P1 @ skew(h)) / np.linalg.norm(nh, axis=-1)[:, None, None]  # [nc, 3, 3]
    Dt2 = -skew(t1) + skew(n) @ Dt1
    phi = 2 * np.pi * np.arange(ns) / ns
    c, s = np.cos(phi)[None, :, None, None], np.sin(phi)[None, :, None, None]
    return np.eye(3) + mu * (c * Dt1[:, None] + s * Dt2[:, None])  # [nc, ns, 3, 3]


def primitive_wrenches(points: np.ndarray, normals: np.ndarray, *, center=None, rho: float = 1.0,
                       mu: float = DEFAULT_MU, ns: int = DEFAULT_NS) -> np.ndarray:
    """Primitive wrench matrix. points, normals [..., nc, 3] -> W [..., 6, nc * ns] (columns contact-major).

    Vectorized over any leading batch dimensions.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.shape != n.shape or p.shape[-1] != 3:
        raise ValueError(f"points and normals must both be [..., nc, 3]; got {p.shape} and {n.shape}")
    if rho <= 0:
        raise ValueError(f"rho must be > 0, got {rho}")
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    c = np.zeros(3) if center is None else np.asarray(center, dtype=float)
    f = cone_edges(n, mu, ns)  # [..., nc, ns, 3]
    arm = (p - c)[..., None, :]  # [..., nc, 1, 3]
    tau = cross3(arm, f) / rho  # [..., nc, ns, 3]
    w = np.concatenate([f, tau], axis=-1)  # [..., nc, ns, 6]
    lead = w.shape[:-3]
    return np.swapaxes(w.reshape(*lead, -1, 6), -1, -2)  # [..., 6, m]


def min_weight_lp(W: np.ndarray, *, method: str = "simplex") -> MinWeightResult:
    """Solve the min-weight LP for one primitive wrench matrix W [6, m] (see the module docstring).

    ``method="simplex"`` (default) is the dense two-phase simplex :func:`_simplex_min_weight` on the
    equivalent standard form; ``"highs"`` is scipy's HiGHS (the reference; same values to 1e-9 on random
    and degenerate sets in ``tests/test_grasp_metric.py``, ~30x slower per call here because of scipy's
    input checking around a 16-column problem).
    """
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[0] != 6:
        raise ValueError(f"W must be [6, m]; got {W.shape}")
    if method == "simplex":
        return _simplex_min_weight(W)
    if method != "highs":
        raise ValueError(f"method must be 'simplex' or 'highs', got '{method}'")
    from scipy.optimize import linprog

    m = W.shape[1]
    c = np.zeros(m + 1)
    c[-1] = -1.0  # minimise -l
    a_eq = np.zeros((7, m + 1))
    a_eq[:6, :m] = W
    a_eq[6, :m] = 1.0
    b_eq = np.zeros(7)
    b_eq[6] = 1.0
    a_ub = np.hstack([-np.eye(m), np.ones((m, 1))])  # l - alpha_k <= 0
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(m), A_eq=a_eq, b_eq=b_eq, bounds=[(None, None)] * (m + 1),
                  method="highs")
    if res.status != 0:
        return MinWeightResult(LSTAR_INFEASIBLE, np.zeros(m), np.zeros(6))
    # marginals = d(min of -l)/d(b_eq); perturbing W by dW equals b_eq[:6] += -dW alpha, hence
    # d(-l) = marginals . (-dW alpha)  =>  dl/dW_kj = marginals_k alpha_j.
    return MinWeightResult(float(-res.fun), np.asarray(res.x[:m]), np.asarray(res.eqlin.marginals[:6]))


_PIV_TOL = 1e-10
_MAX_PIVOTS = 200


def _pivot(T: np.ndarray, r: int, c: int) -> None:
    T[r] /= T[r, c]
    col = T[:, c].copy()
    col[r] = 0.0
    T -= np.outer(col, T[r])


def _simplex_min_weight(W: np.ndarray) -> MinWeightResult:
    """The min-weight LP in standard form, solved by a dense two-phase simplex.

    Substituting ``alpha = v + l 1`` (``v >= 0``) and eliminating ``l = (1 - 1^T v) / m`` gives

        min 1^T v   s.t.  A v = b,  v >= 0,   A = W - wbar 1^T,  b = -wbar,  wbar = W 1 / m,

    so ``l* = (1 - 1^T v*) / m``. With ``y`` the simplex multipliers of ``A v = b``, the sensitivity of
    the objective to ``W`` gives ``dl*/dW = outer(y / m, alpha)``. Dantzig's rule, Bland's after 50 pivots.
    """
    m = W.shape[1]
    wbar = W.mean(axis=1)  # [6]
    A = W - wbar[:, None]  # [6, m]
    b = -wbar
    sign = np.where(b < 0, -1.0, 1.0)  # [6] row flips so that b >= 0
    rows = 6
    # tableau: [A_s | I | b_s], last row = objective (reduced costs | -value)
    T = np.zeros((rows + 1, m + rows + 1))
    T[:rows, :m] = A * sign[:, None]
    T[:rows, m:m + rows] = np.eye(rows)
    T[:rows, -1] = b * sign
    basis = np.arange(m, m + rows)
    # phase 1: minimise the sum of artificials
    T[-1, :] = 0.0
    T[-1, m:m + rows] = 1.0
    T[-1] -= T[:rows].sum(axis=0)
    if not _run_simplex(T, basis, allowed=m + rows, stop_at=1e-11) or -T[-1, -1] > 1e-9:
        return MinWeightResult(LSTAR_INFEASIBLE, np.zeros(m), np.zeros(6))
    # drive artificials out of the basis (degenerate rows) where a real column can replace them
    keep = np.ones(rows, dtype=bool)
    for r in range(rows):
        if basis[r] >= m:
            cand = np.flatnonzero(np.abs(T[r, :m]) > 1e-9)
            if cand.size:
                _pivot(T, r, int(cand[0]))
                basis[r] = int(cand[0])
            else:
                keep[r] = False  # redundant row (rank(A) < 6): its multiplier is 0
    # phase 2: cost 1 on v, artificials barred from entering (their columns keep B^-1)
    T[-1, :] = 0.0
    T[-1, :m] = 1.0
    for r in range(rows):
        if keep[r] and basis[r] < m:
            T[-1] -= T[r]
    if not _run_simplex(T, basis, allowed=m, active=keep):
        return MinWeightResult(LSTAR_INFEASIBLE, np.zeros(m), np.zeros(6))
    v = np.zeros(m)
    for r in range(rows):
        if keep[r] and basis[r] < m:
            v[basis[r]] = T[r, -1]
    lstar = (1.0 - v.sum()) / m
    alpha = v + lstar
    y = -sign * T[-1, m:m + rows]  # reduced cost of artificial j = -y~_j; y = S y~
    return MinWeightResult(float(lstar), alpha, y / m)


def _run_simplex(T: np.ndarray, basis: np.ndarray, *, allowed: int, active: np.ndarray | None = None,
                 stop_at: float | None = None) -> bool:
    """Pivot until optimal (or the objective is <= ``stop_at``); columns >= ``allowed`` never enter.
    False if unbounded or out of pivots. Bland's rule (entering and leaving) after 50 pivots."""
    rows = T.shape[0] - 1
    act = np.ones(rows, dtype=bool) if active is None else active
    for it in range(_MAX_PIVOTS):
        if stop_at is not None and -T[-1, -1] <= stop_at:
            return True
        red = T[-1, :allowed]
        neg = np.flatnonzero(red < -_PIV_TOL)
        if neg.size == 0:
            return True
        c = int(neg[0]) if it >= 50 else int(neg[np.argmin(red[neg])])
        colv = T[:rows, c]
        ok = act & (colv > _PIV_TOL)
        if not ok.any():
            return False
        ratios = np.full(rows, np.inf)
        ratios[ok] = T[:rows, -1][ok] / colv[ok]
        r = int(np.argmin(ratios))
        if it >= 50:  # Bland: among tied rows, the basic variable with the smallest index leaves
            tied = np.flatnonzero(ratios <= ratios[r] + 1e-12)
            r = int(tied[np.argmin(basis[tied])])
        _pivot(T, r, c)
        basis[r] = c
    return False


def min_weight_metric(points, normals, *, center=None, rho: float = 1.0, mu: float = DEFAULT_MU,
                      ns: int = DEFAULT_NS) -> float:
    """l* of one contact set, clipped at 0 (0 = not in force closure or rank(W) < 6). points, normals [nc, 3]."""
    W = primitive_wrenches(points, normals, center=center, rho=rho, mu=mu, ns=ns)
    if np.linalg.matrix_rank(W, tol=RANK_TOL) < 6:
        return 0.0
    return max(min_weight_lp(W).value, 0.0)


def min_weight_metric_batch(points, normals, *, center=None, rho: float = 1.0, mu: float = DEFAULT_MU,
                            ns: int = DEFAULT_NS) -> np.ndarray:
    """:func:`min_weight_metric` of B contact sets. points, normals [B, nc, 3] -> [B].

    The wrench matrices and the rank test are one vectorized computation; the LPs are solved per set."""
    W = primitive_wrenches(points, normals, center=center, rho=rho, mu=mu, ns=ns)  # [B, 6, m]
    if W.ndim != 3:
        raise ValueError(f"points and normals must be [B, nc, 3]; got {np.shape(points)}")
    full = np.linalg.matrix_rank(W, tol=RANK_TOL) == 6  # [B]
    return np.array([max(min_weight_lp(w).value, 0.0) if ok else 0.0 for w, ok in zip(W, full, strict=True)])


def ferrari_canny(points, normals, *, center=None, rho: float = 1.0, mu: float = DEFAULT_MU,
                  ns: int = DEFAULT_NS) -> float:
    """L2 Ferrari–Canny epsilon of one contact set (0 when not in force closure or degenerate)."""
    from scipy.spatial import ConvexHull, QhullError

    W = primitive_wrenches(points, normals, center=center, rho=rho, mu=mu, ns=ns)  # [6, m]
    if np.linalg.matrix_rank(W, tol=RANK_TOL) < 6:
        return 0.0
    try:
        hull = ConvexHull(W.T)
    except QhullError:
        return 0.0
    # facets: a . x + b <= 0 inside, |a| = 1; the origin's distance to facet k is -b_k.
    eps = float(np.min(-hull.equations[:, -1]))
    return max(eps, 0.0)


__all__ = ["DEFAULT_MU", "DEFAULT_NS", "LSTAR_INFEASIBLE", "MinWeightResult", "cone_edges", "cone_edges_jacobian",
           "cross3", "ferrari_canny", "skew",
           "min_weight_lp", "min_weight_metric", "min_weight_metric_batch", "primitive_wrenches", "tangent_frames"]
