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
    # the variant is scored on the named split as well as on the main one, and every metric per output
    prefixes = ("", "smooth.", "interpolation.", "smooth.interpolation.")
    assert set(m) == {f"{p}{name}{out}" for p in prefixes for name in ("r2", "rmse") for out in ("", "[y]")}
    assert m["smooth.interpolation.r2"] < m["interpolation.r2"]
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

    monkeypatch.setattr(evaluation.protocols()["train_test"], "run", broken)  # the registered protocol
    with pytest.raises(LfdkitError, match=r"^evaluate: protocol 'train_test' \(lfdkit [\w.]+\): cannot score this$"):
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

        def interval(self, level):  # with logpdf: a lfdkit.contracts.PredictiveDistribution
            return self.mean - 1.0, self.mean + 1.0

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


# ----------------------------------------------------------------------------- leak-free evaluation

def _write_warped_demos(folder: Path, n: int = 5, T: int = 40, units: dict[str, str] | None = None) -> None:
    """Demonstrations of one path y(u) = sin(2 pi u) at different speeds (u = v ** p)."""
    folder.mkdir()
    for k in range(n):
        v = np.linspace(0, 1, T)
        u = v ** (0.7 + 0.15 * k)
        channels = {"y": np.sin(2 * np.pi * u), "z": 2.0 * u}
        write_npz(Demonstration(name=f"d{k}", t=v * (1.0 + 0.2 * k), channels=channels, attrs={"k": k},
                                units=units or {}), folder / f"d{k}.npz")


ALIGNED = """\
name: aligned
demonstrations: {type: files, paths: ["demos/*.npz"]}
outputs: [y, z]
align: {type: dtw, reference: medoid, n_samples: 15}
policy: {type: gp, kernel: {type: se, lengthscale: 0.2}, noise: 0.001, optimize: false}
evaluate: {protocol: leave_one_out, metrics: [rmse, nlpd]}
report: {plots: false}
"""


@pytest.fixture
def aligned_task(tmp_path: Path) -> Path:
    _write_warped_demos(tmp_path / "demos", units={"y": "m", "z": "rad", "t": "s"})
    path = tmp_path / "task.yaml"
    path.write_text(ALIGNED)
    return path


def _spy_on_alignment(monkeypatch) -> list[list[str]]:
    """Record the names of the demonstrations every DTW alignment is computed on."""
    from lfdkit.alignment.align import DTWAligner

    seen: list[list[str]] = []
    original = DTWAligner.align_with_info

    def spy(self, demos, channels=None):
        seen.append([d.name for d in demos])
        return original(self, demos, channels)

    monkeypatch.setattr(DTWAligner, "align_with_info", spy)
    return seen


def test_leave_one_out_aligns_each_fold_without_its_test_demonstration(aligned_task: Path, tmp_path: Path,
                                                                        monkeypatch) -> None:
    seen = _spy_on_alignment(monkeypatch)
    report = lfdkit.run(aligned_task, out=tmp_path / "out")
    names = {f"d{k}" for k in range(5)}
    folds = report["details"]["folds"]["main"]
    for fold in folds:
        # an alignment was fitted on exactly the other demonstrations, and its reference is one of them
        assert sorted(names - {fold["test"]}) in [sorted(s) for s in seen]
        assert fold["reference"] in names - {fold["test"]}
    # every alignment but the one of the final policy (all five) lacks some demonstration
    assert sum(set(s) == names for s in seen) == 1
    assert report["details"]["alignment"]["reference"] in names
    assert report["details"]["evaluation"]["test_alignment"] == "own_phase"


def _capture_folds(monkeypatch) -> dict[str, list]:
    """The protocol's per-fold results (with X, Y and the predictions; not in report.json)."""
    from lfdkit import pipeline

    captured: dict[str, list] = {}
    original = pipeline._report

    def keep(ctx):
        captured.update(ctx.cache["folds"])
        return original(ctx)

    monkeypatch.setattr(pipeline, "_report", keep)
    return captured


def test_a_test_demonstration_does_not_change_its_folds_alignment_or_policy(aligned_task: Path, tmp_path: Path,
                                                                             monkeypatch) -> None:
    """Give d2 other values (same times): the fold testing d2 predicts exactly as before.

    Before, d2 took part in the medoid choice and was warped with the others before any split."""
    from lfdkit.data.formats import read_npz

    captured = _capture_folds(monkeypatch)
    first = lfdkit.run(aligned_task, out=tmp_path / "a")
    before = dict(captured["main"])["d2"]
    path = aligned_task.parent / "demos" / "d2.npz"
    d = read_npz(path)
    write_npz(d.replace(channels={"y": 3.0 * np.cos(6 * np.pi * d.phase), "z": 5.0 * d.phase ** 3}), path)
    second = lfdkit.run(aligned_task, out=tmp_path / "b")
    after = dict(captured["main"])["d2"]
    np.testing.assert_array_equal(before["X"], after["X"])
    np.testing.assert_array_equal(before["mean"], after["mean"])
    np.testing.assert_array_equal(before["var"], after["var"])
    assert not np.array_equal(before["Y"], after["Y"])
    ref = {f["test"]: f["reference"] for f in first["details"]["folds"]["main"]}
    assert ref["d2"] == {f["test"]: f["reference"] for f in second["details"]["folds"]["main"]}["d2"]


