"""Saving and loading adapted policies (via-points, products, nested) and the pipeline's
OUT/policy_adapted/: bit-identical round trips, DataError for corrupt folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import lfdkit
from lfdkit.adaptation.product import PolicyProduct, ProductPolicy
from lfdkit.adaptation.via_points import ViaPointPolicy, ViaPoints
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import DataError
from lfdkit.uncertainty.correlation import SECorrelation


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def gp_policy(X, Y, ls=0.2, noise=0.01):
    spec = {"type": "gp", "kernel": {"type": "se", "lengthscale": ls, "variance": 1.0},
            "noise": noise, "optimize": False, "normalize_y": False}
    return lfdkit.build("policy", spec).fit(X, Y)


def data():
    X = np.linspace(0, 1, 15)[:, None]
    Y = np.column_stack([np.sin(2 * np.pi * X[:, 0]), np.cos(2 * np.pi * X[:, 0])])
    return X, Y


XS = np.linspace(0, 1, 9)[:, None]


def assert_same_predictions(a, b):
    for full_cov in (False, True):
        p, q = a.predict(XS, full_cov=full_cov), b.predict(XS, full_cov=full_cov)
        np.testing.assert_array_equal(p.mean, q.mean)
        np.testing.assert_array_equal(p.var, q.var)
        if full_cov:
            np.testing.assert_array_equal(p.cov, q.cov)


def round_trip(policy, directory: Path):
    policy.save(directory)
    return lfdkit.load_policy(directory)


def test_via_points_round_trip_is_bit_identical(tmp_path: Path) -> None:
    X, Y = data()
    adapted = ViaPoints([[0.3], [0.7]], [[0.5, np.nan], [-0.2, 0.4]], variance=[1e-4, 1e-3],
                        correlation=SECorrelation(0.2)).apply(gp_policy(X, Y))
    loaded = round_trip(adapted, tmp_path / "adapted")
    assert isinstance(loaded, ViaPointPolicy)
    assert (tmp_path / "adapted" / "base" / "policy.json").is_file()
    assert json.loads((tmp_path / "adapted" / "policy.json").read_text())["adapted"]["type"] == "via_points"
    np.testing.assert_array_equal(loaded.via.variance, adapted.via.variance)
    assert_same_predictions(adapted, loaded)


def test_via_points_with_a_profile_round_trip(tmp_path: Path) -> None:
    X, Y = data()
    adapted = lfdkit.build("adaptation", {
        "type": "via_points", "points": [{"input": 0.4, "output": [1.0, 0.0]}],
        "profile": {"inputs": [0.0, 1.0], "variances": [1e-2, 1e-5]}}).apply(gp_policy(X, Y))
    assert_same_predictions(adapted, round_trip(adapted, tmp_path / "a"))


@pytest.mark.parametrize("joint", [False, True])
def test_product_round_trip_is_bit_identical(tmp_path: Path, joint: bool) -> None:
    X, Y = data()
    combined = PolicyProduct(joint=joint).apply(gp_policy(X, Y), gp_policy(X, 0.5 * Y, ls=0.3))
    loaded = round_trip(combined, tmp_path / "product")
    assert isinstance(loaded, ProductPolicy) and loaded.joint is joint and len(loaded.policies) == 2
    assert (tmp_path / "product" / "factors" / "1" / "arrays.npz").is_file()
    assert_same_predictions(combined, loaded)


def test_via_points_on_a_product_round_trip(tmp_path: Path) -> None:
    X, Y = data()
    combined = PolicyProduct(joint=True).apply(gp_policy(X, Y), gp_policy(X, 0.5 * Y, ls=0.3))
    nested = ViaPoints([[0.5]], [[1.0, 0.0]], variance=1e-6).apply(combined)
    nested = ViaPoints([[0.9]], [[np.nan, 2.0]], variance=1e-5).apply(nested)
    loaded = round_trip(nested, tmp_path / "nested")
    assert isinstance(loaded.base, ViaPointPolicy) and isinstance(loaded.base.base, ProductPolicy)
    assert (tmp_path / "nested" / "base" / "base" / "factors" / "0" / "policy.json").is_file()
    assert_same_predictions(nested, loaded)


def test_input_schema_is_kept(tmp_path: Path) -> None:
    from lfdkit.inputs import InputSchema, Variable

    X, Y = data()
    pol = gp_policy(X, Y)
    pol.input_schema = InputSchema([Variable("phase", "continuous", None)])
    adapted = ViaPoints([[0.5]], [[1.0, 0.0]]).apply(pol)
    loaded = round_trip(adapted, tmp_path / "a")
    assert (tmp_path / "a" / "inputs.json").is_file()
    assert loaded.input_schema == pol.input_schema
    np.testing.assert_array_equal(loaded.predict({"phase": XS[:, 0]}).mean, adapted.predict(XS).mean)


def test_corrupt_or_missing_parts_are_data_errors(tmp_path: Path) -> None:
    X, Y = data()
    d = tmp_path / "a"
    ViaPoints([[0.5]], [[1.0, 0.0]]).apply(gp_policy(X, Y)).save(d)
    meta = json.loads((d / "policy.json").read_text())
    (d / "policy.json").write_text(json.dumps({**meta, "adapted": {"type": "warp"}}))
    with pytest.raises(DataError, match=r"a[/\\]policy\.json: 'adapted' must be"):
        lfdkit.load_policy(d)
    (d / "policy.json").write_text(json.dumps({**meta, "parts": ["../elsewhere"]}))
    with pytest.raises(DataError, match=r"policy\.json: 'parts' must be"):
        lfdkit.load_policy(d)
    (d / "policy.json").write_text(json.dumps({**meta, "adapted": {"type": "via_points"}}))
    with pytest.raises(DataError, match=r"policy\.json: adapted: no entry 'correlation'"):
        lfdkit.load_policy(d)
    (d / "policy.json").write_text(json.dumps(meta))
    np.savez(d / "arrays.npz", via_inputs=np.zeros((1, 3)), via_outputs=np.zeros((1, 2)),
             via_variance=np.ones((1, 2)))
    with pytest.raises(DataError, match=r"policy\.json: cannot restore the saved 'via_points' adaptation"):
        lfdkit.load_policy(d)
    (d / "base" / "arrays.npz").unlink()
    with pytest.raises(DataError, match=r"base[/\\]arrays\.npz: cannot read the saved arrays"):
        lfdkit.load_policy(d)


TASK = """\
name: adapted
demonstrations: {type: files, paths: ["demos/*.npz"]}
outputs: [y]
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.3, variance: 1.0}
  noise: 0.0001
  optimize: false
