"""Make the figures of docs/kernels.md: for every kernel a covariance heatmap and prior samples
(like thesis figures 3.10-3.16), into docs/img/kernels/<name>.png.

    python docs/make_kernel_figures.py                 # all kernel figures
    python docs/make_kernel_figures.py --letters RUN   # also the letters figures (thesis 6.21,
                                                       # 6.33) from `lfdkit run tasks/letters.yaml --out RUN`

Deterministic (seeded); 100 dpi PNGs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import lfdkit  # noqa: E402

OUT = Path(__file__).resolve().parent / "img" / "kernels"
DPI = 100
N_SAMPLES = 4


def _samples(K: np.ndarray, rng: np.random.Generator, n: int = N_SAMPLES) -> np.ndarray:
    """(len(K), n) draws from N(0, K) through an eigendecomposition (robust to rank deficiency)."""
    w, V = np.linalg.eigh(0.5 * (K + K.T))
    return V @ (np.sqrt(np.clip(w, 0, None))[:, None] * rng.standard_normal((len(K), n)))


def _figure(name: str, K: np.ndarray, ticks: tuple[np.ndarray, str], draw, title: str) -> None:
    fig, (a, b) = plt.subplots(1, 2, figsize=(7.0, 2.7), gridspec_kw={"width_ratios": [1, 1.5]})
    x, label = ticks
    extent = (x[0], x[-1], x[-1], x[0]) if x.ndim == 1 and len(x) == len(K) else None
    im = a.imshow(K, cmap="viridis", extent=extent, aspect="auto", interpolation="nearest")
    a.set_title("covariance k(x, x')", fontsize=9)
    a.set_xlabel(label, fontsize=8)
    a.tick_params(labelsize=7)
    fig.colorbar(im, ax=a, fraction=0.046, pad=0.04).ax.tick_params(labelsize=7)
    draw(b)
    b.set_title("prior samples", fontsize=9)
    b.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT / f"{name}.png", dpi=DPI)
    plt.close(fig)


def real_kernel(name: str, spec: dict, title: str, lo: float = -3.0, hi: float = 3.0, n: int = 200) -> None:
    rng = np.random.default_rng(0)
    x = np.linspace(lo, hi, n)
    K = lfdkit.build("kernel", spec)(x[:, None])
    S = _samples(K, rng)

    def draw(ax):
        ax.plot(x, S, lw=1)
        ax.set_xlabel("x", fontsize=8)

    _figure(name, K, (x, "x"), draw, title)


def integer_kernel(name: str, spec: dict, title: str, levels=np.arange(0, 11)) -> None:
    rng = np.random.default_rng(0)
    x = levels.astype(float)
    K = lfdkit.build("kernel", spec)(x[:, None])
    S = _samples(K, rng)

    def draw(ax):
        for j in range(S.shape[1]):
            ax.plot(x, S[:, j], "o--", ms=4, lw=0.6)
        ax.set_xlabel("integer i", fontsize=8)
        ax.set_xticks(x)

    _figure(name, K, (x, "i"), draw, title)


def categorical_kernel(name: str, spec: dict, title: str, m: int) -> None:
    rng = np.random.default_rng(0)
    x = np.arange(m, dtype=float)
    K = lfdkit.build("kernel", spec)(x[:, None])
    S = _samples(K, rng, 6)

    def draw(ax):
        for j in range(S.shape[1]):
            ax.plot(x + 0.08 * (j - 2.5), S[:, j], "o", ms=5)
        ax.set_xticks(x)
        ax.set_xticklabels([chr(ord("A") + i) for i in range(m)])
        ax.set_xlabel("category (code)", fontsize=8)

    _figure(name, K, (np.arange(m + 1) - 0.5, "category"), draw, title)
    # exact extent for categories
    return None


def rotation_path(n: int = 181) -> tuple[np.ndarray, np.ndarray]:
    """Rotations about z from -pi to pi (axis-angle), and the angles."""
    a = np.linspace(-np.pi, np.pi, n)
    return np.column_stack([np.zeros(n), np.zeros(n), a]), a


def se3_kernel(name: str, spec: dict, title: str) -> None:
    rng = np.random.default_rng(0)
    r, a = rotation_path()
    X = np.column_stack([r, np.zeros((len(a), 3))])
    K = lfdkit.build("kernel", spec)(X)
    S = _samples(K, rng)

    def draw(ax):
        ax.plot(a, S, lw=1)
        ax.set_xlabel("rotation angle about z (rad); -pi and pi are the same pose", fontsize=8)

    _figure(name, K, (a, "angle about z (rad)"), draw, title)


def se3_grid_figure() -> None:
    """Like thesis figure 6.6: k between planar poses (angle, x) and the pose (0, 0)."""
    ang = np.linspace(-np.pi, np.pi, 121)
    xs = np.linspace(-3, 3, 121)
    A, Xg = np.meshgrid(ang, xs)
    P = np.column_stack([np.zeros(A.size), np.zeros(A.size), A.ravel(), Xg.ravel(), np.zeros((A.size, 2))])
    ref = np.zeros((1, 6))
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.8))
    for ax, (spec, t) in zip(axes, [
        ({"type": "se", "lengthscale": 1.0}, "SE on (angle, x) as Euclidean"),
        ({"type": "se3", "lengthscale": 0.28, "rho": [0.5, 0.5]}, "se3 (SE, chordal metric: the default)"),
    ]):
        if spec["type"] == "se":
            k = lfdkit.build("kernel", spec)
            Kv = k(np.column_stack([A.ravel(), Xg.ravel()]), np.zeros((1, 2)))
        else:
            Kv = lfdkit.build("kernel", spec)(P, ref)
        im = ax.imshow(Kv.reshape(A.shape), extent=(ang[0], ang[-1], xs[0], xs[-1]), origin="lower", aspect="auto")
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("rotation about z (rad)", fontsize=8)
        ax.set_ylabel("translation x", fontsize=8)
        ax.tick_params(labelsize=7)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04).ax.tick_params(labelsize=7)
    fig.suptitle("covariance with the pose (0, 0)", fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT / "se3_planar.png", dpi=DPI)
    plt.close(fig)


def se3_figures() -> None:
    """The se3 kernel figures of docs/kernels.md (``python -c "import make_kernel_figures as m; m.se3_figures()"``
    from docs/ redraws only these)."""
    OUT.mkdir(parents=True, exist_ok=True)
    se3_kernel("se3", {"type": "se3", "lengthscale": 1.0, "rho": [1.0, 0.0]},
               "se3 (SE, chordal metric, the default): rotations about z, lengthscale 1")
    se3_kernel("se3_matern", {"type": "se3", "form": "matern", "nu": 0.5, "lengthscale": 0.7, "rho": [1.0, 0.0]},
               "se3 (Matérn 1/2, chordal): lengthscale 0.7")
    se3_kernel("se3_quaternion", {"type": "se3", "lengthscale": 0.8, "rho": [1.0, 0.0], "metric": "quaternion",
                                  "allow_indefinite": True},
               "se3 (SE, quaternion metric (6.30), allow_indefinite): jump at angle pi")
    se3_kernel("se3_dot", {"type": "se3_dot", "rho": [1.0, 0.0]}, "se3_dot (6.29): rotations about z")
    se3_grid_figure()
    se3_pd_figure()


def se3_pd_figure() -> None:
    """Lower bound of the whole SO(3) / S^3 spectrum (quadrature + tail bound) against the lengthscale."""
    from lfdkit.gp.kernels.se3 import PD_LENGTHSCALE_LIMIT, spectrum_bounds

    ells = np.linspace(0.2, 2.0, 19)
    fig, ax = plt.subplots(figsize=(5.5, 2.8))
    for metric, style in (("so3", "-"), ("quaternion", "--")):
        for prof, c in (("se", "C0"), (0.5, "C1"), (1.5, "C2"), (2.5, "C3")):
            form, nu = ("se", 2.5) if prof == "se" else ("matern", prof)
            m = [-spectrum_bounds(form, e, nu, metric).lower for e in ells]
            ax.semilogy(ells, np.clip(m, 1e-18, None), style, color=c,
                        label=f"{'SE' if prof == 'se' else f'Matérn {prof}'} {metric}")
            lim = PD_LENGTHSCALE_LIMIT[(metric, prof)]
            if np.isfinite(lim):
                ax.axvline(lim, color=c, ls=style, lw=0.5)
    ax.axhline(1e-12, color="k", lw=0.5)
    ax.set_xlabel("rotation lengthscale (rad)", fontsize=8)
    ax.set_ylabel("-min lambda_l / lambda_0", fontsize=8)
    ax.set_ylim(1e-18, 1e-1)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, ncol=2)
    ax.set_title("bound on the negative part of the spectrum (chordal: none, PD)", fontsize=9)
    fig.tight_layout()
    fig.savefig(OUT / "se3_pd.png", dpi=DPI)
    plt.close(fig)


def anova_figure(name: str, comb: str, title: str) -> None:
    """A 2-D input (phase rho, category kappa): covariance over the ordered grid and samples."""
    rng = np.random.default_rng(0)
    rho = np.linspace(0, 1, 60)
    X = np.array([[r, c] for c in range(3) for r in rho])
    parts = [{"type": "se", "lengthscale": 0.15, "active_dims": [0]},
             {"type": "compound_symmetry", "levels": 3, "shared_variance": 0.3, "category_variance": 1.0,
              "active_dims": [1]}]
    K = lfdkit.build("kernel", {"type": comb, "kernels": parts})(X)
    S = _samples(K, rng, 2)

    def draw(ax):
        for j, ls in zip(range(S.shape[1]), ("-", "--")):
            for c in range(3):
                ax.plot(rho, S[c * 60:(c + 1) * 60, j], ls, color=f"C{c}", lw=1,
                        label=f"category {chr(65 + c)}" if j == 0 else None)
        ax.set_xlabel("phase rho (one colour per category; two samples)", fontsize=8)
        ax.legend(fontsize=6)

    _figure(name, K, (np.arange(len(X)), "(category, rho) grid"), draw, title)


def task_676(rho, iota, kappa):
    """Thesis (6.76): a task over phase rho, integer iota and category kappa (0 lin, 1 sin, 2 dsin).

    The extracted text reads ``exp(1.2 rho iota)`` for the *damped* sinusoid; we take the damped
    ``exp(-1.2 rho iota)`` (the minus sign is presumably lost in the extraction)."""
    lin = 0.2 - rho * iota / 10
    sin = 0.3 * np.sin(5 * np.pi * rho - iota / 2 + np.pi / 4)
    dsin = 0.1 + 0.3 * np.sin(3 * np.pi * rho - np.pi / 2) * np.exp(-1.2 * rho * iota)
    return np.choose(kappa.astype(int), [lin, sin, dsin])


def mixed_figure() -> dict:
    """Thesis figure 6.21: ANOVA of SE(rho), SE on integers and a group compound symmetry (one
    group per category) learnt from samples of (6.76); returns the learnt category correlations."""
    from lfdkit.gp.kernels.categorical import GroupCompoundSymmetry

    rng = np.random.default_rng(0)
    rho = np.linspace(0, 1, 15)
    X = np.array([[r, i, k] for k in range(3) for i in range(1, 6) for r in rho], dtype=float)
    y = task_676(X[:, 0], X[:, 1], X[:, 2]) + 0.01 * rng.standard_normal(len(X))
    spec = {"type": "gp", "noise": 0.01, "restarts": 2, "kernel": {"type": "anova", "kernels": [
        {"type": "se", "lengthscale": 0.2, "active_dims": [0]},
        {"type": "integer", "kernel": {"type": "se", "lengthscale": 2.0}, "active_dims": [1]},
        {"type": "group_compound_symmetry", "groups": [0, 1, 2], "active_dims": [2]}]}}
    policy = lfdkit.build("policy", spec)
    policy.fit(X, y)
    kernel = policy.gps[0].kernel
    gcs = next(k for k in kernel.kernels if isinstance(k, GroupCompoundSymmetry))
    C = gcs.level_matrix().detach().numpy()
    corr = C / np.sqrt(np.outer(np.diag(C), np.diag(C)))
    fig, axes = plt.subplots(1, 4, figsize=(11, 2.8), gridspec_kw={"width_ratios": [1.2, 1, 1, 1]})
    im = axes[0].imshow(kernel(X), cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=axes[0], fraction=0.046, pad=0.04).ax.tick_params(labelsize=7)
    axes[0].set_title("(a) learnt training covariance\n(blocks: lin, sin, dsin; sub-blocks: iota)", fontsize=8)
    grid = np.linspace(0, 1, 100)
    for k, (ax, name) in enumerate(zip(axes[1:], ("lin", "sin", "dsin"))):
        for i in range(1, 6):
            Xs = np.column_stack([grid, np.full(100, i), np.full(100, k)])
            ax.plot(grid, policy.predict(Xs).mean[:, 0], color=f"C{i - 1}", lw=1.2, label=f"iota {i}")
            ax.plot(grid, task_676(grid, np.full(100, i), np.full(100, k)), color=f"C{i - 1}", ls=":", lw=0.8)
            tr = (X[:, 1] == i) & (X[:, 2] == k)
            ax.plot(X[tr, 0], y[tr], "k.", ms=2)
        ax.set_title(f"(b) posterior mean, kappa = {name}", fontsize=8)
        ax.set_xlabel("rho", fontsize=8)
    for ax in axes:
        ax.tick_params(labelsize=7)
    axes[1].legend(fontsize=6)
    fig.suptitle("task (6.76): ANOVA of se(rho), integer se(iota), group compound symmetry(kappa); dotted: truth",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(OUT / "mixed_anova_676.png", dpi=DPI)
    plt.close(fig)
    Xt = np.array([[r, i, k] for k in range(3) for i in range(1, 6) for r in grid], dtype=float)
    err = policy.predict(Xt).mean[:, 0] - task_676(Xt[:, 0], Xt[:, 1], Xt[:, 2])
    return {"category_correlation": np.round(corr, 3).tolist(), "rmse_on_grid": float(np.sqrt(np.mean(err**2)))}


def kernel_figures() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    real_kernel("se", {"type": "se", "lengthscale": 0.7}, "se: lengthscale 0.7")
    for nu in (0.5, 1.5, 2.5):
        real_kernel(f"matern{int(2 * nu)}2", {"type": "matern", "nu": nu, "lengthscale": 0.7},
                    f"matern: nu {nu}, lengthscale 0.7")
    real_kernel("rq", {"type": "rq", "lengthscale": 0.7, "alpha": 0.5}, "rq: lengthscale 0.7, alpha 0.5")
    real_kernel("periodic", {"type": "periodic", "lengthscale": 1.0, "period": 2.0}, "periodic: period 2, lengthscale 1")
    real_kernel("linear", {"type": "linear", "variance": 0.5, "bias": 0.2}, "linear: variance 0.5, bias 0.2")
    real_kernel("white", {"type": "white", "variance": 1.0}, "white", n=60)
    real_kernel("constant", {"type": "constant", "variance": 1.0}, "constant")
    real_kernel("sum", {"type": "sum", "kernels": [{"type": "se", "lengthscale": 0.5}, {"type": "linear", "variance": 0.3}]},
                "sum: se(0.5) + linear(0.3)")
    real_kernel("product", {"type": "product", "kernels": [{"type": "se", "lengthscale": 2.0},
                                                            {"type": "periodic", "period": 1.5}]},
                "product: se(2) x periodic(1.5)")
    real_kernel("cosine", {"type": "cosine", "beta": 1.5}, "cosine (6.68): beta 1.5")
    se3_figures()
    integer_kernel("integer", {"type": "integer", "warp": {"type": "normal", "mean": 5, "std": 2},
                               "kernel": {"type": "se", "lengthscale": 0.2}},
                   "integer: se(0.2) on the normal CDF warp N(5, 2^2)")
    integer_kernel("integer_cosine", {"type": "integer", "warp": {"type": "uniform", "low": 0, "high": 10},
                                      "kernel": {"type": "cosine", "beta": 3.0}},
                   "integer: cosine(beta 3) on the uniform warp [0, 10]")
    integer_kernel("integer_piecewise", {"type": "integer", "warp": {"type": "piecewise_linear", "knots": [0, 5, 10],
                                                                     "increments": [1.0, 8.0]},
                                         "kernel": {"type": "se", "lengthscale": 1.5}},
                   "integer: se(1.5), piecewise linear warp (slow on 0-5, fast on 5-10)")
    categorical_kernel("compound_symmetry", {"type": "compound_symmetry", "levels": 5, "shared_variance": 0.4,
                                             "category_variance": 1.0},
                       "compound_symmetry: m 5, shared 0.4, category 1 (v 1.2, c 0.2)", 5)
    categorical_kernel("compound_symmetry_negative", {"type": "compound_symmetry", "levels": 3,
                                                      "shared_variance": 1e-3, "category_variance": 1.5},
                       "compound_symmetry: m 3, shared ~0 (c = -v/2, anti-correlated)", 3)
    categorical_kernel("group_compound_symmetry", {"type": "group_compound_symmetry", "groups": [0, 0, 0, 1, 1, 2],
                                                   "group_variance": [1.0, 0.8, 0.5], "within_variance": [0.3, 0.5, 0.4],
                                                   "angles": [0.6, 1.57, 2.5]},
                       "group_compound_symmetry: groups {A,B,C} {D,E} {F}", 6)
    anova_figure("anova", "anova", "anova (6.75): se(rho) and compound symmetry(kappa)")
    anova_figure("anova_sum", "sum", "sum (6.73) of the same kernels")
    anova_figure("anova_product", "product", "product (6.74) of the same kernels")
    print("task (6.76):", mixed_figure())


def letters_figures(run: Path) -> None:
    from lfdkit.report.letters import plot_letters, plot_training_covariance

    from lfdkit.data.letters import load_letters
    from lfdkit.report.letters import plot_generalisation

    policy = lfdkit.load_policy(run / "policy")
    data = load_letters()
    plot_training_covariance(policy, OUT / "letters_covariance.png", dpi=DPI)
    plot_letters(policy, OUT / "letters_policy.png", dpi=DPI, units=data[0].units)
    task = lfdkit.load_task(Path(__file__).resolve().parents[1] / "tasks" / "letters.yaml")
    if task.align is not None:  # as the task: the demonstrations aligned before learning
        from lfdkit.data.demonstration import Dataset

        data = Dataset(task.align.build().align(list(data), channels=list(task.outputs)))
    scores = plot_generalisation(task.policy.to_mapping(), data, OUT / "letters_generalisation.png", dpi=DPI)
    print("letters generalisation (letter C, size 4):", scores)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--letters", type=Path, help="output folder of `lfdkit run tasks/letters.yaml`")
    ap.add_argument("--only-letters", action="store_true", help="skip the kernel figures")
    ap.add_argument("--only-mixed", action="store_true", help="only the figure of task (6.76)")
    args = ap.parse_args()
    if args.only_mixed:
        OUT.mkdir(parents=True, exist_ok=True)
        print("task (6.76):", mixed_figure())
        return
    if not args.only_letters:
        kernel_figures()
    if args.letters:
        letters_figures(args.letters)


if __name__ == "__main__":
    main()
