"""How much memory exact GP inference needs, checked before it is asked for.

Exact inference on n (unique) inputs holds n x n float64 matrices: the kernel matrix, its
Cholesky factor and, while hyperparameters are optimised, the autograd buffers of a few more
(about :data:`DENSE_COPIES` in all). A request that cannot fit is refused with one line instead
of an allocator error (or the machine swapping) half-way through a fit.
"""

from __future__ import annotations

import os

from lfdkit.errors import NumericalError

#: n x n float64 matrices alive at once while a likelihood and its gradient are evaluated
DENSE_COPIES = 6
#: at most this fraction of the machine's physical memory is planned for them
MEMORY_FRACTION = 0.5


def physical_memory_bytes() -> int | None:
    """The machine's physical memory in bytes (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def dense_bytes(n: int) -> int:
    """Bytes of the :data:`DENSE_COPIES` n x n float64 matrices of exact inference on n inputs."""
    return DENSE_COPIES * 8 * int(n) * int(n)


def check_dense_size(n: int, limit_bytes: int | None = None) -> None:
    """Raise :class:`NumericalError` when exact inference on ``n`` inputs needs more than
    ``limit_bytes`` (default: :data:`MEMORY_FRACTION` of physical memory)."""
    if limit_bytes is None:
        total = physical_memory_bytes()
        if total is None:
            return
        limit_bytes = int(MEMORY_FRACTION * total)
    need = dense_bytes(n)
    if need > limit_bytes:
        raise NumericalError(
            f"exact GP inference on {n} unique training inputs needs about {need / 2**30:.1f} GiB "
            f"({DENSE_COPIES} {n} x {n} float64 matrices), more than the {limit_bytes / 2**30:.1f} GiB planned "
            "for it; learn from fewer samples (resample:, files.subsample) or fewer demonstrations")