def test_held_out_demonstrations_take_no_part_in_the_alignment(aligned_task: Path, tmp_path: Path,
                                                               monkeypatch) -> None:
    seen = _spy_on_alignment(monkeypatch)
    aligned_task.write_text(ALIGNED.replace("evaluate: {protocol: leave_one_out, metrics: [rmse, nlpd]}",
                                            "evaluate: {protocol: online_adaptation, holdout: {k: [4]}, "
                                            "options: {step: 10}}"))
    report = lfdkit.run(aligned_task, out=tmp_path / "out")
    assert seen and all("d4" not in s for s in seen)
    assert report["details"]["alignment"]["reference"] != "d4"
    assert report["metrics"]["mspe_ratio"] > 0
    # per output, each in its own units
    assert {"mspe_ratio[y]", "mspe_ratio[z]", "mspe_final_prior[y]", "mspe_final_adaptive[z]"} <= set(report["metrics"])
    units = report["details"]["metric_units"]
    assert units["mspe_final_prior[y]"] == "m^2" and units["mspe_final_prior[z]"] == "rad^2"
    assert units["mspe_final_prior"].startswith("mixed")


def test_aligned_and_unaligned_runs_score_the_same_test_samples(aligned_task: Path, tmp_path: Path) -> None:
    aligned = lfdkit.run(aligned_task, out=tmp_path / "a")
    aligned_task.write_text(ALIGNED.replace("align: {type: dtw, reference: medoid, n_samples: 15}\n", ""))
    raw = lfdkit.run(aligned_task, out=tmp_path / "b")
    n_aligned = [f["n_test_samples"] for f in aligned["details"]["folds"]["main"]]
    n_raw = [f["n_test_samples"] for f in raw["details"]["folds"]["main"]]
    assert n_aligned == n_raw == [40] * 5  # every recorded sample, not the 15 aligned ones


def test_causal_test_alignment_is_recorded_and_scores_better_than_own_phase(aligned_task: Path,
                                                                            tmp_path: Path) -> None:
    """The demonstrations differ only in timing: placed by causal DTW they are predicted far better
    than at their own phase (which holds the timing differences)."""
    own = lfdkit.run(aligned_task, out=tmp_path / "a")
    aligned_task.write_text(ALIGNED.replace("metrics: [rmse, nlpd]}", "metrics: [rmse, nlpd], "
                                            "test_alignment: causal}"))
    causal = lfdkit.run(aligned_task, out=tmp_path / "b")
    assert causal["details"]["evaluation"]["test_alignment"] == "causal"
    assert causal["metrics"]["rmse"] < 0.5 * own["metrics"]["rmse"]


def test_per_output_metrics_and_their_units(aligned_task: Path, tmp_path: Path, monkeypatch) -> None:
    from lfdkit.metrics import nlpd_per_output, rmse_per_output

    captured = _capture_folds(monkeypatch)
    report = lfdkit.run(aligned_task, out=tmp_path / "out")
    folds = captured["main"]
    m, units = report["metrics"], report["details"]["metric_units"]
    for j, out in enumerate(["y", "z"]):
        expect = np.mean([rmse_per_output(f["Y"], f["mean"])[j] for _, f in folds])
        assert m[f"rmse[{out}]"] == pytest.approx(expect, rel=1e-12)
        expect = np.mean([nlpd_per_output(f["Y"], f["mean"], f["var"])[j] for _, f in folds])
        assert m[f"nlpd[{out}]"] == pytest.approx(expect, rel=1e-12)
    assert units["rmse[y]"] == "m" and units["rmse[z]"] == "rad"
    assert units["rmse"] == "mixed: y: m, z: rad (mean over outputs of different units)"
    assert units["nlpd[z]"] == "nats (density per rad)"
    fold = report["details"]["folds"]["main"][0]
    assert set(fold["per_output"]["rmse"]) == {"y", "z"}


def test_train_test_with_splits_only_runs_no_random_split(sized_task: Path, tmp_path: Path) -> None:
    sized_task.write_text(TASK.replace("  test_fraction: 0.5\n  stratify: [size]\n", ""))
    report = lfdkit.run(sized_task, out=tmp_path / "out")
    assert set(report["details"]["folds"]) == {"interpolation", "smooth.interpolation"}
    assert "r2" not in report["metrics"] and "split" not in report["details"]
    assert report["metrics"]["interpolation.r2"] > 0.9