adapt: [{type: via_points, variance: 1.0e-12, points: [{input: 0.5, output: [2.0]}]}]
evaluate: {protocol: none}
report: {plots: false}
"""


@pytest.fixture
def task_file(tmp_path: Path) -> Path:
    folder = tmp_path / "demos"
    folder.mkdir()
    for k, a in enumerate((0.9, 1.0, 1.1)):
        t = np.linspace(0.0, 2.0, 25)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": a * np.sin(np.pi * t)}), folder / f"d{k}.npz")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def test_run_saves_the_adapted_policy(task_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    report = lfdkit.run(task_file, out=out)
    assert "policy_adapted/" in report["artifacts"] and "policy/" in report["artifacts"]
    assert report["details"]["adapt"] == {"operators": ["via_points"], "policy": "policy_adapted/"}
    assert "policy_adapted/" in json.loads((out / ".lfdkit-run.json").read_text())["artifacts"]
    adapted = lfdkit.load_policy(out / "policy_adapted")
    learnt = lfdkit.load_policy(out / "policy")
    assert isinstance(adapted, ViaPointPolicy) and not isinstance(learnt, ViaPointPolicy)
    assert (out / "policy_adapted" / "inputs.json").is_file()
    assert adapted.predict(np.array([[0.5]])).mean[0, 0] == pytest.approx(2.0, abs=1e-6)
    assert abs(learnt.predict(np.array([[0.5]])).mean[0, 0] - 2.0) > 0.5
    # a rerun into the folder replaces it; without adapt: it is removed (listed in the marker)
    task_file.write_text(TASK.replace("adapt: [{type: via_points, variance: 1.0e-12, points: [{input: 0.5, output: [2.0]}]}]\n", ""))
    report = lfdkit.run(task_file, out=out)
    assert "policy_adapted/" not in report["artifacts"] and not (out / "policy_adapted").exists()


def test_corrupt_policy_adapted_json_is_a_data_error(task_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    lfdkit.run(task_file, out=out)
    meta = out / "policy_adapted" / "policy.json"
    meta.write_text(meta.read_text()[:-20])
    with pytest.raises(DataError, match=r"policy_adapted[/\\]policy\.json:\d+:\d+: invalid JSON .*saved policy"):
        lfdkit.load_policy(out / "policy_adapted")
