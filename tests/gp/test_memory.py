"""lfdkit.gp.memory: exact inference that cannot fit in memory is refused before it is tried."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.errors import NumericalError
from lfdkit.gp.memory import DENSE_COPIES, check_dense_size, dense_bytes


def test_dense_bytes_counts_the_n_by_n_float64_matrices() -> None:
    assert dense_bytes(1000) == DENSE_COPIES * 8 * 1000 * 1000


def test_check_dense_size_refuses_with_one_line() -> None:
    check_dense_size(100, limit_bytes=dense_bytes(100))
    with pytest.raises(NumericalError, match=r"300000 unique training inputs needs about .* GiB") as err:
        check_dense_size(300_000)
    assert "\n" not in str(err.value)


def test_exact_gp_refuses_before_allocating(monkeypatch: pytest.MonkeyPatch) -> None:
    import lfdkit.gp.exact as exact
    from lfdkit.gp.kernels.stationary import SE

    monkeypatch.setattr(exact, "check_dense_size", lambda n: check_dense_size(n, limit_bytes=dense_bytes(50)))
    gp = exact.ExactGP(SE(lengthscale=0.2))
    gp.set_data(np.linspace(0, 1, 50)[:, None], np.zeros(50))
    with pytest.raises(NumericalError, match="51 unique"):
        gp.set_data(np.linspace(0, 1, 51)[:, None], np.zeros(51))
    # replicated inputs count once
    X = np.repeat(np.linspace(0, 1, 40), 3)[:, None]
    gp.set_data(X, np.zeros(120))
