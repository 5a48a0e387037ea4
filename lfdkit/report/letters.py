"""Figures of the letters task (thesis 6.6.2): the learnt training covariance (like thesis figure
6.21a) and the motions retrieved for every letter and size (like figure 6.33).

Used by ``docs/make_kernel_figures.py --letters RUN`` on the policy that
``lfdkit run tasks/letters.yaml --out RUN`` saved. Inputs are the columns (phase, size,
letter code) of ``tasks/letters.yaml``, encoded by the policy's input schema (or, without one,
the schema of ``tasks/letters.yaml``; :class:`lfdkit.inputs.InputSchema`, the one encoder).
Every axis is labelled ``name (unit)``, with the units of
the demonstrations (``Demonstration.units``; just the name where none is given).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _label(name: str, units: Mapping[str, str] | None) -> str:
    """``"name (unit)"`` with the unit of ``name`` in ``units``, else ``name``."""
    unit = (units or {}).get(name)
    return f"{name} ({unit})" if unit else name


def _units(dataset: Any) -> dict[str, str]:
    """The units the demonstrations of ``dataset`` agree on (name -> unit)."""
    demos = list(dataset)
    if not demos:
        return {}
    return {k: u for k, u in demos[0].units.items() if all(d.units.get(k) == u for d in demos)}


def _schema(policy: Any, letters: Sequence[str]) -> Any:
    """The inputs ``phase, size, letter``: the policy's input schema, else that of
    ``tasks/letters.yaml`` with the levels ``letters``."""
    from lfdkit.inputs import InputSchema, Variable

    schema = getattr(policy, "input_schema", None)
    if schema is not None:
        return schema
    return InputSchema([Variable("phase"), Variable("size", "integer"),
                        Variable("letter", "categorical", tuple(letters))])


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
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="k(x, x')")
    ax.set_xlabel("training input x' (by letter, size, phase)", fontsize=7)
    ax.set_ylabel("training input x (by letter, size, phase)", fontsize=7)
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
                 dpi: int = 100, units: Mapping[str, str] | None = None) -> Path:
    """Top row: mean x-y path per letter at every size with the training samples; bottom row:
    x(rho), y(rho) at ``detail_size`` with the 95% predictive interval and the training samples.
    ``units``: name -> unit of the outputs ``x``, ``y`` (the demonstrations' ``units``) for the
    axis labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X, Y = _training(policy)
    schema = _schema(policy, letters)
    cols = {name: sl.start for name, sl in schema.slices().items()}
    rho = np.linspace(0, 1, n)
    fig, axes = plt.subplots(2, len(letters), figsize=(2.6 * len(letters), 5.0), squeeze=False)
    for j, letter in enumerate(letters):
        top, bottom = axes[0, j], axes[1, j]
        code = schema.encode({"phase": 0.0, "size": sizes[0], "letter": letter})[0, cols["letter"]]
        for s in sizes:
            Xs = schema.encode({"phase": rho, "size": s, "letter": letter})
            m = policy.predict(Xs).mean
            top.plot(m[:, 0], m[:, 1], lw=1.2, label=f"size {s}")
            tr = (X[:, cols["size"]] == s) & (X[:, cols["letter"]] == code)
            top.plot(Y[tr, 0], Y[tr, 1], ".", ms=2, color="g")
        top.set_title(f"letter {letter}", fontsize=9)
        top.set_xlabel(_label("x", units), fontsize=8)
        top.set_ylabel(_label("y", units), fontsize=8)
        top.set_aspect("equal", adjustable="datalim")
        top.tick_params(labelsize=7)
        p = policy.predict(schema.encode({"phase": rho, "size": detail_size, "letter": letter}))
        tr = (X[:, cols["size"]] == detail_size) & (X[:, cols["letter"]] == code)
        for k, (name, c) in enumerate((("x", "C0"), ("y", "C3"))):
            sd = np.sqrt(p.var[:, k])
            bottom.fill_between(rho, p.mean[:, k] - 1.96 * sd, p.mean[:, k] + 1.96 * sd, color=c, alpha=0.25, lw=0)
            bottom.plot(rho, p.mean[:, k], color=c, lw=1.2, label=name)
            bottom.plot(X[tr, 0], Y[tr, k], ".", ms=3, color="g")
        bottom.set_xlabel("phase rho (1)", fontsize=8)
        same = (units or {}).get("x") == (units or {}).get("y")
        bottom.set_ylabel(_label("x, y", {"x, y": (units or {}).get("x")} if same else None), fontsize=8)
        bottom.set_title(f"{letter}, size {detail_size}: mean, 95% interval", fontsize=8)
        bottom.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6)
    axes[1, 0].legend(fontsize=6)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_generalisation(policy_spec: Any, dataset: Any, path: str | Path, letter: str = "C",
                        levels: Sequence[str] = ("C", "G", "N", "S"), target: int = 4,
                        splits: Sequence[tuple[str, Sequence[int]]] = (("interpolation", (3, 5)),
                                                                       ("extrapolation", (5, 6))),
                        resample: int = 25, dpi: int = 100) -> dict[str, float]:
    """Thesis figure 6.34 b-c: fit ``policy_spec`` on the demonstrations of the given sizes and
    predict ``letter`` at size ``target``; returns the R² of each panel on the held-out size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import lfdkit
    from lfdkit.metrics import r2

    from lfdkit.inputs import InputSchema, Variable

    schema = InputSchema([Variable("phase"), Variable("size", "integer"),
                          Variable("letter", "categorical", tuple(levels))])
    rho = np.linspace(0, 1, 200)
    units = _units(dataset)
    Xs = schema.encode({"phase": rho, "size": target, "letter": letter})
    truth = dataset.where(letter=letter, size=target)
    fig, axes = plt.subplots(1, len(splits), figsize=(3.3 * len(splits), 3.2), squeeze=False)
    scores = {}
    for ax, (label, sizes) in zip(axes[0], splits):
        train = dataset.where(size=list(sizes))
        X, Y = schema.design(train.resample(resample), ["x", "y"])
        policy = lfdkit.build("policy", policy_spec)
        policy.fit(X, Y)
        p = policy.predict(Xs)
        Xt, Yt = schema.design(truth, ["x", "y"])
        scores[label] = float(r2(Yt, policy.predict(Xt).mean))
        for d in truth:
            ax.plot(d["x"], d["y"], color="0.6", lw=0.6)
        for d in train.where(letter=letter):
            ax.plot(d["x"], d["y"], color="g", lw=0.4, alpha=0.5)
        sd = np.sqrt(p.var)
        ax.plot(p.mean[:, 0], p.mean[:, 1], color="C0", lw=1.5, label=f"mean, size {target}")
        k = slice(0, None, 20)  # 95% intervals of x and y at every 20th phase
        ax.errorbar(p.mean[k, 0], p.mean[k, 1], xerr=1.96 * sd[k, 0], yerr=1.96 * sd[k, 1], fmt="none",
                    ecolor="C0", elinewidth=0.8, capsize=1.5)
        ax.set_title(f"{label}: train sizes {list(sizes)}\nR² on size {target} = {scores[label]:.3f}", fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
        ax.set_xlabel(_label("x", units), fontsize=8)
        ax.set_ylabel(_label("y", units), fontsize=8)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"letter {letter}: grey held-out demonstrations, green training ones", fontsize=8)
    fig.tight_layout()
    fig.savefig(Path(path), dpi=dpi)
    plt.close(fig)
    return scores


__all__ = ["plot_generalisation", "plot_letters", "plot_training_covariance"]
