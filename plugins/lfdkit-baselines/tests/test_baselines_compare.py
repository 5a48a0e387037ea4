"""``lfdkit compare`` on a tiny phase task with baselines: its files, the best values, the paired
tests, a DMP's n/a for the metrics that need a variance, and a failing method as a row."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lfdkit.plugin import Demonstration
from lfdkit.compare import run_compare
from lfdkit.data.formats import write_npz

TASK = """\
name: tiny
seed: 0
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs:
  - {name: phase}
outputs: [y]
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.2, variance: 1.0}
  noise: 0.01
  optimize: false
evaluate:
  protocol: leave_one_out
  metrics: [rmse, nlpd, coverage95]
report: {plots: false}
"""


@pytest.fixture
def tiny_task(tmp_path: Path) -> Path:
    folder = tmp_path / "demos"
    folder.mkdir()
    rng = np.random.default_rng(3)
    for k in range(7):  # 7 folds: enough for a paired Wilcoxon test at 0.05
        t = np.linspace(0, 1, 25)  # 6 x 25 training samples: fewer than the broken GMR's 200 components
        y = np.sin(2 * np.pi * t) * (1 + 0.05 * rng.standard_normal()) + 0.02 * rng.standard_normal(25)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": y}), folder / f"d{k}.npz")
    (tmp_path / "task.yaml").write_text(TASK)
    (tmp_path / "broken.yaml").write_text("type: gmr\nn_components: 200\n")  # more components than samples
    return tmp_path / "task.yaml"


@pytest.mark.slow  # 4 methods x 7 folds plus the final fits: over 10 s
def test_compare_writes_table_plot_tests_and_failures(tiny_task: Path, tmp_path: Path) -> None:
    out, summary = run_compare(tiny_task, ["gp", "gmr", "dmp", f"broken={tmp_path / 'broken.yaml'}"],
                               out=tmp_path / "cmp", progress=False)
    for name in ("compare.json", "compare.md", "compare.png"):
        assert (out / name).is_file()
    assert json.loads((out / "compare.json").read_text()) == json.loads(json.dumps(summary))
    methods = {m["label"]: m for m in summary["methods"]}
    # the failing method is a row with its error, the others ran
    assert methods["broken"]["error"] and "200" in methods["broken"]["error"]
    assert all(methods[k]["error"] is None for k in ("gp", "gmr", "dmp"))
    # a DMP has no variance: its NLPD and coverage are null, n/a in the table, never best
    assert methods["dmp"]["metrics"]["nlpd"] is None and methods["dmp"]["metrics"]["coverage95"] is None
    assert isinstance(methods["dmp"]["metrics"]["rmse"], float)
    assert summary["best"]["nlpd"] in ("gp", "gmr") and summary["best"]["coverage95"] in ("gp", "gmr")
    rmse = {k: methods[k]["metrics"]["rmse"] for k in ("gp", "gmr", "dmp")}
    assert summary["best"]["rmse"] == min(rmse, key=rmse.get)
    md = (out / "compare.md").read_text()
    dmp_row = next(line for line in md.splitlines() if line.startswith("| dmp |"))
    assert dmp_row.count("n/a") == 2
    best_row = next(line for line in md.splitlines() if line.startswith(f"| {summary['best']['rmse']} |"))
    assert f"**{rmse[summary['best']['rmse']]:.4g}**" in best_row
    assert next(line for line in md.splitlines() if line.startswith("| broken |")).count("failed:") == 1
    # paired tests over the 7 common folds for RMSE: the best against each other method that ran
    rows = summary["tests"]["rmse"]
    assert {r["other"] for r in rows} == {"gp", "gmr", "dmp"} - {summary["best"]["rmse"]}
    assert all(r["folds"] == 7 and 0 <= r["p_holm"] <= 1 and isinstance(r["significant"], bool) for r in rows)
    assert "Wilcoxon" in md and "(Holm)" in md
    nlpd_dmp = next(r for r in summary["tests"]["nlpd"] if r["other"] == "dmp")
    assert nlpd_dmp["p"] is None and nlpd_dmp["note"].startswith("n/a")
    assert "predicts no variance" in methods["dmp"]["metric_notes"]["nlpd"]