@pytest.mark.parametrize("extra, message", [
    ("  variants: {v: {policy: {type: gp, kernel: {type: se}}}}\n",
     "evaluate.variants: protocol 'none' runs no evaluation, so 'variants' would be ignored"),
    ("  splits: {s: {train: {size: [1]}, test: {size: [2]}}}\n",
     "evaluate.splits: protocol 'none' runs no evaluation, so 'splits' would be ignored"),
    ("  metrics: [rmse]\n", "evaluate.metrics: protocol 'none' runs no evaluation"),
    ("  options: {step: 3}\n", "evaluate.options: protocol 'none' runs no evaluation"),
])
def test_protocol_none_refuses_the_settings_it_would_ignore(tmp_path: Path, extra: str, message: str) -> None:
    path = tmp_path / "task.yaml"
    path.write_text("name: t\ndemonstrations: {type: files, paths: [d/*.npz]}\noutputs: [y]\n"
                    "policy: {type: gp, kernel: {type: se}}\nevaluate:\n  protocol: none\n" + extra)
    with pytest.raises(SpecError, match=message) as info:
        lfdkit.load_task(path)
    assert f"{path}:7:" in str(info.value) or f"{path}:6:" in str(info.value)


def test_settings_a_protocol_cannot_honour_are_refused(sized_task: Path, tmp_path: Path) -> None:
    sized_task.write_text(TASK.replace("  metrics: [r2, rmse]\n", "  metrics: [r2, rmse]\n  test_alignment: causal\n"))
    with pytest.raises(SpecError, match="evaluate.test_alignment: causal places test demonstrations on the phase "
                                        "of an alignment; this task has no 'align' section"):
        lfdkit.load_task(sized_task)
    online = ("name: o\ndemonstrations: {type: files, paths: [d/*.npz]}\noutputs: [y]\n"
              "align: {type: dtw}\npolicy: {type: gp, kernel: {type: se}}\n"
              "evaluate: {protocol: online_adaptation, holdout: {k: [1]}, EXTRA}\n")
    path = tmp_path / "online.yaml"
    for extra, key in (("test_alignment: causal", "test_alignment"), ("metrics: [rmse]", "metrics")):
        path.write_text(online.replace("EXTRA", extra))
        with pytest.raises(SpecError, match=f"evaluate.{key}: protocol 'online_adaptation' does not use '{key}'"):
            lfdkit.load_task(path)


def test_score_per_output_uses_the_predictions_own_distribution_and_matches_the_aggregate() -> None:
    from scipy import stats

    from lfdkit.evaluation import score, score_per_output

    Y = np.array([[0.0, 1.0], [3.0, -1.0], [0.5, 0.2]])

    class T:
        mean, var = np.zeros((3, 2)), np.full((3, 2), 3.0)

        def logpdf(self, y):
            return stats.t.logpdf(y, 3.0)

        def interval(self, level):
            h = stats.t.ppf(0.5 + level / 2, 3.0)
            return -h * np.ones((3, 2)), h * np.ones((3, 2))

    per = score_per_output("nlpd", Y, T())
    np.testing.assert_allclose(per, -stats.t.logpdf(Y, 3.0).mean(axis=0))
    assert per.mean() == pytest.approx(score("nlpd", Y, T()))
    np.testing.assert_array_equal(score_per_output("coverage95", Y, T()), [1.0, 1.0])
    np.testing.assert_allclose(score_per_output("rmse", Y, T()), np.sqrt((Y ** 2).mean(axis=0)))


def test_causal_phase_matches_onto_the_policy_for_the_test_task_inputs(tmp_path: Path, monkeypatch) -> None:
    """Sizes 1-3 of one path, each at several speeds: a test motion of size 3 is 3 times as long as
    a size-1 reference, so its TCI against the reference alone runs ahead; matched onto the fold's
    policy at its own size it is placed well (and better than at its own phase)."""
    folder = tmp_path / "demos"
    folder.mkdir()
    for size in (1, 2, 3):
        for k in range(3):
            v = np.linspace(0, 1, 40)
            u = v ** (0.6 + 0.3 * k)
            write_npz(Demonstration(name=f"s{size}_{k}", t=v * (1.0 + 0.3 * k),
                                    channels={"y": size * np.sin(1.5 * np.pi * u)}, attrs={"size": size}),
                      folder / f"s{size}_{k}.npz")
    task = tmp_path / "task.yaml"
    text = TASK.replace("report: {plots: false}", "report: {plots: false}\nalign: {type: dtw, distance: tci, "
                        "reference: 0, n_samples: 30}").replace("  variants:\n    smooth: {policy: {type: gp, "
                        "kernel: {type: se, lengthscale: [5.0, 50.0]}, noise: 1.0, optimize: false}}\n", "")
    task.write_text(text)
    own = lfdkit.run(task, out=tmp_path / "a")
    task.write_text(text.replace("  metrics: [r2, rmse]\n", "  metrics: [r2, rmse]\n  test_alignment: causal\n"))
    causal = lfdkit.run(task, out=tmp_path / "b")
    assert causal["metrics"]["rmse"] < 0.5 * own["metrics"]["rmse"]  # measured 0.37 against 0.85
    assert causal["metrics"]["r2"] > 0.9
    from lfdkit import pipeline

    monkeypatch.setattr(pipeline.RunContext, "causal_template", lambda self, X, alignment, policy: None)
    onto_reference = lfdkit.run(task, out=tmp_path / "c")
    assert onto_reference["metrics"]["r2"] < causal["metrics"]["r2"] - 0.5  # measured -0.98
