"""Shared fixtures: small demonstration files and task files written into tmp folders."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def demo_dir(tmp_path: Path) -> Path:
    """Four smooth 2-D demonstrations in lfdkit's .npz format."""
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    rng = np.random.default_rng(0)
    folder = tmp_path / "demos"
    folder.mkdir()
    for i in range(4):
        t = np.linspace(0.0, 2.0, 60)
        s = t / t[-1]
        x = np.sin(2 * np.pi * s) + 0.05 * rng.standard_normal(60)
        y = np.cos(np.pi * s) + 0.05 * rng.standard_normal(60)
        write_npz(Demonstration(name=f"d{i}", t=t, channels={"x": x, "y": y}), folder / f"d{i}.npz")
    return folder


VALID_TASK = """\
name: tiny
seed: 1
demonstrations:
  type: files
  paths: ["demos/*.npz"]
outputs: [x, y]
policy:
  type: gp
  kernel:
    type: se
    lengthscale: 0.2
    variance: 1.0
  noise: 0.01
  optimize: false
evaluate:
  protocol: leave_one_out
  metrics: [rmse, r2, nlpd, coverage95]
report:
  plots: false
"""


@pytest.fixture
def task_file(tmp_path: Path, demo_dir: Path) -> Path:
    path = tmp_path / "task.yaml"
    path.write_text(VALID_TASK)
    return path


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread() -> None:
    """Small dense GP problems run fastest on one thread (and far slower on two when cores are busy)."""
    import torch

    torch.set_num_threads(1)
