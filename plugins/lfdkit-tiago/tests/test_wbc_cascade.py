"""Hierarchical QP cascade (thesis (5.16)-(5.19), Algorithm 2): strict priorities and slacks."""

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
    for k in range(1, len(levels)):
        top = HierarchicalQP(N, levels[:k]).solve(state)
        full = HierarchicalQP(N, levels).solve(state)
        for i in range(k):
            # equality residuals and inequality slacks of the first k levels are unchanged
            assert full.levels[i].eq_residual <= top.levels[i].eq_residual + 1e-5
            assert full.levels[i].slack <= top.levels[i].slack + 1e-5
    # hard limits are met exactly
    full = HierarchicalQP(N, levels).solve(state)
    rows = levels[0][0].rows(state)
    assert np.all(rows.ineq_A @ full.qdot <= rows.ineq_b + 1e-6)


def test_ee_task_conflicting_with_limits_is_met_as_closely_as_possible():
    lim = JointLimitTask(-np.ones(N), np.ones(N), 0.5 * np.ones(N))
    # asks joint 0 to move at 2 rad/s; limits allow 0.5
    ee = FixedTask("ee", J=np.eye(N)[:1], xd=[2.0])
    res = HierarchicalQP(N, [[lim], [ee]]).solve(WbcState(q=np.zeros(N)))
    assert res.qdot[0] == pytest.approx(0.5, abs=1e-5)
    assert res.levels[0].slack < 1e-6
    assert res.levels[1].eq_residual == pytest.approx(1.5, abs=1e-4)


def test_infeasible_inequalities_take_least_violation():
    e0 = np.eye(N)[0]
    contradictory = FixedTask("both", A=np.vstack([e0, -e0]), b=[-1.0, -1.0])  # qd0 <= -1 and qd0 >= 1
    follower = FixedTask("follow", J=np.eye(N)[:1], xd=[5.0])
    res = HierarchicalQP(N, [[contradictory], [follower]]).solve(WbcState(q=np.zeros(N)))
    assert res.qdot[0] == pytest.approx(0.0, abs=1e-5)  # the lower task cannot pull it away
    assert res.levels[0].slack == pytest.approx(np.sqrt(2.0), abs=1e-4)


def test_redundant_equalities_keep_the_null_space():
    # the same row twice in one level, then a task in the remaining null space
    J = np.eye(N)[:2]
    a = FixedTask("a", J=np.vstack([J, J]), xd=[0.1, 0.2, 0.1, 0.2])
    b = FixedTask("b", J=np.eye(N)[1:4], xd=[9.0, 0.3, 0.4])
    res = HierarchicalQP(N, [[a], [b]]).solve(WbcState(q=np.zeros(N)))
    np.testing.assert_allclose(res.qdot[:4], [0.1, 0.2, 0.3, 0.4], atol=1e-4)


def test_baselines_agree_with_the_cascade_when_tasks_are_compatible():
    from lfdkit_tiago.wbc.baselines import WeightedQP, nullspace_projection

    rng = np.random.default_rng(5)
    lim = JointLimitTask(-10 * np.ones(N), 10 * np.ones(N), 50 * np.ones(N))
    a = FixedTask("a", J=rng.normal(size=(3, N)), xd=rng.normal(size=3))
    b = FixedTask("b", J=rng.normal(size=(2, N)), xd=rng.normal(size=2))
    state = WbcState(q=np.zeros(N))
    casc = HierarchicalQP(N, [[lim], [a], [b]], eps=1e-8).solve(state).qdot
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
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_shortcut_is_taken_when_inequalities_are_inactive():
    qp = LevelQP(N, 3, 0, 4)
    rng = np.random.default_rng(0)
    v = dict(H=rng.normal(size=(3, N)), r=rng.normal(size=3), Gp=np.zeros((4, N)), hp=np.ones(4), c=np.zeros(N))
    a = qp.solve(**v)
    b = qp.solve(shortcut=False, **v)
    np.testing.assert_allclose(a.u, b.u, atol=1e-6)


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
