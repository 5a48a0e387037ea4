"""Hierarchical QP cascade (thesis (5.16)-(5.19), Algorithm 2): strict priorities and slacks.

The cascade is lexicographically exact: it is compared with the closed form (5.13) on
random equality hierarchies to 1e-8, feasible tasks are met to rounding error and a
lower level never degrades a higher one (today's reports are taken at the returned qdot).
"""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit_tiago.wbc.cascade import HierarchicalQP
from lfdkit_tiago.wbc.qp import LevelQP
from lfdkit_tiago.wbc.tasks import JointLimitTask, TaskRows, WbcState

N = 8


class FixedTask:
    """A task with given rows (for tests)."""

    def __init__(self, name, J=None, xd=None, A=None, b=None):
        self.name = name
        self.J = np.zeros((0, N)) if J is None else np.atleast_2d(J)
        self.xd = np.zeros(0) if xd is None else np.atleast_1d(xd)
        self.A = np.zeros((0, N)) if A is None else np.atleast_2d(A)
        self.b = np.zeros(0) if b is None else np.atleast_1d(b)
        self.n_eq, self.n_ineq = self.J.shape[0], self.A.shape[0]

    def rows(self, state):
        return TaskRows(self.J, self.xd, self.A, self.b)


def _levels(rng):
    lim = JointLimitTask(-np.ones(N), np.ones(N), 0.5 * np.ones(N))
    coll = FixedTask("coll", A=rng.normal(size=(2, N)), b=[0.05, -0.02])
    ee = FixedTask("ee", J=rng.normal(size=(6, N)), xd=rng.normal(size=6))
    torso = FixedTask("torso", J=np.eye(N)[:1], xd=[0.3])
    elbow = FixedTask("elbow", J=rng.normal(size=(3, N)), xd=rng.normal(size=3))
    return [[lim], [coll], [ee], [torso], [elbow]]


