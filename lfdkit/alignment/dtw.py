"""Dynamic time warping (thesis 6.58-6.60, Algorithm 5) and the task completion index (6.63-6.65).

Sequences are arrays of shape ``(n,)`` (one channel) or ``(n, d)`` (``d`` channels, one row per
sample). The local distance is the Euclidean norm ``d(a, b) = ||a - b||`` (6.61), i.e. ``|a - b|``
for one channel — *not* its square. The cumulative distance matrix ``gamma`` (6.60) is computed by
the compiled C kernels of ``dtaidistance`` (``warping_paths_fast`` with ``inner_dist="euclidean"``)
when there is no window; with a window it is computed here, one anti-diagonal at a time (the
matrix ``warping_paths_fast`` returns with a window is wrong for sequences of different lengths:
cells of the last column are ``inf`` although its distance is finite); the backtracking of Algorithm 5 is a single loop over the path, ``O(n + m)`` steps.

Index convention: 0-based; a warping path is an ``(l, 2)`` int array of pairs ``(i, j)`` from
``(0, 0)`` to ``(n - 1, m - 1)`` satisfying the boundary, monotonicity and continuity conditions
(steps in ``{(1, 0), (0, 1), (1, 1)}``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfdkit.errors import DataError


def _as_sequence(y: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(y, dtype=np.float64)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim not in (1, 2) or a.shape[0] < 1:
        raise DataError(f"dtw: {name} must have shape (n,) or (n, d) with n >= 1, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"dtw: {name} contains non-finite values")
    return np.ascontiguousarray(a)



def _pair(y1: np.ndarray, y2: np.ndarray, window: int | None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Both sequences checked for matching dimensions, and dtaidistance's keyword arguments."""
    a = _as_sequence(y1, "y1")
    b = _as_sequence(y2, "y2")
    if a.ndim != b.ndim or (a.ndim == 2 and a.shape[1] != b.shape[1]):
        raise DataError(f"dtw: sequences have different dimensions: {a.shape} and {b.shape}")
    kwargs: dict = {"inner_dist": "euclidean"}
    if window is not None:
        # dtaidistance reads window=0 as "no band" and a negative window corrupts its memory
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
            raise DataError(f"dtw: window must be an integer >= 1 (None: no band), got {window!r}")
        kwargs["window"] = int(window)
    return a, b, kwargs


def _band(n: int, m: int, window: int) -> np.ndarray:
    """``(n, m)`` mask of dtaidistance's band: ``i - max(0, n - m) - w < j < i + max(0, m - n) + w``."""
    i = np.arange(n)[:, None]
    j = np.arange(m)[None, :]
    return (j > i - max(0, n - m) - window) & (j < i + max(0, m - n) + window)


def _gamma_banded(a: np.ndarray, b: np.ndarray, window: int) -> np.ndarray:
    """Cumulative distance matrix (6.60) inside the band, by anti-diagonals (vectorised)."""
    A = a.reshape(len(a), -1)
    B = b.reshape(len(b), -1)
    n, m = len(A), len(B)
    cost = np.linalg.norm(A[:, None, :] - B[None, :, :], axis=2)  # ||a_i - b_j|| (6.61)
    cost[~_band(n, m, window)] = np.inf
    G = np.full((n + 1, m + 1), np.inf)
    G[0, 0] = 0.0
    for k in range(n + m - 1):
        i = np.arange(max(0, k - m + 1), min(k, n - 1) + 1)
        j = k - i
        prev = np.minimum(np.minimum(G[i, j], G[i, j + 1]), G[i + 1, j])
        G[i + 1, j + 1] = cost[i, j] + prev
    return G[1:, 1:]

def cumulative_cost(y1: np.ndarray, y2: np.ndarray, window: int | None = None) -> np.ndarray:
    """Cumulative distance matrix ``gamma`` (6.60) of shape ``(n, m)`` under the Euclidean distance.

    ``gamma[i, j]`` is the DTW distance (6.59) between the prefixes ``y1[:i+1]`` and ``y2[:j+1]``:
    ``gamma[i, j] = d(y1[i], y2[j]) + min(gamma[i-1, j-1], gamma[i-1, j], gamma[i, j-1])``.

    Args:
        y1: ``(n,)`` or ``(n, d)`` first sequence.
        y2: ``(m,)`` or ``(m, d)`` second sequence, same ``d``.
        window: optional Sakoe-Chiba band, an integer >= 1 (dtaidistance convention, a band of
            half-width ``window`` about both the diagonal from ``(0, 0)`` and the one to
            ``(n - 1, m - 1)``: ``i - max(0, n - m) - window < j < i + max(0, m - n) + window``);
            cells outside it are ``inf``. ``None``: no band.
    """
    from dtaidistance import dtw as _dtw
    from dtaidistance import dtw_ndim as _dtw_ndim

    a, b, kwargs = _pair(y1, y2, window)
    if "window" in kwargs:
        return _gamma_banded(a, b, kwargs["window"])
    if a.ndim == 1:
        _, paths = _dtw.warping_paths_fast(a, b, **kwargs)
    else:
        _, paths = _dtw_ndim.warping_paths_fast(a, b, **kwargs)
    # dtaidistance returns an (n + 1, m + 1) matrix with a padding row/column of inf (0 at [0, 0]).
    return np.asarray(paths)[1:, 1:]


