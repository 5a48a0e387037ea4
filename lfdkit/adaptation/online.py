"""Online adaptation evaluation (thesis 6.6.1, Fig. 6.29): condition on the motion observed so far.

While a task is executed, the motion observed up to the current phase becomes a set of
via-points (6.77-6.90) and the policy is adapted for the rest of the task. Against a known true
trajectory the prediction quality is measured by the mean squared prediction error (6.114),
``MSPE = (E[pi(x*)] - pi_true(x*))^2 + V[pi(x*)]``, here per phase sample and averaged over the
outputs. The demonstrations-only policy is the policy as learnt; the adaptive policy at each step
is conditioned on the truth at every phase sample already passed.

The policy's joint predictive over the phase grid is computed once; each step is then a Gaussian
conditioning on the observed prefix (:func:`lfdkit.adaptation.gaussian.condition`). The observed
motion is a sample of the policy's output, white noise included, so the full predictive ``y`` is
conditioned (:class:`~lfdkit.adaptation.via_points.ViaPoints` conditions only the smooth part: the
two agree where the policy has no white part).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfdkit.adaptation.gaussian import condition


def _observed(k: int, max_obs: int | None) -> np.ndarray:
    """Indices of the observed samples [0, k), at most ``max_obs`` evenly spaced, the last kept."""
    if max_obs is None or k <= max_obs:
        return np.arange(k)
    return np.unique(np.round(np.linspace(0, k - 1, max_obs)).astype(np.int64))


def online_adaptation_mspe(policy: Any, phase: np.ndarray, truth: np.ndarray, step: int,
                           variance: float = 1e-6, final_fraction: float = 1.0 / 3.0,
                           max_obs: int | None = 200, snapshots: int = 3) -> dict[str, Any]:
    """Online via-point adaptation on a held-out trajectory, MSPE (6.114) vs demonstrations only.

    Args:
        policy: a fitted policy with ``predict(X, full_cov=True)`` (e.g. a heteroscedastic GP
            over phase; an SE task-noise correlation is what lets the past inform the future).
        phase: (T,) (or (T, 1)) phase grid of the held-out execution, increasing.
        truth: (T, m) true outputs on that grid.
        step: adapt every ``step`` samples: at ``k = step, 2 step, ...`` condition on samples
            ``[0, k)`` and predict samples ``[k, T)``.
        variance: via-point variance of each observation (output units squared).
        final_fraction: the final part of the task summarised in ``final_*`` (default: last third).
        max_obs: at most this many (evenly spaced) observed samples per step (cost control).
        snapshots: number of intermediate adapted predictions kept for plots (Fig. 6.29a).

    Returns:
        dict with ``phase`` (T,); ``mspe_prior`` (T,) demonstrations-only MSPE per sample;
        ``mspe_adaptive`` (T,) MSPE of each sample as predicted online at the last step before it
        (the prior before the first step); ``mspe_prior_outputs``, ``mspe_adaptive_outputs``
        (T, m) the same per output (each in its output's units squared; the (T,) ones average them); ``steps`` (S,) the ks; ``mspe_rest_prior`` and
        ``mspe_rest_adaptive`` (S,) mean MSPE of the remaining samples at each step;
        ``final_prior``, ``final_adaptive`` (means of the per-sample MSPEs over the final part)
        and ``ratio = final_prior / final_adaptive``; ``prior_mean``, ``prior_sd`` (T, m);
        ``snapshots``: list of ``{"k", "mean" (T, m), "sd" (T, m), "observed" (K,)}`` (``observed``:
        the indices of the samples that step conditions on).
    """
    X = np.asarray(phase, dtype=np.float64)
    X = X[:, None] if X.ndim == 1 else X
    Y = np.asarray(truth, dtype=np.float64)
    Y = Y[:, None] if Y.ndim == 1 else Y
    T, m = Y.shape
    if X.shape[0] != T:
        raise ValueError(f"phase has {X.shape[0]} samples but truth has {T}")
    step = int(step)
    if not 1 <= step < T:
        raise ValueError(f"step must be in [1, {T - 1}], got {step}")
    joint = policy.predict(X, full_cov=True)
    mean0, cov0 = joint.mean, joint.cov
    var0 = np.stack([np.clip(np.diag(cov0[j]), 0.0, None) for j in range(m)], axis=1)
    prior_outputs = (mean0 - Y) ** 2 + var0  # (T, m), each output in its own units squared
    mspe_prior = np.mean(prior_outputs, axis=1)
    mspe_adaptive = mspe_prior.copy()
    adaptive_outputs = prior_outputs.copy()
    steps = np.arange(step, T, step)
    rest_prior = np.empty(steps.size)
    rest_adaptive = np.empty(steps.size)
    keep = set(np.unique(np.round(np.linspace(0, steps.size - 1, snapshots + 2)[1:-1]).astype(int)).tolist()) \
        if snapshots > 0 and steps.size else set()
    snaps = []
    for s, k in enumerate(steps):
        obs = _observed(int(k), max_obs)
        mu = np.empty((T, m))
        var = np.empty((T, m))
        for j in range(m):
            mj, Cj = condition(mean0[:, j], cov0[j], obs, Y[obs, j], np.full(obs.size, float(variance)))
            mu[:, j] = mj
            var[:, j] = np.clip(np.diag(Cj), 0.0, None)
        pointwise_outputs = (mu - Y) ** 2 + var
        pointwise = np.mean(pointwise_outputs, axis=1)
        rest_prior[s] = float(np.mean(mspe_prior[k:]))
        rest_adaptive[s] = float(np.mean(pointwise[k:]))
        mspe_adaptive[k:k + step] = pointwise[k:k + step]
        adaptive_outputs[k:k + step] = pointwise_outputs[k:k + step]
        if s in keep:
            snaps.append({"k": int(k), "mean": mu, "sd": np.sqrt(var), "observed": obs})
    start = int(np.floor(T * (1.0 - final_fraction)))
    final_prior = float(np.mean(mspe_prior[start:]))
    final_adaptive = float(np.mean(mspe_adaptive[start:]))
    return {
        "phase": X[:, 0].copy(),
        "mspe_prior": mspe_prior,
        "mspe_adaptive": mspe_adaptive,
        "mspe_prior_outputs": prior_outputs,
        "mspe_adaptive_outputs": adaptive_outputs,
        "steps": steps,
        "mspe_rest_prior": rest_prior,
        "mspe_rest_adaptive": rest_adaptive,
        "final_prior": final_prior,
        "final_adaptive": final_adaptive,
        "ratio": final_prior / final_adaptive if final_adaptive > 0 else float("inf"),
        "prior_mean": mean0,
        "prior_sd": np.sqrt(var0),
        "snapshots": snaps,
    }


def plot_online_adaptation(result: dict[str, Any], truth: np.ndarray, names: list[str] | None = None):
    """Figure like thesis Fig. 6.29: adapted predictions at a few steps, and both MSPEs over phase."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    Y = np.asarray(truth, dtype=np.float64)
    Y = Y[:, None] if Y.ndim == 1 else Y
    m = Y.shape[1]
    names = names or [f"y{j}" for j in range(m)]
    s = result["phase"]
    fig, axes = plt.subplots(m + 1, 1, figsize=(7, 2.2 * (m + 1)), sharex=True)
    for j in range(m):
        ax = axes[j]
        ax.plot(s, Y[:, j], "k", lw=1.5, label="truth")
        mu, sd = result["prior_mean"][:, j], result["prior_sd"][:, j]
        ax.fill_between(s, mu - 2 * sd, mu + 2 * sd, color="0.8", label="demonstrations only")
        for snap in result["snapshots"]:
            k = snap["k"]
            line, = ax.plot(s[k:], snap["mean"][k:, j], lw=1, label=f"adapted at s={s[k]:.2f}")
            ax.fill_between(s[k:], snap["mean"][k:, j] - 2 * snap["sd"][k:, j],
                            snap["mean"][k:, j] + 2 * snap["sd"][k:, j], color=line.get_color(), alpha=0.2)
        ax.set_ylabel(names[j])
    axes[0].legend(fontsize=7, loc="best")
    ax = axes[-1]
    ax.semilogy(s, result["mspe_prior"], label="demonstrations only")
    ax.semilogy(s, result["mspe_adaptive"], label="adaptive")
    ax.set_ylabel("MSPE (6.114)")
    ax.set_xlabel("phase")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
