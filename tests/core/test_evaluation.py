"""Evaluation protocols (lfdkit.evaluation): train/test, stratified splits, variants, named splits."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import SpecError

TASK = """\
name: sizes
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs:
  - {name: phase}
  - {name: size, type: integer}
outputs: [y]
policy:
  type: gp
  kernel: {type: se, lengthscale: [0.2, 2.0], variance: 1.0}
  noise: 0.001
  optimize: false
evaluate:
  protocol: train_test
  test_fraction: 0.5
  stratify: [size]
  metrics: [r2, rmse]
  variants:
    smooth: {policy: {type: gp, kernel: {type: se, lengthscale: [5.0, 50.0]}, noise: 1.0, optimize: false}}
  splits:
    interpolation: {train: {size: [1, 3]}, test: {size: [2]}}
report: {plots: false}
"""


@pytest.fixture
def sized_task(tmp_path: Path) -> Path:
    folder = tmp_path / "demos"
    folder.mkdir()
    rng = np.random.default_rng(1)
    for size in (1, 2, 3):
        for k in range(4):
            t = np.linspace(0, 1, 40)
            y = size * np.sin(2 * np.pi * t) + 0.01 * rng.standard_normal(40)
            write_npz(Demonstration(name=f"s{size}_{k}", t=t, channels={"y": y}, attrs={"size": size}),
                      folder / f"s{size}_{k}.npz")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def test_train_test_variants_and_splits(sized_task: Path, tmp_path: Path) -> None:
    report = lfdkit.run(sized_task, out=tmp_path / "out")
    m = report["metrics"]
    assert set(m) == {"r2", "rmse", "smooth.r2", "smooth.rmse", "interpolation.r2", "interpolation.rmse"}
    # a well-specified smooth kernel beats an over-smoothing, over-noisy one
    assert m["r2"] > 0.99 > m["smooth.r2"]
    assert m["interpolation.r2"] > 0.9
    split = report["details"]["split"]
    assert len(split["test"]) == 6 and not set(split["test"]) & set(split["train"])
    sizes = sorted(int(n[1]) for n in split["test"])
    assert sizes == [1, 1, 2, 2, 3, 3]  # stratified: half of each size
    assert json.loads((tmp_path / "out" / "report.json").read_text())["metrics"] == m


def test_unknown_protocol_is_a_spec_error(sized_task: Path) -> None:
    sized_task.write_text(TASK.replace("protocol: train_test", "protocol: k_fold"))
    with pytest.raises(SpecError, match="evaluate.protocol: unknown protocol 'k_fold'"):
        lfdkit.load_task(sized_task)


def test_score_uses_the_predictions_own_distribution() -> None:
    from types import SimpleNamespace

    from scipy import stats

    from lfdkit.evaluation import score

    Y = np.array([[0.0], [3.0]])
    gauss = SimpleNamespace(mean=np.zeros((2, 1)), var=np.ones((2, 1)))
    assert score("nlpd", Y, gauss) == pytest.approx(-stats.norm.logpdf(Y).mean())
    assert score("coverage95", Y, gauss) == 0.5

    class T:
        mean, var = np.zeros((2, 1)), np.full((2, 1), 3.0)

        def logpdf(self, y):
            return stats.t.logpdf(y, 3.0)

        def interval(self, level):
            h = stats.t.ppf(0.5 + level / 2, 3.0)
            return -h * np.ones((2, 1)), h * np.ones((2, 1))

    assert score("nlpd", Y, T()) == pytest.approx(-stats.t.logpdf(Y, 3.0).mean())
    assert score("coverage95", Y, T()) == 1.0  # 3.0 < t_{0.975, 3} = 3.18


def test_test_naming_every_demonstration_says_the_training_set_is_empty(sized_task: Path, tmp_path: Path) -> None:
    from lfdkit.errors import DataError

    names = ", ".join(f"s{size}_{k}" for size in (1, 2, 3) for k in range(4))
    sized_task.write_text(TASK.replace("  test_fraction: 0.5\n  stratify: [size]\n", f"  test: [{names}]\n"))
    with pytest.raises(DataError, match="evaluate.test names every one of the 12 demonstrations to learn from; "
                                        "the training set is empty"):
        lfdkit.run(sized_task, out=tmp_path / "out")


def test_split_overlap_found_when_run(sized_task: Path, tmp_path: Path) -> None:
    """Selectors on different attributes can overlap only through the data: refused when they do."""
    from lfdkit.errors import DataError

    sized_task.write_text(TASK.replace("interpolation: {train: {size: [1, 3]}, test: {size: [2]}}",
                                       "interpolation: {train: {size: [1, 3]}, test: {group: [g]}}"))
    folder = sized_task.parent / "demos"
    t = np.linspace(0, 1, 40)
    write_npz(Demonstration(name="s1_9", t=t, channels={"y": np.sin(2 * np.pi * t)}, attrs={"size": 1, "group": "g"}),
              folder / "s1_9.npz")
    with pytest.raises(DataError, match=r"evaluate.splits.interpolation: the demonstrations \['s1_9'\] match both"):
        lfdkit.run(sized_task, out=tmp_path / "out")


def test_online_adaptation_step_longer_than_a_demonstration(tmp_path: Path) -> None:
    from lfdkit.errors import DataError

    folder = tmp_path / "demos"
    folder.mkdir()
    for k in range(3):
        t = np.linspace(0, 1, 20)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": np.sin(2 * np.pi * t) + 0.1 * k},
                                attrs={"k": k}), folder / f"d{k}.npz")
    task = tmp_path / "task.yaml"
    task.write_text("name: online\ndemonstrations: {type: files, paths: [demos/*.npz]}\noutputs: [y]\n"
                    "policy: {type: gp, kernel: {type: se, lengthscale: 0.2}, noise: 0.01, optimize: false}\n"
                    "evaluate: {protocol: online_adaptation, holdout: {k: [2]}, options: {step: 20}}\n"
                    "report: {plots: false}\n")
    with pytest.raises(DataError, match="evaluate.options.step: 20 is not fewer than the 20 samples of the held-out "
                                        "demonstration 'd2'"):
        lfdkit.run(task, out=tmp_path / "out")
    task.write_text(task.read_text().replace("step: 20", "step: 4"))
    assert lfdkit.run(task, out=tmp_path / "out")["metrics"]["mspe_ratio"] > 0


def test_evaluation_and_plot_failures_are_one_line(sized_task: Path, tmp_path: Path, monkeypatch) -> None:
    from lfdkit import evaluation
    from lfdkit.errors import LfdkitError

    def broken(ctx):
        raise ValueError("cannot score this")

    monkeypatch.setitem(evaluation.PROTOCOLS, "train_test", broken)
    with pytest.raises(LfdkitError, match=r"^evaluate \(train_test\): cannot score this$"):
        lfdkit.run(sized_task, out=tmp_path / "out")
    monkeypatch.undo()
    from lfdkit.report import plots

    def broken_plot(ctx):
        raise RuntimeError("no canvas")

    monkeypatch.setattr(plots, "write_plots", broken_plot)
    sized_task.write_text(TASK.replace("report: {plots: false}", "report: {plots: true}"))
    with pytest.raises(LfdkitError, match=r"^report \(plots\): no canvas$"):
        lfdkit.run(sized_task, out=tmp_path / "out2")


@pytest.mark.parametrize("name", ["nlpd", "coverage95", "rmse"])
def test_score_refuses_nan_predictions_instead_of_reporting_nan_or_zero(name) -> None:
    from scipy import stats

    from lfdkit.errors import NumericalError
    from lfdkit.evaluation import score

    class T:  # a Student-t prediction whose mean went NaN: logpdf gives NaN, the interval NaN
        mean, var = np.array([[np.nan], [0.0]]), np.full((2, 1), 3.0)

        def logpdf(self, y):
            return stats.t.logpdf(y, 3.0, loc=self.mean)

        def interval(self, level):
            h = stats.t.ppf(0.5 + level / 2, 3.0)
            return self.mean - h, self.mean + h

    with pytest.raises(NumericalError, match="NaN"):
        score(name, np.array([[0.0], [1.0]]), T())


def test_score_refuses_an_infinite_nlpd() -> None:
    from lfdkit.errors import NumericalError
    from lfdkit.evaluation import score

    class P:
        mean, var = np.zeros((1, 1)), np.ones((1, 1))

        def logpdf(self, y):
            return np.array([[-np.inf]])

    with pytest.raises(NumericalError, match="metric nlpd: the score is inf"):
        score("nlpd", np.zeros((1, 1)), P())


def test_test_fraction_leaving_no_test_demonstration_names_the_setting_and_strata(sized_task: Path,
                                                                                  tmp_path: Path) -> None:
    from lfdkit.errors import DataError

    # 4 demonstrations per size: round(0.1 * 4) = 0 tested in each stratum
    sized_task.write_text(TASK.replace("test_fraction: 0.5", "test_fraction: 0.1"))
    with pytest.raises(DataError, match=r"evaluate.test_fraction: 0.1 of the 12 demonstrations leaves no test "
                                        r"demonstration \(evaluate.stratify \['size'\]: 3 groups of sizes \[4, 4, 4\]"):
        lfdkit.run(sized_task, out=tmp_path / "out")
    sized_task.write_text(TASK.replace("test_fraction: 0.5", "test_fraction: 0.9"))
    with pytest.raises(DataError, match=r"evaluate.test_fraction: 0.9 of the 12 demonstrations leaves no training"):
        lfdkit.run(sized_task, out=tmp_path / "out")
