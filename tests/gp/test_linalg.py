import warnings

import numpy as np
import pytest
import torch

from lfdkit.errors import NotPositiveDefiniteError
from lfdkit.gp.linalg import JitterWarning, cho_solve, safe_cholesky


def test_plain_matrix_needs_no_jitter():
    A = torch.randn(6, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    K = A @ A.T + 6 * torch.eye(6, dtype=torch.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        L = safe_cholesky(K)
    torch.testing.assert_close(L @ L.T, K)
    b = torch.arange(6.0, dtype=torch.float64)
    torch.testing.assert_close(K @ cho_solve(L, b), b)


def test_singular_matrix_gets_jitter_and_warning():
    x = torch.linspace(0, 1, 30, dtype=torch.float64)[:, None]
    K = torch.exp(-0.5 * (x - x.T) ** 2 / 0.5**2)  # numerically singular
    with pytest.warns(JitterWarning, match="added jitter"):
        L = safe_cholesky(K)
    assert torch.allclose(L @ L.T, K, atol=1e-4)


def test_indefinite_matrix_raises_typed_error():
    K = torch.tensor([[1.0, 2.0], [2.0, 1.0]], dtype=torch.float64)
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        safe_cholesky(K, what="test matrix")
    with pytest.raises(NotPositiveDefiniteError, match="non-finite"):
        safe_cholesky(torch.tensor([[np.nan]], dtype=torch.float64))
