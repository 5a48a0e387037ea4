"""Linear algebra for GP inference: one safe Cholesky, and solves through it (never ``inv``).

Modelled on GPyTorch's ``psd_safe_cholesky``: try the plain factorisation first; if it
fails, add jitter * mean(diag(K)) * I with jitter escalating tenfold from ``jitter`` up to
``max_jitter``, warn with the amount that was needed, and raise
:class:`lfdkit.errors.NotPositiveDefiniteError` if even the largest jitter fails.
"""

from __future__ import annotations

import warnings

import torch

from lfdkit.errors import NotPositiveDefiniteError


class JitterWarning(UserWarning):
    """Jitter had to be added to the diagonal for the Cholesky factorisation to succeed."""


def safe_cholesky(
    K: torch.Tensor,
    *,
    jitter: float = 1e-10,
    max_jitter: float = 1e-4,
    what: str = "covariance matrix",
) -> torch.Tensor:
    """Lower Cholesky factor L of a symmetric (n, n) matrix, L L^T = K (+ jitter I).

    Args:
        K: symmetric positive (semi-)definite float64 tensor (n, n); differentiable.
        jitter: first relative jitter tried (times mean(diag K)) if the plain factorisation fails.
        max_jitter: largest relative jitter tried before giving up.
        what: name of the matrix for the messages (e.g. "K + noise of output 0").

    Returns:
        L, lower triangular (n, n).

    Raises:
        NotPositiveDefiniteError: when K has non-finite entries or is not positive definite
            even with ``max_jitter``.
    """
    if K.ndim != 2 or K.shape[0] != K.shape[1]:
        raise ValueError(f"safe_cholesky needs a square matrix, got shape {tuple(K.shape)}")
    if not bool(torch.isfinite(K).all()):
        raise NotPositiveDefiniteError(
            f"{what} of size {K.shape[0]} has non-finite entries (NaN or inf): check the inputs and hyperparameters"
        )
    L, info = torch.linalg.cholesky_ex(K)
    if int(info) == 0:
        return L
    scale = float(torch.diagonal(K).detach().abs().mean()) or 1.0
    eye = torch.eye(K.shape[0], dtype=K.dtype)
    j = jitter
    while j <= max_jitter * (1 + 1e-12):
        L, info = torch.linalg.cholesky_ex(K + (j * scale) * eye)
        if int(info) == 0:
            warnings.warn(
                f"{what} of size {K.shape[0]} was not numerically positive definite; "
                f"added jitter {j * scale:.3g} ({j:.0e} x mean diagonal) to its diagonal",
                JitterWarning,
                stacklevel=2,
            )
            return L
        j *= 10.0
    raise NotPositiveDefiniteError(
        f"{what} of size {K.shape[0]} is not positive definite, even after adding jitter up to "
        f"{max_jitter:.0e} x mean diagonal ({max_jitter * scale:.3g}). Likely causes: a kernel that is "
        f"not positive definite for these hyperparameters or inputs, duplicated inputs with (almost) "
        f"zero noise, or extreme lengthscales; increase the noise or check the kernel."
    )


def cho_solve(L: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
    """Solve (L L^T) X = B for X; B of shape (n,) or (n, k)."""
    vec = B.ndim == 1
    X = torch.cholesky_solve(B[:, None] if vec else B, L)
    return X[:, 0] if vec else X


def tri_solve(L: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
    """Solve L X = B for lower-triangular L; B of shape (n,) or (n, k)."""
    vec = B.ndim == 1
    X = torch.linalg.solve_triangular(L, B[:, None] if vec else B, upper=False)
    return X[:, 0] if vec else X


def logdet_from_cholesky(L: torch.Tensor) -> torch.Tensor:
    """log |K| = 2 sum log diag(L)."""
    return 2.0 * torch.log(torch.diagonal(L)).sum()
