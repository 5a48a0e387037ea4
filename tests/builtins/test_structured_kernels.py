"""Specs of the structured kernels: registration, validation messages, input names."""

import pytest

import lfdkit
from lfdkit.spec.input_names import resolve_input_names
from lfdkit.registry import get_registry

NAMES = ["anova", "compound_symmetry", "cosine", "group_compound_symmetry", "integer", "se3", "se3_dot"]


def test_registered():
    assert set(NAMES) <= set(get_registry().entries["kernel"])


def test_every_kernel_example_builds_and_round_trips():
    from lfdkit.testing.kernels import check_registered_kernel

    for name in NAMES:
        check_registered_kernel(name, n=6)


@pytest.mark.parametrize("mapping, message", [
    ({"type": "se3", "fixed": ["rho"]}, "unknown hyperparameter 'rho'"),
    ({"type": "se3", "form": "rq"}, "form"),
    ({"type": "cosine", "beta": -1.0}, "greater than 0"),
    ({"type": "compound_symmetry", "levels": 0}, "greater than 0"),
    ({"type": "integer", "kernel": {"type": "se"}, "warp": {"type": "gamma"}}, "warp"),
    ({"type": "anova", "kernels": []}, "at least 1"),
    ({"type": "anova", "kernels": [{"type": "se"}], "max_order": 0}, "greater than 0"),
])
def test_validation_messages(mapping, message):
    with pytest.raises(lfdkit.errors.SpecError, match=message):
        lfdkit.build("kernel", mapping)


def test_resolve_input_names():
    inputs = [{"name": "phase", "type": "real"}, {"name": "size", "type": "integer"},
              {"name": "letter", "type": "categorical", "levels": ["C", "G", "N", "S"]}]
    policy = {"type": "gp", "kernel": {"type": "anova", "kernels": [
        {"type": "se", "active_dims": ["phase"]},
        {"type": "integer", "kernel": {"type": "cosine"}, "active_dims": ["size"]},
        {"type": "compound_symmetry", "active_dims": ["letter"]}]}}
    out = resolve_input_names(policy, inputs)
    ks = out["kernel"]["kernels"]
    assert [k["active_dims"] for k in ks] == [[0], [1], [2]]
    assert ks[2]["levels"] == ["C", "G", "N", "S"]
    assert policy["kernel"]["kernels"][0]["active_dims"] == ["phase"]  # input left alone
    k = lfdkit.build("kernel", out["kernel"])
    assert k.kernels[2].levels == 4
    with pytest.raises(ValueError, match="not a task input; inputs are phase, size, letter"):
        resolve_input_names({"active_dims": ["time"]}, inputs)
    assert resolve_input_names({"active_dims": [1]}, ["a", "b"]) == {"active_dims": [1]}


def test_resolve_pose_names_to_six_columns():
    inputs = [{"name": "phase"}, {"name": "grasp", "type": "se3"}, {"name": "tool", "type": "categorical", "levels": ["a", "b"]}]
    out = resolve_input_names({"type": "product", "kernels": [
        {"type": "se3", "active_dims": ["grasp"]}, {"type": "compound_symmetry", "active_dims": ["tool"]},
        {"type": "se", "active_dims": ["phase", 7]}]}, inputs)
    assert out["kernels"][0]["active_dims"] == [1, 2, 3, 4, 5, 6]
    assert out["kernels"][1] == {"type": "compound_symmetry", "active_dims": [7], "levels": ["a", "b"]}
    assert out["kernels"][2]["active_dims"] == [0, 7]


def test_letters_task_file_and_a_small_fit():
    from pathlib import Path

    import numpy as np

    from lfdkit.data.letters import load_letters
    from lfdkit.metrics import r2

    task = lfdkit.load_task(Path(__file__).resolve().parents[2] / "tasks" / "letters.yaml")
    assert [v.name for v in task.inputs] == ["phase", "size", "letter"]
    assert set(task.evaluate.variants) == {"anova_se", "product_se", "sum_se", "product_matern", "sum_matern",
                                          "anova_weighted_se", "anova_weighted_matern"}
    assert task.align is not None and task.align.distance == "tci"
    for spec in [task.policy] + [v.policy for v in task.evaluate.variants.values()]:
        spec.build()
    data = load_letters(letters=["C", "S"], sizes=[3, 4, 5], demos=[0, 1, 2])
    test = [d.name for d in data if d.attrs["demo"] == 2 and d.attrs["size"] == 4]
    train, held = data.split(test)
    lv = {"letter": ["C", "S"]}
    X, Y = train.resample(15).design(["phase", "size", "letter"], ["x", "y"], levels=lv)
    Xt, Yt = held.subsample(10).design(["phase", "size", "letter"], ["x", "y"], levels=lv)
    mapping = task.policy.to_mapping()
    mapping["kernel"]["kernels"][2]["levels"] = 2
    policy = lfdkit.build("policy", {**mapping, "restarts": 0, "maxiter": 60})
    policy.fit(X, Y)
    assert policy.fit_info["n_unique"] == 15 * 6
    assert r2(Yt, policy.predict(Xt).mean) > 0.9
    assert np.isfinite(policy.log_marginal_likelihood())


@pytest.mark.parametrize("spec", [
    {"type": "se3", "priors": {"lengthscale": {"type": "lognormal", "loc": 0.0, "scale": 1.0}}},
    {"type": "cosine", "priors": {"beta": {"type": "gamma", "concentration": 2.0, "rate": 1.0}}},
    {"type": "compound_symmetry", "levels": 3, "priors": {"category_variance": {"type": "halfnormal", "scale": 1.0}}},
])
def test_structured_kernels_take_priors_and_round_trip(spec):
    import torch

    k = lfdkit.build("kernel", spec)
    (name, prior), = spec["priors"].items()
    assert k.to_spec()["priors"] == {name: prior}
    assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()
    assert torch.isfinite(k._params[name].log_prior())
    with pytest.raises(lfdkit.errors.SpecError, match="unknown hyperparameter 'nope'"):
        lfdkit.build("kernel", {**spec, "priors": {"nope": prior}})
