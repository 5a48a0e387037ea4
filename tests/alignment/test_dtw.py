"""DTW numerics against a brute-force Python reference (thesis 6.58-6.60, Algorithm 5, 6.65)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from lfdkit.alignment.dtw import cumulative_cost, dtw, dtw_distance, task_completion_index, warping_path
from lfdkit.errors import DataError


def brute_gamma(y1, y2):
    """Cumulative distance matrix by the plain double loop of the recursion (6.60)."""
    a = np.asarray(y1, float).reshape(len(y1), -1)
    b = np.asarray(y2, float).reshape(len(y2), -1)
    n, m = len(a), len(b)
    g = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(m):
            d = float(np.sqrt(np.sum((a[i] - b[j]) ** 2)))
            if i == 0 and j == 0:
                g[i, j] = d
            else:
                prev = min(g[i - 1, j - 1] if i and j else np.inf,
                           g[i - 1, j] if i else np.inf,
                           g[i, j - 1] if j else np.inf)
                g[i, j] = d + prev
    return g


def path_cost(y1, y2, path):
    a = np.asarray(y1, float).reshape(len(y1), -1)
    b = np.asarray(y2, float).reshape(len(y2), -1)
    return float(np.sum(np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=1)))


def brute_all_paths_min(y1, y2):
    """Minimum total cost over *every* admissible warping path (enumeration, tiny inputs)."""
    a = np.asarray(y1, float).reshape(len(y1), -1)
    b = np.asarray(y2, float).reshape(len(y2), -1)
    n, m = len(a), len(b)
    best = [np.inf]

    def walk(i, j, cost):
        cost += float(np.linalg.norm(a[i] - b[j]))
        if (i, j) == (n - 1, m - 1):
            best[0] = min(best[0], cost)
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < n and j + dj < m:
                walk(i + di, j + dj, cost)

    walk(0, 0, 0.0)
    return best[0]


def check_path(path, n, m):
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (n - 1, m - 1)  # boundary
    steps = np.diff(path, axis=0)
    assert np.all(steps >= 0)  # monotonicity
    assert {tuple(s) for s in steps} <= {(1, 0), (0, 1), (1, 1)}  # continuity


@pytest.mark.parametrize("dim", [1, 3])
@pytest.mark.parametrize("n,m", [(1, 1), (1, 7), (9, 1), (12, 17), (25, 20)])
def test_gamma_matches_brute_force(dim, n, m):
    rng = np.random.default_rng(n * 100 + m + dim)
    y1 = rng.normal(size=(n, dim)) if dim > 1 else rng.normal(size=n)
    y2 = rng.normal(size=(m, dim)) if dim > 1 else rng.normal(size=m)
    np.testing.assert_allclose(cumulative_cost(y1, y2), brute_gamma(y1, y2), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dim", [1, 2])
def test_path_is_optimal_and_admissible(dim):
    rng = np.random.default_rng(7)
    for _ in range(5):
        n, m = rng.integers(2, 8, size=2)
        y1 = rng.normal(size=(n, dim))
        y2 = rng.normal(size=(m, dim))
        res = dtw(y1, y2)
        check_path(res.path, n, m)
        best = brute_all_paths_min(y1, y2)
        assert res.distance == pytest.approx(best, rel=1e-12)
        assert path_cost(y1, y2, res.path) == pytest.approx(best, rel=1e-12)
        assert dtw_distance(y1, y2) == pytest.approx(best, rel=1e-12)


def test_local_distance_is_euclidean_not_squared():
    # one-channel: |a - b| summed, e.g. [0] vs [3]: 3 (a squared distance would give 9 or sqrt 3)
    assert dtw(np.array([0.0]), np.array([3.0])).distance == pytest.approx(3.0)
    assert dtw(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])).distance == pytest.approx(5.0)


def test_warping_path_tie_order_and_shifted_copy():
    # a time-shifted copy is matched exactly: zero distance, and the path absorbs the shift
    y = np.sin(np.linspace(0, 3, 40))
    y_shift = np.concatenate([np.full(5, y[0]), y])
    res = dtw(y, y_shift)
    assert res.distance == pytest.approx(0.0, abs=1e-12)
    check_path(res.path, 40, 45)
    # equal costs everywhere: Algorithm 5 prefers the diagonal
    p = warping_path(np.zeros((4, 4)))
    np.testing.assert_array_equal(p, [[0, 0], [1, 1], [2, 2], [3, 3]])


def test_window_restricts_the_path():
    rng = np.random.default_rng(3)
    y1, y2 = rng.normal(size=30), rng.normal(size=30)
    res = dtw(y1, y2, window=3)
    assert np.all(np.abs(res.path[:, 0] - res.path[:, 1]) < 3)
    assert res.distance >= dtw(y1, y2).distance


def test_task_completion_index():
    y = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 9.0]])
    np.testing.assert_allclose(task_completion_index(y), [0.0, 0.5, 0.5, 1.0])
    z = task_completion_index(np.array([1.0, 0.0, 2.0]))  # |.| of the steps: 1, 2
    np.testing.assert_allclose(z, [0.0, 1 / 3, 1.0])
    with pytest.raises(DataError):
        task_completion_index(np.ones((5, 2)))


def test_bad_inputs():
    with pytest.raises(DataError):
        dtw(np.ones((3, 2)), np.ones((3, 3)))
    with pytest.raises(DataError):
        dtw(np.array([np.nan, 1.0]), np.ones(2))


def test_speed_1000_by_1000():
    rng = np.random.default_rng(0)
    a = np.cumsum(rng.normal(size=(1000, 3)), axis=0)
    b = np.cumsum(rng.normal(size=(1000, 3)), axis=0)
    dtw(a, b)  # warm-up (imports)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        res = dtw(a, b)
        best = min(best, time.perf_counter() - t0)
    check_path(res.path, 1000, 1000)
    assert best < 0.060  # target 20 ms (benchmarks/dtw.py); generous here for loaded CI machines


def brute_gamma_band(y1, y2, window):
    """brute_gamma inside dtaidistance's band i - max(0, n-m) - w < j < i + max(0, m-n) + w."""
    a = np.asarray(y1, float).reshape(len(y1), -1)
    b = np.asarray(y2, float).reshape(len(y2), -1)
    n, m = len(a), len(b)
    g = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(m):
            if not i - max(0, n - m) - window < j < i + max(0, m - n) + window:
                continue
            d = float(np.linalg.norm(a[i] - b[j]))
            prev = 0.0 if i == j == 0 else min(g[i - 1, j - 1] if i and j else np.inf,
                                               g[i - 1, j] if i else np.inf, g[i, j - 1] if j else np.inf)
            g[i, j] = d + prev
    return g


