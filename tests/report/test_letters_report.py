"""Letters figures (lfdkit.report.letters): every axis labelled, with the demonstrations' units."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import lfdkit
from lfdkit.report.letters import plot_letters, plot_training_covariance


def _policy() -> Any:
    rng = np.random.default_rng(0)
    rows = [(s, size, letter) for letter in range(2) for size in (2, 3) for s in np.linspace(0, 1, 6)]
    X = np.array(rows, dtype=np.float64)
    Y = np.column_stack([X[:, 1] * np.sin(np.pi * X[:, 0]) + X[:, 2], np.cos(np.pi * X[:, 0])])
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": [0.3, 1.0, 1.0]},
                                     "noise": 0.01, "optimize": False})
    policy.fit(X, Y + 0.01 * rng.standard_normal(Y.shape))
    return policy


def test_letters_figures_label_every_axis_with_units(tmp_path: Path, monkeypatch) -> None:
    saved: list[Figure] = []
    original = Figure.savefig

    def keep(self: Figure, *args: Any, **kwargs: Any) -> None:
        saved.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    policy = _policy()
    plot_letters(policy, tmp_path / "letters.png", letters=("C", "G"), sizes=(2, 3), detail_size=2,
                 units={"x": "mm", "y": "mm", "t": "s"})
    plot_training_covariance(policy, tmp_path / "cov.png")
    letters, cov = saved
    top, bottom = letters.axes[:2], letters.axes[2:]
    assert [(ax.get_xlabel(), ax.get_ylabel()) for ax in top] == [("x (mm)", "y (mm)")] * 2
    assert [(ax.get_xlabel(), ax.get_ylabel()) for ax in bottom] == [("phase rho (1)", "x, y (mm)")] * 2
    assert cov.axes[0].get_xlabel() and cov.axes[0].get_ylabel() and cov.axes[1].get_ylabel() == "k(x, x')"
    plot_letters(policy, tmp_path / "plain.png", letters=("C", "G"), sizes=(2, 3), detail_size=2)
    assert saved[-1].axes[0].get_xlabel() == "x"  # no unit known: just the name
