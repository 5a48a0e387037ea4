"""Figure like thesis fig. 5.21: the base following a walking path (x, y, theta and the path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .base_follower import BaseFollowerParams, follow_path, walking_path


def plot_base_following(path: str | Path, dt: float = 0.02, params: BaseFollowerParams = BaseFollowerParams()) -> Path:
    """Run Algorithm 3 on :func:`walking_path` and save x(t), y(t), theta(t) and the x-y path to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = walking_path(dt)
    robot, cmds, _ = follow_path(ref, dt, params)
    t = np.arange(len(ref)) * dt
    fig = plt.figure(figsize=(10, 5))
    for i, (k, label) in enumerate(((0, "x [m]"), (1, "y [m]"), (2, "theta [rad]"))):
        ax = fig.add_subplot(3, 2, 2 * i + 1)
        ax.plot(t, ref[:, k], "k--", label="demonstrator")
        ax.plot(t, robot[:, k], "C0", label="robot base")
        ax.set_ylabel(label)
        if i == 0:
            ax.legend(fontsize=7)
    ax.set_xlabel("t [s]")
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(ref[:, 0], ref[:, 1], "k--", label="demonstrator")
    ax.plot(robot[:, 0], robot[:, 1], "C0", label="robot base")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7)
    fig.suptitle("differential-drive base following (Algorithm 3)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