@pytest.mark.parametrize("dim", [1, 2])
def test_windowed_gamma_matches_brute_force_for_unequal_lengths(dim):
    # dtaidistance's warping_paths_fast with a window returns a wrong matrix when n > m (its last
    # column was inf), so dtw() refused pairs whose dtw_distance is finite, and backtracked a wrong path
    rng = np.random.default_rng(11)
    for _ in range(60):
        n, m = rng.integers(1, 12, size=2)
        w = int(rng.integers(1, 5))
        y1, y2 = rng.normal(size=(n, dim)), rng.normal(size=(m, dim))
        ref = brute_gamma_band(y1, y2, w)
        np.testing.assert_array_equal(np.isinf(cumulative_cost(y1, y2, window=w)), np.isinf(ref))
        np.testing.assert_allclose(np.nan_to_num(cumulative_cost(y1, y2, window=w), posinf=0),
                                   np.nan_to_num(ref, posinf=0), rtol=1e-12, atol=1e-12)
        assert dtw_distance(y1, y2, window=w) == pytest.approx(ref[-1, -1], rel=1e-12)
        res = dtw(y1, y2, window=w)
        check_path(res.path, n, m)
        assert res.distance == pytest.approx(ref[-1, -1], rel=1e-12)
        assert path_cost(y1, y2, res.path) == pytest.approx(ref[-1, -1], rel=1e-12)


@pytest.mark.parametrize("window", [0, -1, 1.5, True])
def test_bad_window_is_a_data_error(window):
    # dtaidistance reads 0 as "no band" and a negative window corrupts its memory (abort)
    for fn in (dtw_distance, cumulative_cost, dtw):
        with pytest.raises(DataError, match="window"):
            fn(np.arange(4.0), np.arange(6.0), window=window)
