"""Every kind of task input (real, integer, categorical, SE(3)) runs end to end through
``lfdkit.run`` with the default ``plots: true``: the report stage encodes inputs exactly as
learning does (one encoder, :class:`lfdkit.inputs.InputSchema`), draws the policy and writes
the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import lfdkit
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.lie import random_rotations

SE3 = ("_rx", "_ry", "_rz", "_x", "_y", "_z")
POLICY = "policy: {type: gp, kernel: %s, noise: 0.001, optimize: false}\n"


def _demos(folder: Path, kind: str, n: int = 4, samples: int = 15) -> None:
    """``n`` demonstrations of y(phase, v) where v is an input of ``kind``."""
    folder.mkdir()
    rng = np.random.default_rng(1)
    for k in range(n):
        t = np.linspace(0.0, 1.0, samples)
        channels: dict[str, Any] = {}
        attrs: dict[str, Any] = {"k": k}
        if kind == "se3":
            rv = random_rotations(samples, rng) * 0.3
            tr = rng.uniform(-0.2, 0.2, (samples, 3))
            channels.update({f"pose{s}": c for s, c in zip(SE3, np.column_stack([rv, tr]).T)})
            y = np.cos(np.linalg.norm(rv, axis=1)) + tr[:, 0]
        elif kind == "integer":
            attrs["size"] = 2 + k
            y = attrs["size"] * np.sin(np.pi * t)
        else:
            attrs["letter"] = "AB"[k % 2]
            y = (1.0 if attrs["letter"] == "A" else -1.0) * np.sin(np.pi * t)
        channels["y"] = y + 0.01 * rng.standard_normal(samples)
        write_npz(Demonstration(name=f"d{k}", t=t, channels=channels, attrs=attrs, units={"y": "m"}),
                  folder / f"d{k}.npz")


TASKS = {
    "se3": ("inputs: [{name: phase}, {name: pose, type: se3}]\n"
            + POLICY % "{type: se3, lengthscale: 0.3, active_dims: [pose]}"),
    "integer": ("inputs: [{name: phase}, {name: size, type: integer}]\n"
                + POLICY % "{type: se, lengthscale: [0.2, 1.0], variance: 1.0}"),
    "categorical": ("inputs: [{name: phase}, {name: letter, type: categorical, levels: [A, B]}]\n"
                    + POLICY % "{type: product, kernels: [{type: se, lengthscale: 0.2, active_dims: [phase]},"
                               " {type: compound_symmetry, active_dims: [letter]}]}"),
}
PROTOCOLS = {
    "leave_one_out": "evaluate: {protocol: leave_one_out, metrics: [r2]}\n",
    "holdout": "evaluate: {protocol: online_adaptation, holdout: {k: [3]}, options: {step: 5}}\n",
}


@pytest.mark.slow  # a full run each (15-40 s on the shared machine)
@pytest.mark.parametrize("protocol", sorted(PROTOCOLS))
@pytest.mark.parametrize("kind", sorted(TASKS))
def test_each_input_kind_runs_with_plots_on(tmp_path: Path, kind: str, protocol: str) -> None:
    _demos(tmp_path / "demos", kind)
    task = tmp_path / "task.yaml"
    task.write_text(f"name: {kind}\ndemonstrations: {{type: files, paths: [\"demos/*.npz\"]}}\n"
                    + TASKS[kind] + "outputs: [y]\n" + PROTOCOLS[protocol])
    report = lfdkit.run(task, out=tmp_path / "out", progress=False)
    pngs = {a for a in report["artifacts"] if a.endswith(".png")}
    assert {"policy.png", "demonstrations.png"} <= pngs
    assert all((tmp_path / "out" / a).is_file() for a in pngs)
    assert (tmp_path / "out" / "report.json").is_file()
