"""Correlation c(x, x') of the task uncertainty, k_r(x, x') = sigma_r(x) sigma_r(x') c(x, x') (6.43).

Inputs are ``(n, d)`` arrays (a 1-D array is one column). The correlation only acts *within* a
demonstration: the task uncertainty of two different demonstrations is independent, so the
policies build ``c`` times a same-demonstration mask (see ``groups`` in
:class:`~lfdkit.uncertainty.heteroscedastic.HeteroscedasticGPPolicy`).
"""

from __future__ import annotations

import numpy as np


def _as_2d(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    return X[:, None] if X.ndim == 1 else X


class WhiteCorrelation:
    """c(x_i, x_j) = delta_ij (6.44): uncorrelated task uncertainty (the replication path applies)."""

    is_white = True

    def __call__(self, X1: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
        X1 = _as_2d(X1)
        if X2 is None:
            return np.eye(X1.shape[0])
        X2 = _as_2d(X2)
        return np.all(X1[:, None, :] == X2[None, :, :], axis=2).astype(np.float64)

    def to_spec(self) -> dict:
        return {"type": "white"}


class SECorrelation:
    """c(x, x') = exp(-|x - x'|^2 / (2 l^2)) (6.45): smooth, correlated task uncertainty.

    Args:
        lengthscale: ``l``, one value or one per input dimension (input units, e.g. phase).
    """

    is_white = False

    def __init__(self, lengthscale: float | list[float] = 0.1):
        self.lengthscale = np.atleast_1d(np.asarray(lengthscale, dtype=np.float64))
        if np.any(self.lengthscale <= 0):
            raise ValueError(f"lengthscale must be > 0, got {lengthscale!r}")

    def __call__(self, X1: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
        A = _as_2d(X1) / self.lengthscale
        B = A if X2 is None else _as_2d(X2) / self.lengthscale
        d2 = np.sum(A * A, 1)[:, None] + np.sum(B * B, 1)[None, :] - 2.0 * A @ B.T
        return np.exp(-0.5 * np.maximum(d2, 0.0))

    def to_spec(self) -> dict:
        ls = self.lengthscale.tolist()
        return {"type": "se", "lengthscale": ls[0] if len(ls) == 1 else ls}
