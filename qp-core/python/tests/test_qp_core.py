"""Tests of the qp_core Python package (run by .ci/run: `pytest qp-core/python/tests`)."""

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp

import qp_core
from qp_core import QpError


# ------------------------------------------------------------ hand-solved


def hand_problem():
    # min 1/2 x'[[4,1],[1,2]]x + [1,1]'x  s.t.  x1 + x2 = 1,  0 <= x <= 0.7
    P = np.array([[4.0, 1.0], [1.0, 2.0]])
    q = np.array([1.0, 1.0])
    A = np.array([[1.0, 1.0]])
    b = np.array([1.0])
    lb = np.zeros(2)
    ub = np.full(2, 0.7)
    return P, q, A, b, lb, ub


def test_hand_solved_equality_and_box():
    P, q, A, b, lb, ub = hand_problem()
    x = qp_core.solve_qp(P, q, A=A, b=b, lb=lb, ub=ub)
    np.testing.assert_allclose(x, [0.3, 0.7], atol=1e-12)
    sol = qp_core.solve_problem(qpsolvers.Problem(P, q, None, None, A, b, lb, ub))
    assert sol.found
    assert sol.obj == pytest.approx(1.88, abs=1e-12)
    # P x + q = (2.9, 2.7); A'y + z_box = -(2.9, 2.7) with x1 free, x2 at ub.
    np.testing.assert_allclose(sol.y, [-2.9], atol=1e-12)
    np.testing.assert_allclose(sol.z_box, [0.0, 0.2], atol=1e-12)
    assert sol.z is None
    assert sol.extras["status"] == "optimal"
    assert sol.extras["iterations"] >= 0
    assert sol.extras["setup_time"] > 0 and sol.extras["solve_time"] > 0


