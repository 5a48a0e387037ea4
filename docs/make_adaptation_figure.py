"""Make the figure of docs/adaptation.md: what a via-point does on each policy model, into
docs/img/adaptation/via_points.png.

    python docs/make_adaptation_figure.py

Five reaching demonstrations (minimum-jerk to goals 0.38 .. 0.42 m, 3 mm sensor noise) and a
via-point at the end (s = 1, x = 0.45 m, variance 1e-8 m^2). Left: the homoscedastic GP, with
the via-point put on the noisy output y (the old semantics: a one-sample spike) and on the smooth
part (lfdkit's: the trajectory moves). Middle: the same near the end. Right: the heteroscedastic
GP with SE-correlated task noise, where the smooth part includes the correlated noise, so the
via-point reaches further along the phase. Deterministic (seeded, hyperparameters given, not
optimised); 100 dpi PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import lfdkit  # noqa: E402
from lfdkit.adaptation.gaussian import condition  # noqa: E402

OUT = Path(__file__).resolve().parent / "img" / "adaptation"
DPI = 100
XV, YV, VAR = 1.0, 0.45, 1e-8


def demonstrations(n: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phases (n,), stacked inputs (5n, 1) and positions (5n, 1) of the five reaches (m)."""
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, n)
    mj = s**3 * (10 - 15 * s + 6 * s**2)
    Y = np.concatenate([g * mj + 0.003 * rng.standard_normal(n) for g in (0.38, 0.39, 0.40, 0.41, 0.42)])
    return s, np.tile(s, 5)[:, None], Y[:, None]


def conditioned_on_noisy_output(policy, q: np.ndarray) -> np.ndarray:
    """The old semantics, for the picture: condition the full predictive y (noise included)."""
    Z = np.vstack([q, [[XV]]])
    joint = policy.predict(Z, full_cov=True)
    idx = len(Z) - 1
    mean, _ = condition(joint.mean[:, 0], joint.cov[0], np.array([idx]), np.array([YV]), np.array([VAR]))
    # the query at s = 1 is the via-point's random variable
    out = mean[:-1].copy()
    out[np.isclose(q[:, 0], XV)] = mean[-1]
    return out


def main() -> None:
    s, X, Y = demonstrations()
    q = np.linspace(0, 1, 201)[:, None]
    via = {"type": "via_points", "variance": VAR, "points": [{"input": XV, "output": [YV]}]}
    hom = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.45},
                                  "noise": 0.004, "optimize": False}).fit(X, Y)
    het = lfdkit.build("uncertainty", {"type": "heteroscedastic", "correlation": {"type": "se", "lengthscale": 0.15},
                                       "max_iter": 3})
    het_pol = het.make_policy(lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.45},
                                                      "noise": 0.004, "optimize": False}))
    het_pol.fit(X, Y, groups=np.repeat(np.arange(5), len(s)))
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.3))
    for ax, (title, pol, lo) in zip(axes, (("homoscedastic GP", hom, 0.0), ("homoscedastic GP, near s = 1", hom, 0.8),
                                           ("heteroscedastic, SE-correlated noise", het_pol, 0.0))):
        keep = q[:, 0] >= lo
        qq = q[keep]
        before = pol.predict(qq)
        after = lfdkit.build("adaptation", via).apply(pol).predict(qq)
        for k in range(5):
            part = X[k * len(s):(k + 1) * len(s), 0] >= lo
            ax.plot(X[k * len(s):(k + 1) * len(s), 0][part], Y[k * len(s):(k + 1) * len(s), 0][part],
                    color="0.75", lw=0.8, label="demonstrations" if k == 0 else None)
        ax.plot(qq[:, 0], before.mean[:, 0], color="C0", lw=1.4, label="policy")
        if pol is hom:
            ax.plot(qq[:, 0], conditioned_on_noisy_output(pol, qq), color="C3", lw=1.2, ls="--",
                    label="via-point on noisy y (spike)")
        sd = after.std[:, 0]
        ax.fill_between(qq[:, 0], after.mean[:, 0] - 2 * sd, after.mean[:, 0] + 2 * sd, color="C2", alpha=0.15)
        ax.plot(qq[:, 0], after.mean[:, 0], color="C2", lw=1.6, label="adapted (smooth part)")
        ax.plot([XV], [YV], marker="*", ms=11, color="k", ls="none", label="via-point")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("phase s (1)")
        ax.set_ylabel("x (m)")
        ax.tick_params(labelsize=8)
    axes[1].set_ylim(0.37, 0.46)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / "via_points.png", dpi=DPI)
    plt.close(fig)
    print(OUT / "via_points.png")


if __name__ == "__main__":
    main()
