"""``lfdkit sweep`` (lfdkit.sweep): the product of settings, validated first, one table."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from lfdkit.cli import main
from lfdkit.errors import SpecError
from lfdkit.sweep import combinations, parse_set, set_dotted, split_values

TASK = """\
name: swept
seed: 2
demonstrations: {type: files, paths: ["demos/*.npz"]}
outputs: [y]
policy: {type: gp, kernel: {type: se, lengthscale: 0.3}, noise: 0.01, optimize: false}
evaluate: {protocol: leave_one_out, metrics: [rmse, nlpd]}
"""


@pytest.fixture
def sweep_task(tmp_path: Path) -> Path:
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    folder = tmp_path / "demos"
    folder.mkdir()
    rng = np.random.default_rng(5)
    for k in range(4):
        t = np.linspace(0.0, 1.0, 25)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": np.sin(2 * np.pi * t) + 0.05 * rng.standard_normal(25)}),
                  folder / f"d{k}.npz")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def test_values_split_on_commas_outside_brackets_and_quotes() -> None:
    assert split_values("0.1, 0.3") == ["0.1", "0.3"]
    assert split_values("[GShape, Angle],[JShape],'a,b'") == ["[GShape, Angle]", "[JShape]", "'a,b'"]
    assert parse_set("policy.kernel.lengthscale=0.1,0.3,1e-2") == ("policy.kernel.lengthscale", [0.1, 0.3, 0.01])
    assert parse_set("demonstrations.shapes=[GShape, Angle],[JShape]") == (
        "demonstrations.shapes", [["GShape", "Angle"], ["JShape"]])
    with pytest.raises(SpecError, match="expected KEY=VALUE"):
        parse_set("policy.noise")
    with pytest.raises(SpecError, match="an empty value"):
        parse_set("policy.noise=0.1,")
    with pytest.raises(SpecError, match="not a dotted key"):
        parse_set("policy..noise=0.1")


def test_set_dotted_creates_mappings_indexes_lists_and_names_a_bad_path() -> None:
    data = {"policy": {"kernel": {"type": "se"}}, "adapt": [{"type": "via", "variance": 1.0}]}
    set_dotted(data, "policy.kernel.lengthscale", 0.5)
    set_dotted(data, "evaluate.test_fraction", 0.25)
    set_dotted(data, "adapt.0.variance", 2.0)
    assert data == {"policy": {"kernel": {"type": "se", "lengthscale": 0.5}}, "evaluate": {"test_fraction": 0.25},
                    "adapt": [{"type": "via", "variance": 2.0}]}
    with pytest.raises(SpecError, match=r"policy\.kernel\.type is 'se', not a mapping"):
        set_dotted(data, "policy.kernel.type.x", 1)
    with pytest.raises(SpecError, match="'3' is not an index of a list of 1 item"):
        set_dotted(data, "adapt.3.variance", 1)


def test_combinations_are_the_product_last_key_fastest() -> None:
    assert combinations({"a": [1, 2], "b": ["x", "y"]}) == [
        {"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 2, "b": "x"}, {"a": 2, "b": "y"}]
    with pytest.raises(SpecError, match="a sweep runs at most"):
        combinations({k: list(range(10)) for k in "abcde"})


@pytest.mark.slow  # end-to-end runs
def test_sweep_writes_one_table_equal_to_single_runs_and_jobs_2_agrees(sweep_task: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", str(sweep_task), "--set", "policy.kernel.lengthscale=0.1,0.4", "--metric", "nlpd",
                 "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [r["policy.kernel.lengthscale"] for r in rows] == ["0.1", "0.4"]
    table = json.loads((out / "sweep.json").read_text())
    assert table["metric"] == "nlpd" and table["keys"] == ["policy.kernel.lengthscale"]
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # each row is exactly what lfdkit run reports for the task with that setting
    single = tmp_path / "single.yaml"
    single.write_text(TASK.replace("lengthscale: 0.3", "lengthscale: 0.4"))
    assert main(["run", str(single), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    report = json.loads((tmp_path / "one" / "report.json").read_text())
    assert table["combinations"][1]["metrics"] == report["metrics"]
    assert float(rows[1]["rmse"]) == report["metrics"]["rmse"]
    # the combinations as jobs of two worker processes: the same table
    assert main(["sweep", str(sweep_task), "--set", "policy.kernel.lengthscale=0.1,0.4", "--metric", "nlpd",
                 "--out", str(tmp_path / "sweep2"), "--quiet", "--jobs", "2"]) == 0
    assert (tmp_path / "sweep2" / "sweep.csv").read_text() == (out / "sweep.csv").read_text()


def test_every_combination_is_validated_before_anything_runs(sweep_task: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "sweep"
    code = main(["sweep", str(sweep_task), "--set", "policy.kernel.lengthscale=0.1,-1", "--set",
                 "policy.noise=0.01,oops", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert "sweep combination 1 (policy.kernel.lengthscale=0.1, policy.noise=\"oops\"): policy.noise" in err
    assert "sweep combination 2 (policy.kernel.lengthscale=-1, policy.noise=0.01): policy.kernel.lengthscale" in err
    assert "sweep combination 3" in err and "sweep combination 0" not in err
    assert not out.exists()  # nothing ran, nothing was written


def test_sweep_file_and_a_metric_the_task_does_not_report(sweep_task: Path, tmp_path: Path, capsys) -> None:
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text("set:\n  policy.noise: [0.01, 0.1]\nmetric: r2\n")
    code = main(["sweep", str(sweep_task), "--file", str(sweep_file), "--out", str(tmp_path / "s")])
    assert code == 2
    assert "--metric r2: 'r2' is not one of the task's evaluate.metrics (rmse, nlpd)" in capsys.readouterr().err
    sweep_file.write_text("set:\n  policy.noise: 0.1\n")
    assert main(["sweep", str(sweep_task), "--file", str(sweep_file)]) == 2
    assert "set.policy.noise: expected a non-empty list of values" in capsys.readouterr().err


def test_sweep_never_writes_into_a_folder_of_user_files(sweep_task: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "sweep.csv").write_text("my own table\n")
    code = main(["sweep", str(sweep_task), "--set", "policy.noise=0.01", "--out", str(out), "--quiet"])
    assert code == 2
    assert "--out" in capsys.readouterr().err
    assert (out / "sweep.csv").read_text() == "my own table\n"
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv"]
