"""Demonstrations as trajectories over the phase (numerics shared by the baselines).

lfdkit hands a policy its training rows ``X (N, 1)`` (the phase in [0, 1]), ``Y (N, D)`` and
``groups (N,)`` (the demonstration of each row). Movement primitives want one trajectory per
demonstration on a common time grid; :func:`split_by_group` and :func:`common_grid` make them.
"""

from __future__ import annotations

import numpy as np

from lfdkit.plugin import DataError


def check_phase_inputs(name: str, X: np.ndarray) -> np.ndarray:
    """``X`` as (N,) phases; a :class:`DataError` unless it is one column of values in [0, 1]."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 1:
        raise DataError(f"{name}: takes one input, the phase in [0, 1] (a movement primitive over time); "
                        f"this task gives {X.shape[1] if X.ndim == 2 else X.ndim} input column(s)")
    s = X[:, 0]
    if not np.all(np.isfinite(s)) or s.min() < 0.0 or s.max() > 1.0:
        raise DataError(f"{name}: the phase must lie in [0, 1]; got values from {np.nanmin(s):g} to {np.nanmax(s):g}")
    return s


def split_by_group(s: np.ndarray, Y: np.ndarray, groups: np.ndarray | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per demonstration (in order of first appearance): its phases (sorted) and outputs.

    Without ``groups`` the rows are taken as demonstrations one after the other: a new one
    starts wherever the phase goes back (``s[i] < s[i - 1]``)."""
    if groups is None:
        groups = np.concatenate([[0], np.cumsum(np.diff(s) < 0)])
    groups = np.asarray(groups)
    out = []
    for g in dict.fromkeys(groups.tolist()):
        rows = np.flatnonzero(groups == g)
        order = np.argsort(s[rows], kind="stable")
        out.append((s[rows][order], Y[rows][order]))
    return out


def common_grid(trajectories: list[tuple[np.ndarray, np.ndarray]], n: int | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Every trajectory linearly interpolated onto one phase grid of ``n`` points over [0, 1]
    (default: the median trajectory length): the grid (n,) and the outputs (n_demos, n, D)."""
    if n is None:
        n = int(np.median([len(s) for s, _ in trajectories]))
    n = max(n, 2)
    grid = np.linspace(0.0, 1.0, n)
    Ys = np.empty((len(trajectories), n, trajectories[0][1].shape[1]))
    for i, (s, Y) in enumerate(trajectories):
        if len(s) < 2:
            raise DataError(f"demonstration {i} has {len(s)} sample(s); a movement primitive needs at least 2")
        for d in range(Y.shape[1]):
            Ys[i, :, d] = np.interp(grid, s, Y[:, d])
    return grid, Ys
