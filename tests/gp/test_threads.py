"""Single-threaded small factorisations (lfdkit.gp.threads)."""

import numpy as np
import torch

from lfdkit.gp.threads import SMALL_N, single_threaded, small_problem_threads


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return sorted(i["num_threads"] for i in threadpool_info())


def test_single_threaded_sets_one_thread_and_restores():
    torch.set_num_threads(2)
    before_blas = _blas_threads()
    try:
        with single_threaded():
            assert torch.get_num_threads() == 1
            assert all(n == 1 for n in _blas_threads())
        assert torch.get_num_threads() == 2 and _blas_threads() == before_blas
        with small_problem_threads(SMALL_N + 1):  # large: left alone
            assert torch.get_num_threads() == 2
        with small_problem_threads(SMALL_N):
            assert torch.get_num_threads() == 1
        try:
            with single_threaded():
                raise RuntimeError("boom")
        except RuntimeError:
            pass
        assert torch.get_num_threads() == 2  # restored after an error too
    finally:
        torch.set_num_threads(2)


def test_policy_fit_runs_single_threaded_and_restores(monkeypatch):
    from lfdkit.gp.kernels import SE
    from lfdkit.policies.gp import GPPolicy
    import lfdkit.gp.exact as exact

    seen = []
    orig = exact.log_marginal_likelihood

    def spy(*a, **k):
        seen.append(torch.get_num_threads())
        return orig(*a, **k)

    monkeypatch.setattr(exact, "log_marginal_likelihood", spy)
    torch.set_num_threads(2)
    X = np.linspace(0, 1, 30)[:, None]
    GPPolicy(SE(0.3), restarts=0, maxiter=5).fit(X, np.sin(6 * X))
    assert seen and set(seen) == {1}
    assert torch.get_num_threads() == 2