def test_hand_solved_inequality():
    # min 1/2 ||x||^2 - x1 - x2  s.t.  x1 + x2 <= 1: x = (0.5, 0.5), z = 0.5
    P, q = np.eye(2), np.array([-1.0, -1.0])
    G, h = np.array([1.0, 1.0]), np.array([1.0])  # 1-D G: one row
    sol = qp_core.solve_problem(qpsolvers.Problem(P, q, G, h))
    np.testing.assert_allclose(sol.x, [0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(sol.z, [0.5], atol=1e-12)
    assert sol.y is None and sol.z_box is None


def test_infeasible_and_unbounded():
    P, q = np.eye(2), np.zeros(2)
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    h = np.array([-1.0, -1.0])  # x1 <= -1 and x1 >= 1
    assert qp_core.solve_qp(P, q, G, h) is None
    sol = qp_core.solve_problem(qpsolvers.Problem(P, q, G, h))
    assert not sol.found and sol.x is None and sol.extras["status"] == "infeasible"
    # Semidefinite P, objective unbounded below along x2.
    sol = qp_core.solve_problem(qpsolvers.Problem(np.diag([1.0, 0.0]), np.array([0.0, -1.0])))
    assert not sol.found and sol.extras["status"] == "unbounded"


def test_semidefinite_P():
    # min x1^2/2 - x2 s.t. x2 <= 2, a semidefinite P
    sol = qp_core.solve_problem(
        qpsolvers.Problem(np.diag([1.0, 0.0]), np.array([1.0, -1.0]), None, None, None, None, None, np.array([np.inf, 2.0]))
    )
    assert sol.found
    np.testing.assert_allclose(sol.x, [-1.0, 2.0], atol=1e-8)
    assert sol.dual_residual() < 1e-8


def test_iteration_limit_is_not_found():
    # From the feasible start 0, each primal iteration adds one row x_i <= 1.
    n = 6
    P, q, G, h = np.eye(n), -10.0 * np.ones(n), np.eye(n), np.ones(n)
    sol = qp_core.solve_problem(qpsolvers.Problem(P, q, G, h), initvals=np.zeros(n), max_iter=2)
    assert sol.extras["status"] == "iteration_limit"
    assert not sol.found and sol.x is not None
    assert np.all(G @ sol.x <= h + 1e-12)
    assert qp_core.solve_qp(P, q, G, h, initvals=np.zeros(n), max_iter=2) is None
    full = qp_core.solve_problem(qpsolvers.Problem(P, q, G, h), initvals=np.zeros(n))
    assert full.found and full.extras["iterations"] > 2
    np.testing.assert_allclose(full.x, np.ones(n), atol=1e-12)


# ---------------------------------------------- multipliers against DAQP


def random_problem(rng, n, m, p, box):
    """A feasible strictly convex QP with m inequalities (some active at a
    known feasible point), p equalities and optionally a box."""
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    q = 5.0 * rng.standard_normal(n)
    x0 = rng.standard_normal(n)
    G = rng.standard_normal((m, n)) if m else None
    h = None
    if m:
        slack = np.abs(rng.standard_normal(m)) * (rng.random(m) < 0.5)
        h = G @ x0 + slack
    A = rng.standard_normal((p, n)) if p else None
    b = A @ x0 if p else None
    lb = ub = None
    if box:
        lb = x0 - np.abs(rng.standard_normal(n)) * 0.5
        ub = x0 + np.abs(rng.standard_normal(n)) * 0.5
        lb[rng.random(n) < 0.2] = -np.inf
    return P, q, G, h, A, b, lb, ub


CASES = [
    # (n, m, p, box)
    (4, 6, 0, False),
    (6, 10, 2, False),
    (8, 5, 3, True),
    (10, 0, 2, True),
    (12, 20, 4, True),
    (5, 0, 0, True),
]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("case", CASES)
def test_multipliers_match_daqp(case, seed):
    pytest.importorskip("daqp")
    rng = np.random.default_rng([seed, *case[:3], int(case[3])])
    problem = qpsolvers.Problem(*random_problem(rng, *case))
    ref = qpsolvers.solve_problem(problem, solver="daqp", primal_tol=1e-12, dual_tol=1e-12)
    assert ref.found
    sol = qp_core.solve_problem(problem)
    assert sol.found, sol.extras
    scale = 1.0 + np.abs(ref.x).max()
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-7 * scale)
    for field in ("z", "y", "z_box"):
        ours, theirs = getattr(sol, field), getattr(ref, field)
        if theirs is None or theirs.size == 0:
            assert ours is None or np.allclose(ours, 0)
            continue
        mscale = 1.0 + np.abs(theirs).max()
        np.testing.assert_allclose(ours, theirs, atol=1e-6 * mscale, err_msg=field)
    # The convention itself: P x + q + G'z + A'y + z_box = 0, z >= 0.
    assert sol.dual_residual() < 1e-8 * (1 + np.abs(problem.q).max())
    assert sol.primal_residual() < 1e-9 * scale
    assert sol.duality_gap() < 1e-8 * (1 + abs(sol.obj))
    if sol.z is not None:
        assert np.all(sol.z >= -1e-9)


def test_registered_with_qpsolvers():
    qp_core.register()
    qp_core.register()  # idempotent
    assert qpsolvers.available_solvers.count("qp_core") == 1
    assert "qp_core" in qpsolvers.dense_solvers
    P, q, A, b, lb, ub = hand_problem()
    x = qpsolvers.solve_qp(P, q, A=A, b=b, lb=lb, ub=ub, solver="qp_core")
    np.testing.assert_allclose(x, [0.3, 0.7], atol=1e-12)
    sol = qpsolvers.solve_problem(qpsolvers.Problem(P, q, None, None, A, b, lb, ub), solver="qp_core", mode="exact")
    assert sol.found and sol.is_optimal(1e-9)


# ------------------------------------------------------- input handling


def test_layouts_dtypes_and_sparse_agree():
    rng = np.random.default_rng(7)
    P, q, G, h, A, b, lb, ub = random_problem(rng, 8, 12, 2, True)
    ref = qp_core.solve_qp(P, q, G, h, A, b, lb, ub)
    assert ref is not None
    Gf = np.asfortranarray(G)
    Pf = np.asfortranarray(P)
    Gs = np.zeros((G.shape[0], 2 * G.shape[1]))
    Gs[:, ::2] = G
    x = qp_core.solve_qp(Pf, q, Gf, h, A, b, lb, ub)
    np.testing.assert_allclose(x, ref, atol=1e-12)
    x = qp_core.solve_qp(P, q, Gs[:, ::2], h, A, b, lb, ub)  # strided view
    np.testing.assert_allclose(x, ref, atol=1e-12)
    x = qp_core.solve_qp(sp.csc_matrix(P), q, sp.csr_matrix(G), h, sp.csc_matrix(A), b, lb, ub)
    np.testing.assert_allclose(x, ref, atol=1e-12)
    x = qp_core.solve_qp(P.tolist(), q.tolist(), G, h.reshape(-1, 1), A, b, lb, ub)
    np.testing.assert_allclose(x, ref, atol=1e-12)
    xi = qp_core.solve_qp(np.eye(2, dtype=int), np.array([-1, -1]), np.array([[1, 1]]), np.array([1]))
    np.testing.assert_allclose(xi, [0.5, 0.5], atol=1e-12)
    xf = qp_core.solve_qp(np.eye(2, dtype=np.float32), np.array([-1.0, -1.0], dtype=np.float32))
    np.testing.assert_allclose(xf, [1.0, 1.0], atol=1e-12)
    # infinite bounds are no bounds
    x = qp_core.solve_qp(np.eye(2), np.array([-1.0, -1.0]), np.eye(2), np.array([np.inf, 0.5]), lb=np.full(2, -np.inf), ub=np.full(2, np.inf))
    np.testing.assert_allclose(x, [1.0, 0.5], atol=1e-12)


def test_verbose_and_limits(capsys):
    P, q, A, b, lb, ub = hand_problem()
    x = qp_core.solve_qp(P, q, A=A, b=b, lb=lb, ub=ub, verbose=True, max_iter=10**30)
    np.testing.assert_allclose(x, [0.3, 0.7], atol=1e-12)
    out = capsys.readouterr().out
    assert out.startswith("qp_core: optimal,") and "iterations" in out
    sol = qp_core.solve_problem(qpsolvers.Problem(np.eye(2), q, np.eye(2), np.zeros(2)), time_budget=0.0)
    assert sol.extras["status"] in ("time_limit", "optimal")
    assert qp_core.solve_qp(np.zeros((0, 0)), np.zeros(0)).shape == (0,)
    x = qp_core.solve_qp(np.eye(2), q, np.zeros((0, 2)), np.zeros(0))  # no rows
    np.testing.assert_allclose(x, [-1.0, -1.0], atol=1e-12)


def test_settings_are_used():
    P, q, A, b, lb, ub = hand_problem()
    for mode in ("exact", "add_only"):
        for backend in ("cholesky", "gram_schmidt", "gram"):
            sol = qp_core.solve_problem(qpsolvers.Problem(P, q, None, None, A, b, lb, ub), mode=mode, backend=backend, max_iter=50, time_budget=1.0, feas_tol=1e-8, dual_tol=1e-8)
            assert sol.extras["backend"] == backend
            np.testing.assert_allclose(sol.x, [0.3, 0.7], atol=1e-9)


def _raises(fragment, f, *args, **kwargs):
    with pytest.raises(QpError) as info:
        f(*args, **kwargs)
    assert isinstance(info.value, ValueError)
    assert fragment in str(info.value), str(info.value)
    return str(info.value)


I2, Q2 = np.eye(2), np.array([1.0, 1.0])
NAN, INF = np.nan, np.inf


@pytest.mark.parametrize(
    "fragment, args, kwargs",
    [
        # unknown and bad settings
        ("unknown setting: eps_abs", (I2, Q2), {"eps_abs": 1e-9}),
        ("unknown settings: bar, foo", (I2, Q2), {"foo": 1, "bar": 2}),
        ("mode:", (I2, Q2), {"mode": "fast"}),
        ("backend:", (I2, Q2), {"backend": "qr"}),
        ("max_iter:", (I2, Q2), {"max_iter": 0}),
        ("max_iter:", (I2, Q2), {"max_iter": 2.5}),
        ("time_budget:", (I2, Q2), {"time_budget": -1.0}),
        ("time_budget: expected at most 1e12 seconds", (I2, Q2), {"time_budget": 1e300}),
        ("time_budget:", (I2, Q2), {"time_budget": "1"}),
        ("max_iter:", (I2, Q2), {"max_iter": True}),
        ("feas_tol:", (I2, Q2), {"feas_tol": 0.0}),
        ("dual_tol:", (I2, Q2), {"dual_tol": NAN}),
        # dtypes and ranks
        ("P: expected real numbers", (I2.astype(complex), Q2), {}),
        ("q: expected real numbers", (I2, np.array(["a", "b"])), {}),
        ("q: not an array of numbers", (I2, [[1.0], [1.0, 2.0]]), {}),
        ("P: expected a 2-D array", (np.ones(4), np.ones(4)), {}),
        ("P: expected a 2-D array", (np.ones((2, 2, 1)), Q2), {}),
        ("q: expected a 1-D array", (I2, np.ones((2, 2))), {}),
        ("P: missing", (None, Q2), {}),
        # shapes
        ("P: wrong shape, expected (2, 2), got (2, 3)", (np.ones((2, 3)), Q2), {}),
        ("P: wrong shape, expected (3, 3), got (2, 2)", (I2, np.ones(3)), {}),
        ("G: wrong dimension, expected 2 columns, got 3", (I2, Q2, np.ones((1, 3)), np.ones(1)), {}),
        ("h: wrong dimension, expected 1, got 2", (I2, Q2, np.ones((1, 2)), np.ones(2)), {}),
        ("A: wrong dimension, expected 2 columns, got 1", (I2, Q2), {"A": np.ones((1, 1)), "b": np.ones(1)}),
        ("b: wrong dimension, expected 1, got 3", (I2, Q2), {"A": np.ones((1, 2)), "b": np.ones(3)}),
        ("lb: wrong dimension, expected 2, got 1", (I2, Q2), {"lb": np.ones(1)}),
        ("ub: wrong dimension, expected 2, got 3", (I2, Q2), {"ub": np.ones(3)}),
        ("h: missing, G is given", (I2, Q2, np.ones((1, 2))), {}),
        ("A: missing, b is given", (I2, Q2), {"b": np.ones(1)}),
        # values
        ("P: non-finite number at [1][0]", (np.array([[1.0, 0.0], [NAN, 1.0]]), Q2), {}),
        ("q: non-finite number at index 1", (I2, np.array([0.0, INF])), {}),
        ("G: non-finite number at [0][1]", (I2, Q2, np.array([[1.0, NAN]]), np.ones(1)), {}),
        ("A: non-finite number at [0][0]", (I2, Q2), {"A": np.array([[INF, 1.0]]), "b": np.ones(1)}),
        ("h: NaN at index 0", (I2, Q2, np.ones((1, 2)), np.array([NAN])), {}),
        ("b: NaN at index 0", (I2, Q2), {"A": np.ones((1, 2)), "b": np.array([NAN])}),
        ("h: entry at index 1 is -infinity", (I2, Q2, np.eye(2), np.array([1.0, -INF])), {}),
        ("b: entry at index 0 is infinite", (I2, Q2), {"A": np.ones((1, 2)), "b": np.array([INF])}),
        ("lb: NaN at index 1", (I2, Q2), {"lb": np.array([0.0, NAN])}),
        ("lb/ub: lower bound 2 > upper bound 1 at index 0", (I2, Q2), {"lb": np.array([2.0, 0.0]), "ub": np.array([1.0, 1.0])}),
        ("lb: lower bound at index 1 is +infinity", (I2, Q2), {"lb": np.array([0.0, INF])}),
        ("ub: upper bound at index 0 is -infinity", (I2, Q2), {"ub": np.array([-INF, 0.0])}),
        ("P: not symmetric, P[1][0] != P[0][1]", (np.array([[1.0, 0.0], [1.0, 1.0]]), Q2), {}),
        ("P: not positive semidefinite", (np.diag([1.0, -1.0]), Q2), {}),
        ("initvals: wrong dimension, expected 2, got 3", (I2, Q2), {"initvals": np.zeros(3)}),
        ("initvals: non-finite number at index 0", (I2, Q2), {"initvals": np.array([NAN, 0.0])}),
    ],
)
def test_bad_input(fragment, args, kwargs):
    _raises(fragment, qp_core.solve_qp, *args, **kwargs)


def test_bad_input_problem_and_solver():
    bad = qpsolvers.Problem(I2, Q2, None, None, None, None, np.array([2.0, 0.0]), np.array([1.0, 1.0]))
    _raises("lb/ub: lower bound 2 > upper bound 1", qp_core.solve_problem, bad)
    _raises("unknown setting: verbose_level", qp_core.solve_problem, qpsolvers.Problem(I2, Q2), verbose_level=1)
    s = qp_core.Solver(I2, Q2, np.ones((1, 2)), np.ones(1), lb=np.zeros(2))
    _raises("q: wrong shape, expected (2,), got (3,)", s.update, q=np.ones(3))
    _raises("G: wrong shape, expected (1, 2), got (2, 2)", s.update, G=np.ones((2, 2)))
    _raises("A: the solver was built without A/b", s.update, A=np.ones((1, 2)))
    _raises("h: NaN at index 0", s.update, h=np.array([NAN]))
    _raises("working_set[0]: row 3 does not exist", setattr, s, "working_set", [(3, "lower")])
    _raises("working_set[1]: unknown side 'left'", setattr, s, "working_set", [(0, "upper"), (1, "left")])
    _raises("working_set[0]: row -1 is not a row number", setattr, s, "working_set", [(-1, "upper")])
    _raises("working_set: expected a sequence", setattr, s, "working_set", 5)
    _raises("unknown setting: tol", qp_core.Solver, I2, Q2, tol=1.0)
    s2 = qp_core.Solver(I2, Q2)
    _raises("lb: the solver was built without a box", s2.update, lb=np.zeros(2))
    # the failed updates changed nothing
    sol = s.solve()
    np.testing.assert_allclose(sol.x, qp_core.solve_qp(I2, Q2, np.ones((1, 2)), np.ones(1), lb=np.zeros(2)), atol=1e-12)


def test_failed_matrix_update_changes_nothing():
    rng = np.random.default_rng(8)
    P, G, h, lb, ub = mpc_like(rng)
    q = rng.standard_normal(10)
    s = qp_core.Solver(P, q, G, h, lb=lb, ub=ub)
    before = s.solve().x.copy()
    bad = P.copy()
    bad[0, 1] += 1.0
    # q is valid, P is not symmetric: neither is applied
    _raises("P: not symmetric", s.update, q=q + 1.0, P=bad)
    np.testing.assert_allclose(s.solve(warm=False).x, before, atol=1e-12)
    np.testing.assert_allclose(s.problem.q, q)
    indefinite = -np.eye(10)
    _raises("P: not positive semidefinite", s.update, P=indefinite)
    np.testing.assert_allclose(s.solve(warm=False).x, before, atol=1e-12)


def test_failed_update_changes_nothing():
    s = qp_core.Solver(I2, np.array([-1.0, -1.0]), np.ones((1, 2)), np.ones(1), lb=np.zeros(2), ub=np.ones(2))
    before = s.solve().x.copy()
    # q is valid, the box is not: neither is applied
    _raises("lb/ub: lower bound 2 > upper bound 1", s.update, q=np.array([-2.0, 0.0]), lb=np.array([2.0, 0.0]))
    np.testing.assert_allclose(s.solve(warm=False).x, before, atol=1e-12)
    np.testing.assert_allclose(s.problem.q, [-1.0, -1.0])


# ----------------------------------------------------------- sequences


def mpc_like(rng, n=10, m=16):
    M = rng.standard_normal((n, n))
    P = M @ M.T + np.eye(n)
    G = rng.standard_normal((m, n))
    h = np.ones(m)
    lb, ub = -np.ones(n), np.ones(n)
    return P, G, h, lb, ub


def test_warm_start_sequence():
    rng = np.random.default_rng(11)
    n, m = 10, 16
    P, G, h, lb, ub = mpc_like(rng, n, m)
    q = 3.0 * rng.standard_normal(n)
    s = qp_core.Solver(P, q, G, h, lb=lb, ub=ub)
    first = s.solve()
    assert first.found and first.extras["start"] == "cold"
    starts, warm_iters, cold_iters = [], 0, 0
    for k in range(30):
        q = q + 0.3 * rng.standard_normal(n)
        h2 = h + 0.05 * np.sin(k) * np.ones(m)
        s.update(q=q, h=h2)
        sol = s.solve()
        ref = qp_core.solve_problem(qpsolvers.Problem(P, q, G, h2, None, None, lb, ub))
        assert sol.found and ref.found
        np.testing.assert_allclose(sol.x, ref.x, atol=1e-9)
        np.testing.assert_allclose(sol.z, ref.z, atol=1e-8)
        np.testing.assert_allclose(sol.z_box, ref.z_box, atol=1e-8)
        assert sol.is_optimal(1e-8)
        starts.append(sol.extras["start"])
        warm_iters += sol.extras["iterations"] + sol.extras["phase1_iterations"]
        cold_iters += ref.extras["iterations"] + ref.extras["phase1_iterations"]
        # the working set matches the multipliers
        ws = dict(s.working_set)
        for i in np.flatnonzero(np.abs(sol.z) > 1e-8):
            assert ws.get(int(i)) == "upper"
    assert set(starts) <= {"warm", "warm_set", "repaired"}
    assert starts.count("warm") + starts.count("warm_set") > 0
    assert warm_iters < cold_iters


def test_update_matrices_in_place_and_repair():
    rng = np.random.default_rng(5)
    P, G, h, lb, ub = mpc_like(rng)
    q = 4.0 * rng.standard_normal(10)
    s = qp_core.Solver(P, q, G, h, lb=lb, ub=ub, backend="cholesky")
    s.solve()
    ws = s.working_set
    assert ws and all(side in ("lower", "upper") for _, side in ws)
    native = s._native
    P2 = P + 0.5 * np.eye(10)
    G2 = G * 1.1
    s.update(P=P2, G=G2)
    assert s._native is native  # the same-shape update, no new solver
    assert s.working_set == ws  # kept through the update
    assert s.backend == "cholesky"
    sol = s.solve()
    ref = qp_core.solve_qp(P2, q, G2, h, lb=lb, ub=ub)
    np.testing.assert_allclose(sol.x, ref, atol=1e-9)
    # Tighten the bounds so that the last point violates them: repaired.
    s.update(lb=sol.x + 0.01, ub=np.full(10, 2.0))
    sol2 = s.solve()
    assert sol2.extras["start"] == "repaired"
    ref2 = qp_core.solve_qp(P2, q, G2, h, lb=sol.x + 0.01, ub=np.full(10, 2.0))
    if ref2 is None:
        assert not sol2.found
    else:
        np.testing.assert_allclose(sol2.x, ref2, atol=1e-9)
    # A cold solve and a chosen working set give the same answer.
    cold = s.solve(warm=False)
    assert cold.extras["start"] == "cold"
    s.working_set = cold_ws = s.working_set
    again = s.solve()
    # The chosen working set's minimiser is feasible: the start.
    assert again.extras["start"] == "warm_set"
    assert s.working_set == cold_ws
    np.testing.assert_allclose(again.x, cold.x, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_one_shot_presolve_names_the_rows_as_given(seed):
    # Two-sided rows written as G x <= h pairs (a, -a) and the box written
    # as rows +-e_j, +-2 e_j: the one-shot functions merge them and report
    # z on the rows as given; the same problem on a backend of one's own
    # (no presolve) and DAQP agree.
    rng = np.random.default_rng([7, seed])
    n, k = 6, 4
    M = rng.standard_normal((n, n))
    P, q = M @ M.T + 0.1 * np.eye(n), 10.0 * rng.standard_normal(n)
    x0 = 0.3 * rng.standard_normal(n)
    C = rng.standard_normal((k, n))
    lo, hi = C @ x0 - 0.1, C @ x0 + 0.1
    E = np.eye(n) * rng.choice([1.0, 2.0], n)[:, None]
    G = np.vstack([C, E, -C, -E])  # [G1; -G1]: pairs half the rows apart
    h = np.concatenate([hi, E @ x0 + 0.2, -lo, -(E @ x0) + 0.2])
    problem = qpsolvers.Problem(P, q, G, h)
    sol = qp_core.solve_problem(problem)
    plain = qp_core.solve_problem(problem, backend="cholesky")
    assert sol.found and plain.found
    np.testing.assert_allclose(sol.x, plain.x, atol=1e-9 * (1 + np.abs(plain.x).max()))
    np.testing.assert_allclose(sol.z, plain.z, atol=1e-7 * (1 + np.abs(plain.z).max()))
    assert np.all(sol.z >= -1e-12) and np.count_nonzero(sol.z) > 0
    assert sol.dual_residual() < 1e-8 * (1 + np.abs(q).max())
    assert sol.primal_residual() < 1e-9 * (1 + np.abs(h).max())
    # A start point goes through the same presolve.
    warm = qp_core.solve_problem(problem, initvals=x0)
    assert warm.extras["start"] in ("warm", "repaired")
    np.testing.assert_allclose(warm.x, sol.x, atol=1e-9 * (1 + np.abs(sol.x).max()))
    if "daqp" in qpsolvers.available_solvers:
        ref = qpsolvers.solve_problem(problem, solver="daqp", primal_tol=1e-12, dual_tol=1e-12)
        np.testing.assert_allclose(sol.z, ref.z, atol=1e-6 * (1 + np.abs(ref.z).max()))


def test_one_shot_native_solves_once():
    from qp_core._qp_core import OneShotSolver

    one = OneShotSolver(np.eye(2), np.array([-1.0, -1.0]), None, None, None, None, None, None, "exact", None, None, 1e-9, 1e-9)
    assert one.backend == "cholesky" and one.setup_time > 0
    assert one.solve()[0] == "optimal"
    _raises("solved already", one.solve)
    _raises("initvals", OneShotSolver(np.eye(2), np.zeros(2), None, None, None, None, None, None, "exact", None, None, 1e-9, 1e-9).solve_warm, np.zeros(3))


def test_initvals_and_settings_change():
    P, q, A, b, lb, ub = hand_problem()
    sol = qp_core.solve_problem(qpsolvers.Problem(P, q, None, None, A, b, lb, ub), initvals=np.array([0.5, 0.5]))
    assert sol.extras["start"] in ("warm", "repaired")
    np.testing.assert_allclose(sol.x, [0.3, 0.7], atol=1e-12)
    s = qp_core.Solver(P, q, A=A, b=b, lb=lb, ub=ub)
    s.set_settings(mode="add_only", max_iter=100)
    np.testing.assert_allclose(s.solve().x, [0.3, 0.7], atol=1e-9)
    _raises("backend: fixed at construction", s.set_settings, backend="gram_schmidt" if s.backend != "gram_schmidt" else "gram")


def test_docs_and_stubs():
    for f in (qp_core.solve_qp, qp_core.solve_problem, qp_core.Solver, qp_core.Solver.update, qp_core.Solver.solve, qp_core.register):
        assert f.__doc__ and len(f.__doc__) > 80
    import importlib.resources

    assert qp_core.__version__ not in ("", "unknown")
    files = importlib.resources.files("qp_core")
    assert (files / "__init__.pyi").is_file() and (files / "py.typed").is_file()