def warping_path(gamma: np.ndarray) -> np.ndarray:
    """Optimal warping path from a cumulative distance matrix (Algorithm 5).

    Starting at ``(n - 1, m - 1)``, repeatedly step to the cheapest of the three predecessors,
    preferring the diagonal, then ``(i - 1, j)``, then ``(i, j - 1)`` on ties (the order of
    Algorithm 5); on the first row or column only one move remains. (The thesis' loop condition
    ``while i > 1 and j > 1`` is read as ``or``, so that the path reaches ``(0, 0)`` as the
    boundary condition requires.)

    Returns:
        ``(l, 2)`` int array of ``(i, j)`` pairs, from ``(0, 0)`` to ``(n - 1, m - 1)``.
    """
    g = np.asarray(gamma, dtype=np.float64)
    if g.ndim != 2 or g.shape[0] < 1 or g.shape[1] < 1:
        raise DataError(f"warping_path: gamma must be a non-empty 2-D matrix, got shape {g.shape}")
    i, j = g.shape[0] - 1, g.shape[1] - 1
    rows = [i]
    cols = [j]
    item = g.item
    while i > 0 or j > 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            diag = item(i - 1, j - 1)
            up = item(i - 1, j)
            left = item(i, j - 1)
            if diag <= up and diag <= left:
                i -= 1
                j -= 1
            elif up <= left:
                i -= 1
            else:
                j -= 1
        rows.append(i)
        cols.append(j)
    return np.column_stack([rows[::-1], cols[::-1]]).astype(np.int64)


def dtw_distance(y1: np.ndarray, y2: np.ndarray, window: int | None = None) -> float:
    """The DTW distance (6.59) alone, without the matrix (compiled, linear memory)."""
    from dtaidistance import dtw as _dtw
    from dtaidistance import dtw_ndim as _dtw_ndim

    a, b, kwargs = _pair(y1, y2, window)
    fn = _dtw.distance_fast if a.ndim == 1 else _dtw_ndim.distance_fast
    return float(fn(a, b, **kwargs))


@dataclass(frozen=True)
class DTWResult:
    """Result of :func:`dtw`.

    Attributes:
        distance: the DTW distance (6.59), the total Euclidean cost of the optimal path.
        path: ``(l, 2)`` int array of ``(i, j)`` index pairs (see :func:`warping_path`).
    """

    distance: float
    path: np.ndarray


def dtw(y1: np.ndarray, y2: np.ndarray, window: int | None = None) -> DTWResult:
    """DTW distance and optimal warping path between two sequences (Euclidean local distance).

    Args:
        y1: ``(n,)`` or ``(n, d)``; y2: ``(m,)`` or ``(m, d)``; window: see :func:`cumulative_cost`.
    """
    gamma = cumulative_cost(y1, y2, window=window)
    if not np.isfinite(gamma[-1, -1]):
        raise DataError("dtw: no admissible warping path inside the window")
    return DTWResult(distance=float(gamma[-1, -1]), path=warping_path(gamma))


def task_completion_index(y: np.ndarray) -> np.ndarray:
    """Discrete task completion index (6.65) of a trajectory, in ``[0, 1]``.

    ``zeta_i = sum_{k < i} ||y_{k+1} - y_k|| / sum_k ||y_{k+1} - y_k||``: the fraction of the total
    path length travelled up to sample ``i`` (``zeta_0 = 0``, ``zeta_{n-1} = 1``, non-decreasing).

    Args:
        y: ``(n,)`` or ``(n, d)`` trajectory, ``n >= 2``.

    Returns:
        ``(n,)`` float64. A trajectory that does not move at all has no defined TCI and raises
        :class:`DataError`.
    """
    a = _as_sequence(y, "y")
    if a.shape[0] < 2:
        raise DataError("task_completion_index: needs at least 2 samples")
    steps = np.abs(np.diff(a)) if a.ndim == 1 else np.linalg.norm(np.diff(a, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    total = travelled[-1]
    if not total > 0:
        raise DataError("task_completion_index: the trajectory does not move (zero path length)")
    zeta = travelled / total
    zeta[-1] = 1.0
    return zeta
