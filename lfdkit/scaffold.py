"""``lfdkit init DIR``: a starting project with a commented task file and two example recordings.

The project learns a reaching motion from CSV files (``type: files``), the way a user's own
recordings would be learnt. Nothing existing is replaced: a target folder that exists and is
not empty is refused, and files are created exclusively (``open(..., "x")``).
"""

from __future__ import annotations

from pathlib import Path

from lfdkit.data.formats import write_csv
from lfdkit.data.reaching import reaching_demonstrations
from lfdkit.errors import LfdkitError

#: The two example goals (m) of ``lfdkit init``.
INIT_GOALS: list[tuple[float, float]] = [(0.40, -0.15), (0.40, 0.15)]

TASK_TEMPLATE = """\
# A task file made by `lfdkit init`: learn a reaching motion from two recordings.
# Run it with   lfdkit run task.yaml            (writes runs/{name}/report.json and plots)
# Check it with lfdkit validate task.yaml --data (also reads the demonstration files)
# Every field, with its default: docs/task-file.md of lfdkit.
name: {name}
description: reaching towards a goal on a table, learnt from CSV recordings
seed: 0                       # every random choice; --seed overrides it

demonstrations:               # acquire: one file per demonstration (docs/data-format.md)
  type: files
  paths: ["demos/*.csv"]      # glob patterns relative to this file; add your own recordings here

inputs:                       # what the policy depends on
  - {{name: phase, type: real}}  # (t - t0) / (t_end - t0) of each demonstration, in [0, 1]
  - {{name: goal_y, type: real}} # an attr of each file ('# goal_y: 0.15'): a task variable (m)

outputs: [x, y]               # channels the policy predicts (m)
resample: 50                  # each training demonstration cut to 50 evenly spaced samples

policy:                       # learn: a Gaussian-process policy over (phase, goal_y)
  type: gp
  kernel:
    type: product             # smooth in the phase, and smooth in the goal (one overall scale learnt)
    kernels:
      - {{type: matern, nu: 2.5, lengthscale: 0.2, active_dims: [phase]}}
      - {{type: se, lengthscale: 0.3, active_dims: [goal_y]}}
  noise: 0.001                # starting noise variance (normalised outputs)
  restarts: 2                 # random restarts of the hyperparameter optimiser

evaluate:                     # with two recordings, each is predicted from the other one: a new goal
                              # from a single example is a poor guess (expect a low r2) - add recordings
  protocol: leave_one_out
  metrics: [rmse, r2, nlpd, coverage95]

# Next steps:
# - record more demonstrations (more goals) and drop them into demos/;
# - move to a new goal: predict with the policy at goal_y values not shown (lfdkit plot);
# - add 'adapt:' via-points to pass through a given point (docs/adaptation.md).
"""


def init_project(folder: str | Path) -> list[Path]:
    """Create ``folder`` with ``task.yaml`` and ``demos/reach-1.csv``, ``demos/reach-2.csv``.

    Returns the paths written. Raises :class:`LfdkitError` if ``folder`` exists and is not an
    empty folder (nothing is overwritten) or cannot be created.
    """
    root = Path(folder)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise LfdkitError(f"init {root}: exists and is not an empty folder; choose a new folder")
    name = "".join(c if c.isalnum() or c in "-_" else "_" for c in root.resolve().name) or "reaching"
    written: list[Path] = []
    try:
        (root / "demos").mkdir(parents=True, exist_ok=True)
        task = root / "task.yaml"
        with open(task, "x", encoding="utf-8") as fh:
            fh.write(TASK_TEMPLATE.format(name=name))
        written.append(task)
        for demo in reaching_demonstrations(INIT_GOALS, seed=0):
            path = root / "demos" / f"{demo.name}.csv"
            if path.exists():
                raise LfdkitError(f"init {root}: {path} already exists; nothing is overwritten")
            written.append(write_csv(demo, path))
    except OSError as exc:
        raise LfdkitError(f"init {root}: cannot write {exc.filename or root}: {exc.strerror or exc}") from None
    return written
