"""Figures of the letters task (thesis 6.6.2): the learnt training covariance (like thesis figure
6.21a) and the motions retrieved for every letter and size (like figure 6.33).

Used by ``docs/make_kernel_figures.py --letters RUN`` on the policy that
``lfdkit run tasks/letters.yaml --out RUN`` saved. Inputs are the columns (phase, size,
letter code) of ``tasks/letters.yaml``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _training(policy: Any) -> tuple[np.ndarray, np.ndarray]:
    X, Y = getattr(policy, "_X", None), getattr(policy, "_Y", None)
    if X is None or Y is None:
        raise ValueError("plot: the policy is not fitted")
    return np.asarray(X), np.asarray(Y)


def plot_training_covariance(policy: Any, path: str | Path, output: int = 0, dpi: int = 100) -> Path:
    """Heatmap of the learnt kernel of ``output`` on the unique training inputs, ordered by
    letter, then size, then phase (blocks of letters, sub-blocks of sizes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X, _ = _training(policy)
    U = np.unique(X, axis=0)
    U = U[np.lexsort((U[:, 0], U[:, 1], U[:, 2]))]
    K = policy.gps[output].kernel(U)
    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    im = ax.imshow(K, cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    ax.set_title(f"learnt covariance of output {output} on {len(U)} unique inputs\n"
                 "(ordered by letter, size, phase)", fontsize=8)
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_letters(policy: Any, path: str | Path, letters: Sequence[str] = ("C", "G", "N", "S"),
                 sizes: Sequence[int] = (2, 3, 4, 5, 6), detail_size: int = 4, n: int = 200,
                 dpi: int = 100) -> Path:
    """Top row: mean x-y path per letter at every size with the training samples; bottom row:
    x(rho), y(rho) at ``detail_size`` with the 95% predictive interval and the training samples."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X, Y = _training(policy)
    rho = np.linspace(0, 1, n)
    fig, axes = plt.subplots(2, len(letters), figsize=(2.6 * len(letters), 5.0), squeeze=False)
    for j, letter in enumerate(letters):
        top, bottom = axes[0, j], axes[1, j]
        for s in sizes:
            Xs = np.column_stack([rho, np.full(n, s), np.full(n, j)])
            m = policy.predict(Xs).mean
            top.plot(m[:, 0], m[:, 1], lw=1.2, label=f"size {s}")
            tr = (X[:, 1] == s) & (X[:, 2] == j)
            top.plot(Y[tr, 0], Y[tr, 1], ".", ms=2, color="g")
        top.set_title(f"letter {letter}", fontsize=9)
        top.set_aspect("equal", adjustable="datalim")
        top.tick_params(labelsize=7)
        Xs = np.column_stack([rho, np.full(n, detail_size), np.full(n, j)])
        p = policy.predict(Xs)
        tr = (X[:, 1] == detail_size) & (X[:, 2] == j)
        for k, (name, c) in enumerate((("x", "C0"), ("y", "C3"))):
            sd = np.sqrt(p.var[:, k])
            bottom.fill_between(rho, p.mean[:, k] - 1.96 * sd, p.mean[:, k] + 1.96 * sd, color=c, alpha=0.25, lw=0)
            bottom.plot(rho, p.mean[:, k], color=c, lw=1.2, label=name)
            bottom.plot(X[tr, 0], Y[tr, k], ".", ms=3, color="g")
        bottom.set_xlabel("phase rho", fontsize=8)
        bottom.set_title(f"{letter}, size {detail_size}: mean, 95% interval", fontsize=8)
        bottom.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6)
    axes[1, 0].legend(fontsize=6)
    axes[0, 0].set_ylabel("y (mm)", fontsize=8)
    axes[1, 0].set_ylabel("mm", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


__all__ = ["plot_letters", "plot_training_covariance"]
