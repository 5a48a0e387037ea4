"""Single-threaded linear algebra for small GP problems (plumbing, no numerics).

A log marginal likelihood evaluation on n ~ 100 unique inputs does a handful of O(n^3) calls
that take well under a millisecond on one core. Torch's OpenMP/MKL pool and scipy's OpenBLAS
pool (used by L-BFGS-B itself) then cost more than they give: waking the threads dominates, and
on a loaded machine a thread that waits for a busy core can stall a call for tens of
milliseconds (measured: ``torch.cholesky_inverse`` of 100 x 100, 1.5 ms on one thread against
143 ms on two threads, load average 13 on 2 cores). :func:`small_problem_threads` runs the
enclosed code on one thread when the problem is small and restores the previous settings after.

The numbers are unchanged up to the rounding of a different summation order in BLAS.
"""

from __future__ import annotations

import contextlib
from typing import Any, Iterator

import torch

#: Largest number of (unique) training inputs for which :func:`small_problem_threads` uses one
#: thread: above it an O(n^3) factorisation is long enough for threads to pay.
SMALL_N = 512

_controller: Any = None


def _blas_controller() -> Any:
    """threadpoolctl's controller of the loaded BLAS/OpenMP libraries (found once), or None."""
    global _controller
    if _controller is None:
        try:
            import scipy.linalg  # noqa: F401  (loads scipy's BLAS, so that the controller sees it)
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - a declared dependency; torch's own pool still set
            _controller = False
        else:
            _controller = ThreadpoolController()
    return _controller or None


@contextlib.contextmanager
def single_threaded(active: bool = True) -> Iterator[None]:
    """Run the enclosed code with torch and the BLAS libraries on one thread (when ``active``)."""
    if not active:
        yield
        return
    before = torch.get_num_threads()
    ctl = _blas_controller()
    limiter = ctl.limit(limits=1) if ctl is not None else contextlib.nullcontext()
    try:
        if before != 1:
            torch.set_num_threads(1)
        with limiter:
            yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


def limit_threads(n: int) -> None:
    """Set torch and every BLAS/OpenMP pool loaded now (numpy's and scipy's OpenBLAS among them)
    to ``n`` threads for the rest of the process (``lfdkit run --threads``).

    A task run does mostly small dense algebra (GP fits on a few hundred inputs, the conditioning
    of a few hundred predicted points on via-points, the whole-body QP of a robot): on a shared
    machine two threads per call cost more than they give (measured: conditioning a 600-point
    prediction on 300 via-points, 1.40 s with OpenBLAS on 2 threads against 0.25 s on one, load
    average 11 on 2 cores)."""
    n = int(n)
    if n < 1:
        raise ValueError(f"limit_threads: n must be >= 1, got {n}")
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    ctl = _blas_controller()
    if ctl is not None:
        ctl.limit(limits=n)  # not used as a context: stays in force


def small_problem_threads(n: int) -> contextlib.AbstractContextManager[None]:
    """:func:`single_threaded` when ``n`` (the size of the matrices factorised) is at most
    :data:`SMALL_N`; otherwise leaves the threads as they are."""
    return single_threaded(int(n) <= SMALL_N)
