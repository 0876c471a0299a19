"""Force-closure metrics on analytic contact sets (dexforge.grasp.metric)."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.grasp.metric import (
    cone_edges,
    cone_edges_jacobian,
    ferrari_canny,
    min_weight_lp,
    min_weight_metric,
    min_weight_metric_batch,
    primitive_wrenches,
)

# Golden values: computed once by brute-force vertex enumeration of the standard-form LP
# (min 1^T v, (W - wbar 1^T) v = -wbar, v >= 0: all C(16, 6) = 8008 bases solved with numpy, the best
# non-negative one kept, l* = (1 - 1^T v) / 16), independent of both LP solvers in the package; the
# Ferrari-Canny values from qhull. Torques about the origin, rho = 0.05 m, mu = 0.5, 4 cone edges.
_CYL_P = np.array([[0.03, 0, 0.05], [-0.015, 0.026, 0.06], [-0.015, -0.026, 0.04], [0, 0.03, 0.02]])
GOLDEN = {
    "box_three_faces": (
        np.array([[0.05, 0, 0.02], [-0.05, 0.01, 0], [0.0, 0.05, -0.01], [0.01, -0.05, 0.0]]),
        np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0.0]]),
        0.04348330241187384, 0.19973497179998953),
    "cylinder_wrap": (_CYL_P, -np.c_[_CYL_P[:, :2], np.zeros(4)], 0.044556519210478124, 0.13262374640867422),
    "skewed_pinch": (
        np.array([[0.02, 0.0, 0.0], [-0.02, 0.005, 0.0], [0.0, 0.0, 0.03], [0.0, 0.01, -0.03]]),
        np.array([[-1, 0.1, 0], [1, 0, 0.2], [0, 0.2, -1], [0.1, 0, 1.0]]),
        0.0420564043571153, 0.10807500342699843),
}


def _unit(n):
    n = np.asarray(n, float)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


@pytest.mark.parametrize("name", sorted(GOLDEN))
@pytest.mark.parametrize("method", ["simplex", "highs"])
def test_golden_values(name, method):
    p, n, lstar, fc = GOLDEN[name]
    W = primitive_wrenches(p, _unit(n), center=np.zeros(3), rho=0.05)
    assert W.shape == (6, 16)
    assert min_weight_lp(W, method=method).value == pytest.approx(lstar, abs=1e-9)
    assert ferrari_canny(p, _unit(n), center=np.zeros(3), rho=0.05) == pytest.approx(fc, abs=1e-7)


def test_antipodal_sphere_grasp_is_force_closure():
    # two antipodal pairs on a unit sphere (+-x, +-y), normals inward: symmetric, so equal weights cancel
    p = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    lstar = min_weight_metric(p, -p)
    assert lstar > 0
    assert lstar == pytest.approx(1 / 16, abs=1e-12)  # the maximum: l* <= 1/m
    assert ferrari_canny(p, -p) > 0.1


def test_two_point_antipodal_has_rank_5_and_scores_zero():
    # point contacts cannot resist torsion about the line through them: W has rank 5
    p = np.array([[1.0, 0, 0], [-1, 0, 0]])
    W = primitive_wrenches(p, -p)
    assert np.linalg.matrix_rank(W) == 5
    assert min_weight_lp(W).value > 0  # the raw LP alone would be fooled (origin on a flat hull)
    assert min_weight_metric(p, -p) == 0.0
    assert ferrari_canny(p, -p) == 0.0


def test_contacts_all_on_one_side_score_zero():
    p = np.array([[0.0, 0, 1], [0.1, 0, 1], [0, 0.1, 1], [0.1, 0.1, 1]])
    n = np.tile([0.0, 0, -1], (4, 1))  # every force pushes down: nothing balances the sum
    assert min_weight_lp(primitive_wrenches(p, n)).value < 0
    assert min_weight_metric(p, n) == 0.0
    assert ferrari_canny(p, n) == 0.0


def test_collinear_contacts_with_coplanar_normals_score_zero():
    p = np.array([[-0.1, 0, 0], [0.1, 0, 0], [0.0, 0, 0], [0.05, 0, 0]])
    n = _unit([[0, 1.0, 0], [0, -1.0, 0], [0, 1.0, 0], [0, -1.0, 0]])  # all normals in the xy plane
    assert np.linalg.matrix_rank(primitive_wrenches(p, n)) < 6  # no torque about the x axis
    assert min_weight_metric(p, n) == 0.0
    assert ferrari_canny(p, n) == 0.0


def test_simplex_matches_highs_on_random_sets():
    rng = np.random.default_rng(0)
    for _ in range(40):
        nc = int(rng.integers(3, 6))
        p = rng.normal(size=(nc, 3))
        n = _unit(-p + 0.6 * rng.normal(size=(nc, 3)))
        W = primitive_wrenches(p, n)
        a, b = min_weight_lp(W), min_weight_lp(W, method="highs")
        assert a.value == pytest.approx(b.value, abs=1e-8)
        if a.value > -1:
            assert a.alpha.sum() == pytest.approx(1.0, abs=1e-9)
            assert np.abs(W @ a.alpha).max() < 1e-9
            assert a.alpha.min() == pytest.approx(a.value, abs=1e-9)


@pytest.mark.parametrize("name", ["box_three_faces", "skewed_pinch"])  # cylinder_wrap: a degenerate LP, kinked
def test_metric_gradient_matches_finite_differences(name):
    p, n, _, _ = GOLDEN[name]
    W = primitive_wrenches(p, _unit(n), rho=0.05)
    res = min_weight_lp(W)
    rng = np.random.default_rng(1)
    for _ in range(3):
        D = rng.normal(size=W.shape)
        h = 1e-7
        fd = (min_weight_lp(W + h * D).value - min_weight_lp(W - h * D).value) / (2 * h)
        assert float((res.grad_w * D).sum()) == pytest.approx(fd, rel=1e-4, abs=1e-7)


def test_cone_edges_jacobian_matches_finite_differences():
    n = _unit([[0.3, -0.2, 0.9], [0.95, 0.1, 0.0]])
    J = cone_edges_jacobian(n)  # [2, 4, 3, 3]
    h = 1e-7
    for a in range(3):
        dn = np.zeros(3)
        dn[a] = h
        fd = (cone_edges(n + dn) - cone_edges(n - dn)) / (2 * h)  # [2, 4, 3]
        assert np.allclose(J[..., a], fd, atol=1e-6)
    edges = cone_edges(n)
    # every edge lies on the cone: normal component 1, tangential magnitude mu
    assert np.allclose(np.einsum("kjc,kc->kj", edges, n), 1.0)
    assert np.allclose(np.linalg.norm(edges - n[:, None, :], axis=-1), 0.5)


def test_metric_is_scale_invariant_with_rho():
    p, n, lstar, _ = GOLDEN["skewed_pinch"]
    assert min_weight_metric(3 * p, _unit(n), rho=0.15) == pytest.approx(lstar, abs=1e-9)


def test_ferrari_canny_is_below_the_support_function():
    p, n, _, fc = GOLDEN["box_three_faces"]
    W = primitive_wrenches(p, _unit(n), rho=0.05)  # [6, 16]
    u = _unit(np.random.default_rng(2).normal(size=(2000, 6)))
    support = (u @ W).max(axis=1)  # h(u) >= radius of any inscribed origin ball
    assert support.min() >= fc - 1e-9
    assert support.min() < 1.5 * fc


def test_batched_wrenches_match_single():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(5, 4, 3))
    n = _unit(rng.normal(size=(5, 4, 3)))
    Wb = primitive_wrenches(p, n)
    assert Wb.shape == (5, 6, 16)
    for i in range(5):
        assert np.allclose(Wb[i], primitive_wrenches(p[i], n[i]))


def test_batch_metric_matches_single_sets():
    sets = [GOLDEN[k] for k in sorted(GOLDEN)]
    p = np.stack([s[0] for s in sets] + [np.array([[0.05, 0, 0], [-0.05, 0, 0], [0.02, 0, 0], [-0.02, 0, 0]])])
    n = np.stack([_unit(s[1]) for s in sets] + [_unit([[-1.0, 0, 0], [1, 0, 0], [-1, 0, 0], [1, 0, 0]])])
    vals = min_weight_metric_batch(p, n, rho=0.05)
    assert vals.shape == (4,)
    assert np.allclose(vals[:3], [s[2] for s in sets], atol=1e-9)
    assert vals[3] == 0.0  # four collinear contacts: rank < 6


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="points and normals"):
        primitive_wrenches(np.zeros((3, 3)), np.ones((4, 3)))
    with pytest.raises(ValueError, match="mu"):
        cone_edges(np.array([[0, 0, 1.0]]), mu=0.0)
    with pytest.raises(ValueError, match="W must be"):
        min_weight_lp(np.zeros((5, 16)))
    with pytest.raises(ValueError, match="method"):
        min_weight_lp(np.zeros((6, 16)), method="cvx")
