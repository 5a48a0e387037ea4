"""lfdkit.gp.threads.limit_threads: `lfdkit run --threads N` sets torch *and* the BLAS pools."""

from __future__ import annotations

import pytest
import torch
from threadpoolctl import ThreadpoolController, threadpool_info

from lfdkit.gp.threads import limit_threads


def test_limit_threads_sets_torch_and_blas() -> None:
    import scipy.linalg  # noqa: F401  (its BLAS loaded, as in a run)

    before = torch.get_num_threads()
    with ThreadpoolController().limit(limits=2):  # restores the pools afterwards
        try:
            limit_threads(1)
            assert torch.get_num_threads() == 1
            infos = threadpool_info()
            assert infos and all(i["num_threads"] == 1 for i in infos)
        finally:
            torch.set_num_threads(before)


def test_limit_threads_refuses_zero() -> None:
    with pytest.raises(ValueError, match="n must be >= 1"):
        limit_threads(0)


def test_lfdkit_run_threads_limits_blas(monkeypatch: pytest.MonkeyPatch) -> None:
    import lfdkit.cli as cli
    import lfdkit.gp.threads as threads

    seen: list[int] = []
    monkeypatch.setattr(threads, "limit_threads", lambda n: seen.append(n))
    monkeypatch.delenv("LFDKIT_THREADS", raising=False)
    cli._set_threads(None)  # default: $LFDKIT_THREADS or 1
    cli._set_threads(3)
    cli._set_threads(0)  # 0: leave the pools as they are
    assert seen == [1, 3]