def test_fast_path_matches_cvxpy_solve():
    rng = np.random.default_rng(3)
    qp = LevelQP(N, 6, 4, 16)
    v = dict(H=rng.normal(size=(6, N)), r=rng.normal(size=6), G=rng.normal(size=(4, N)), h=0.1 * rng.normal(size=4),
             Gp=rng.normal(size=(16, N)), hp=np.abs(rng.normal(size=16)), c=0.01 * rng.normal(size=N))
    a, b = qp.solve(shortcut=False, **v), qp.solve_cvxpy(**v)
    np.testing.assert_allclose(a.u, b.u, atol=1e-6)
    np.testing.assert_allclose(a.w, b.w, atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lower_levels_never_degrade_higher_ones(seed):
    rng = np.random.default_rng(seed)
    levels = _levels(rng)
    state = WbcState(q=rng.uniform(-0.9, 0.9, N))
    full = HierarchicalQP(N, levels).solve(state)
    for k in range(1, len(levels)):
        top = HierarchicalQP(N, levels[:k]).solve(state)
        for i in range(k):
            # equality residuals and inequality slacks (at the returned qdot) of the first k levels are unchanged
            assert full.levels[i].eq_residual <= top.levels[i].eq_residual + 1e-9
            assert full.levels[i].slack <= top.levels[i].slack + 1e-9
    # hard limits are met exactly
    rows = levels[0][0].rows(state)
    assert np.all(rows.ineq_A @ full.qdot <= rows.ineq_b + 1e-12)


def test_ee_task_conflicting_with_limits_is_met_as_closely_as_possible():
    lim = JointLimitTask(-np.ones(N), np.ones(N), 0.5 * np.ones(N))
    # asks joint 0 to move at 2 rad/s; limits allow 0.5
    ee = FixedTask("ee", J=np.eye(N)[:1], xd=[2.0])
    res = HierarchicalQP(N, [[lim], [ee]]).solve(WbcState(q=np.zeros(N)))
    assert res.qdot[0] == pytest.approx(0.5, abs=1e-12)
    assert res.levels[0].slack < 1e-12
    assert res.levels[1].eq_residual == pytest.approx(1.5, abs=1e-12)
    np.testing.assert_allclose(res.qdot[1:], 0.0, atol=1e-12)  # min norm (5.17) in the free joints


def test_infeasible_inequalities_take_least_violation():
    e0 = np.eye(N)[0]
    contradictory = FixedTask("both", A=np.vstack([e0, -e0]), b=[-1.0, -1.0])  # qd0 <= -1 and qd0 >= 1
    follower = FixedTask("follow", J=np.eye(N)[:1], xd=[5.0])
    res = HierarchicalQP(N, [[contradictory], [follower]]).solve(WbcState(q=np.zeros(N)))
    assert res.qdot[0] == pytest.approx(0.0, abs=1e-9)  # the lower task cannot pull it away
    assert res.levels[0].slack == pytest.approx(np.sqrt(2.0), abs=1e-9)


def test_redundant_equalities_keep_the_null_space():
    # the same row twice in one level, then a task in the remaining null space
    J = np.eye(N)[:2]
    a = FixedTask("a", J=np.vstack([J, J]), xd=[0.1, 0.2, 0.1, 0.2])
    b = FixedTask("b", J=np.eye(N)[1:4], xd=[9.0, 0.3, 0.4])
    res = HierarchicalQP(N, [[a], [b]]).solve(WbcState(q=np.zeros(N)))
    np.testing.assert_allclose(res.qdot, [0.1, 0.2, 0.3, 0.4, 0, 0, 0, 0], atol=1e-12)


def test_baselines_agree_with_the_cascade_when_tasks_are_compatible():
    from lfdkit_tiago.wbc.baselines import WeightedQP, nullspace_projection

    rng = np.random.default_rng(5)
    lim = JointLimitTask(-10 * np.ones(N), 10 * np.ones(N), 50 * np.ones(N))
    a = FixedTask("a", J=rng.normal(size=(3, N)), xd=rng.normal(size=3))
    b = FixedTask("b", J=rng.normal(size=(2, N)), xd=rng.normal(size=2))
    state = WbcState(q=np.zeros(N))
    casc = HierarchicalQP(N, [[lim], [a], [b]]).solve(state).qdot
    ns = nullspace_projection([a, b], state, N, damping=1e-8)
    wq = WeightedQP(N, [lim], [(a, 1e4), (b, 1.0)], eps=1e-8).solve(state)
    for qd in (casc, ns, wq):  # 5 rows on 8 joints: every method meets both tasks
        np.testing.assert_allclose(a.J @ qd, a.xd, atol=1e-4)
        np.testing.assert_allclose(b.J @ qd, b.xd, atol=1e-4)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_shortcut_gives_the_same_cascade(seed):
    rng = np.random.default_rng(seed)
    levels = _levels(rng)
    for q in (rng.uniform(-0.9, 0.9, N), np.full(N, 0.999)):  # inside, and at the limits
        state = WbcState(q=q)
        a = HierarchicalQP(N, levels, shortcut=True).solve(state).qdot
        b = HierarchicalQP(N, levels, shortcut=False).solve(state).qdot
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_shortcut_is_taken_when_inequalities_are_inactive():
    qp = LevelQP(N, 3, 0, 4)
    rng = np.random.default_rng(0)
    v = dict(H=rng.normal(size=(3, N)), r=rng.normal(size=3), Gp=np.zeros((4, N)), hp=np.ones(4), c=np.zeros(N))
    a = qp.solve(**v)
    b = qp.solve(shortcut=False, **v)
    assert a.method == "closed_form" and b.method == "polished"
    # both are least-squares solutions (H u = r: 3 rows, 8 unknowns); the shortcut's is the min-norm one
    np.testing.assert_allclose(v["H"] @ a.u, v["r"], atol=1e-12)
    np.testing.assert_allclose(v["H"] @ b.u, v["r"], atol=1e-12)
    np.testing.assert_allclose(a.u, np.linalg.pinv(v["H"]) @ v["r"], atol=1e-12)


@pytest.mark.parametrize("jac", [np.zeros((6, N - 1)), np.zeros((3, N)), np.zeros((6, N + 2)), np.full((6, N), np.nan)])
def test_wrong_or_non_finite_jacobian_is_an_error_naming_the_task(jac):
    """A (6, 7) Jacobian used to fail inside numpy/cvxpy with no hint of which task or array."""
    from lfdkit_tiago.wbc.tasks import PoseTask

    qp = HierarchicalQP(N, [[PoseTask(N)]])
    with pytest.raises(ValueError, match=r"WBC task 'ee_pose'"):
        qp.solve(WbcState(q=np.zeros(N), ee_pose=np.eye(4), ee_jac=jac))


@pytest.mark.parametrize("kp, kr", [(-1.0, 10.0), (10.0, float("nan"))])
def test_negative_or_nan_pose_gains_are_rejected(kp, kr):
    from lfdkit_tiago.wbc.tasks import PoseTask

    with pytest.raises(ValueError, match="gains"):
        PoseTask(N, kp=kp, kr=kr)


# ---------------------------------------------------------------- exactness (issue 9, point 4)
def _pinv(M, tol=1e-10):
    """Undamped pseudo-inverse (5.12) by SVD; singular values below tol (absolute) are zero."""
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    keep = s > tol
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def _closed_form(tasks):
    """Recursive task-priority solution (5.10)-(5.13) with exact pseudo-inverses."""
    qd, JA, Nproj = np.zeros(N), np.zeros((0, N)), np.eye(N)
    for t in tasks:
        qd = qd + _pinv(t.J @ Nproj) @ (t.xd - t.J @ qd)  # (5.13)
        JA = np.vstack([JA, t.J])  # (5.11)
        Nproj = np.eye(N) - _pinv(JA) @ JA  # (5.10)
    return qd


def _random_equality_hierarchy(rng):
    """2-4 levels of 1-4 random rows on 8 joints (over-determined in total about half the time)."""
    return [FixedTask(f"t{i}", J=rng.normal(size=(m, N)), xd=rng.normal(size=m))
            for i, m in enumerate(rng.integers(1, 5, size=rng.integers(2, 5)))]


@pytest.mark.parametrize("shortcut", [True, False])
@pytest.mark.parametrize("limits_on_top", [False, True])
def test_random_equality_hierarchies_match_the_closed_form(shortcut, limits_on_top):
    """eps ||qdot||^2 on every level used to give a relative error of 1e-4 (median) up to ~1."""
    lim = JointLimitTask(-1e3 * np.ones(N), 1e3 * np.ones(N), 1e3 * np.ones(N))  # inactive: Clarabel still sees it
    errors = []
    for seed in range(30):
        tasks = _random_equality_hierarchy(np.random.default_rng(seed))
        levels = ([[lim]] if limits_on_top else []) + [[t] for t in tasks]
        qd = HierarchicalQP(N, levels, shortcut=shortcut).solve(WbcState(q=np.zeros(N))).qdot
        ref = _closed_form(tasks)
        errors.append(np.linalg.norm(qd - ref) / np.linalg.norm(ref))
    assert max(errors) < 1e-8, f"relative errors: median {np.median(errors):.1e}, max {max(errors):.1e}"


def _ill_conditioned_pair(rng):
    """Level 1: 4 rows; level 2: 3 rows nearly in level 1's row space (J2 N1 has singular values ~1e-2)."""
    J1 = rng.normal(size=(4, N))
    J2 = rng.normal(size=(3, 4)) @ J1 + 1e-2 * rng.normal(size=(3, N))
    return FixedTask("a", J=J1, xd=rng.normal(size=4)), FixedTask("b", J=J2, xd=rng.normal(size=3))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("shortcut", [True, False])
def test_feasible_level_two_task_has_no_residual(seed, shortcut):
    """7 rows on 8 joints are jointly feasible: both tasks must be met, whatever the conditioning."""
    a, b = _ill_conditioned_pair(np.random.default_rng(seed))
    lim = JointLimitTask(-1e3 * np.ones(N), 1e3 * np.ones(N), 1e3 * np.ones(N))
    res = HierarchicalQP(N, [[lim], [a], [b]], shortcut=shortcut).solve(WbcState(q=np.zeros(N)))
    assert res.levels[1].eq_residual < 1e-9
    assert res.levels[2].eq_residual < 1e-9 * max(1.0, np.linalg.norm(res.qdot))
    np.testing.assert_allclose(res.qdot, _closed_form([a, b]), rtol=1e-8, atol=1e-10)


def test_feasible_level_two_task_is_met_next_to_an_active_limit():
    """Min-norm would split 0.4 rad/s over joints 0 and 1; joint 0 is limited to 0.1, joint 1 takes the rest."""
    vmax = np.ones(N)
    vmax[0] = 0.1
    lim = JointLimitTask(-np.ones(N), np.ones(N), vmax)
    task = FixedTask("sum", J=np.r_[1.0, 1.0, np.zeros(N - 2)], xd=[0.4])
    for shortcut in (True, False):
        res = HierarchicalQP(N, [[lim], [task]], shortcut=shortcut).solve(WbcState(q=np.zeros(N)))
        assert res.levels[1].eq_residual < 1e-12
        assert res.levels[0].slack < 1e-12
        np.testing.assert_allclose(res.qdot, np.r_[0.1, 0.3, np.zeros(N - 2)], atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_feasible_level_one_inequality_gets_no_slack(seed):
    """A feasible inequality level that excludes qdot = 0, then a task pulling across it."""
    rng = np.random.default_rng(2000 + seed)
    A = rng.normal(size=(4, N))
    b = A @ rng.normal(size=N) - 0.1 * np.abs(rng.normal(size=4))  # strictly feasible
    b[0] = -abs(b[0]) - 0.5  # row 0 excludes qdot = 0
    ineq = FixedTask("ineq", A=A, b=b)
    pull = FixedTask("pull", J=rng.normal(size=(3, N)), xd=rng.normal(size=3))
    for shortcut in (True, False):
        res = HierarchicalQP(N, [[ineq], [pull]], shortcut=shortcut).solve(WbcState(q=np.zeros(N)))
        assert res.levels[0].slack < 1e-12
        assert np.max(A @ res.qdot - b) < 1e-12


def test_min_norm_stage_picks_the_smallest_optimal_qdot():
    """(5.17) over the final set with an active limit: compared with cvxpy on that set."""
    import cvxpy as cp

    rng = np.random.default_rng(7)
    vmax = 0.2 * np.ones(N)
    lim = JointLimitTask(-np.ones(N), np.ones(N), vmax)
    task = FixedTask("t", J=rng.normal(size=(3, N)), xd=rng.normal(size=3))
    res = HierarchicalQP(N, [[lim], [task]]).solve(WbcState(q=np.zeros(N)))
    x = cp.Variable(N)
    cons = [cp.abs(x) <= vmax, task.J @ x == task.J @ res.qdot]
    cp.Problem(cp.Minimize(cp.sum_squares(x)), cons).solve(solver=cp.CLARABEL)
    np.testing.assert_allclose(res.qdot, x.value, atol=1e-6)
    # and the task is met as well as the limits allow (level-2 optimum, checked independently)
    y = cp.Variable(N)
    cp.Problem(cp.Minimize(cp.sum_squares(task.J @ y - task.xd)), [cp.abs(y) <= vmax]).solve(solver=cp.CLARABEL)
    assert res.levels[1].eq_residual <= np.linalg.norm(task.J @ y.value - task.xd) + 1e-7


def test_polished_level_is_a_kkt_point():
    """Clarabel's answer, polished, meets the KKT conditions to rounding error and matches cvxpy."""
    rng = np.random.default_rng(11)
    qp = LevelQP(N, 3, 4, 6)
    v = dict(H=rng.normal(size=(3, N)), r=rng.normal(size=3), G=rng.normal(size=(4, N)), h=-np.abs(rng.normal(size=4)),
             Gp=rng.normal(size=(6, N)), hp=0.2 * np.abs(rng.normal(size=6)), d=np.zeros(N))
    sol = qp.solve(shortcut=False, **v)
    assert sol.method == "polished"
    ref = qp.solve_cvxpy(**v)
    np.testing.assert_allclose(v["H"] @ sol.u, v["H"] @ ref.u, atol=1e-6)
    assert np.all(v["Gp"] @ sol.u <= v["hp"] + 1e-12)
    np.testing.assert_allclose(sol.w, np.maximum(0.0, v["G"] @ sol.u - v["h"]), atol=0)


def test_warm_started_ticks_equal_cold_ones():
    """Last tick's point / active set are reused only where certified: a drifting sequence gives the cold answers."""
    rng = np.random.default_rng(4)
    levels = _levels(rng)
    levels[0][0] = JointLimitTask(-np.ones(N), np.ones(N), 0.3 * np.ones(N))
    warm = HierarchicalQP(N, levels)
    q = rng.uniform(-0.9, 0.9, N)
    methods = set()
    for _ in range(15):
        q = np.clip(q + 0.01 * rng.normal(size=N), -0.999, 0.999)
        a = warm.solve(WbcState(q=q))
        b = HierarchicalQP(N, levels).solve(WbcState(q=q))  # fresh instance: nothing to warm-start from
        methods |= {lv.method for lv in a.levels}
        np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-9)
        for la, lb in zip(a.levels, b.levels):
            assert la.eq_residual == pytest.approx(lb.eq_residual, abs=1e-9)
            assert la.slack == pytest.approx(lb.slack, abs=1e-9)
    assert methods & {"warm_start", "warm_active_set"}  # the warm paths were exercised
