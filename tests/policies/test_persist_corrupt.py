"""Loading a corrupt saved policy folder: one DataError naming the file and what is wrong
(lfdkit.persist is the one validation layer), for every built-in policy type."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.errors import DataError

X = np.repeat(np.linspace(0.0, 1.0, 10), 2)[:, None]
Y = np.column_stack([np.sin(4 * X[:, 0]), np.cos(3 * X[:, 0])]) + 0.05 * np.random.default_rng(0).normal(size=(20, 2))
SE = {"type": "se", "lengthscale": 0.3}


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    """A fitted two-output gp policy, saved."""
    d = tmp_path_factory.mktemp("saved") / "policy"
    lfdkit.build("policy", {"type": "gp", "kernel": SE, "optimize": False}).fit(X, Y).save(d)
    return d


@pytest.fixture
def copy(saved, tmp_path) -> Path:
    d = tmp_path / "p"
    shutil.copytree(saved, d)
    return d


def edit_json(d: Path, fn) -> None:
    meta = json.loads((d / "policy.json").read_text())
    fn(meta)
    (d / "policy.json").write_text(json.dumps(meta))


def edit_arrays(d: Path, fn) -> None:
    with np.load(d / "arrays.npz") as z:
        arrays = dict(z)
    fn(arrays)
    np.savez(d / "arrays.npz", **arrays)


def load_fails(d: Path, match: str) -> DataError:
    with pytest.raises(DataError, match=match) as err:
        lfdkit.load_policy(d)
    return err.value


def test_the_saved_policy_loads(saved):
    np.testing.assert_array_equal(lfdkit.load_policy(saved).predict(X).mean.shape, (20, 2))


@pytest.mark.parametrize("text", ["[1, 2]", "null", "3", '"gp"'])
def test_policy_json_that_is_not_an_object(copy, text):
    (copy / "policy.json").write_text(text)
    load_fails(copy, r"p/policy\.json: not an lfdkit policy \(a saved policy is a JSON object")


@pytest.mark.parametrize("content", [b"PK\x03\x04garbage", b"", b"garbage"])
def test_garbage_arrays(copy, content):
    (copy / "arrays.npz").write_bytes(content)
    load_fails(copy, r"p/arrays\.npz: cannot read the saved arrays: not a \.npz \(zip\) archive")


def test_truncated_arrays(copy):
    data = (copy / "arrays.npz").read_bytes()
    for n in (500, len(data) // 2, len(data) - 30):
        (copy / "arrays.npz").write_bytes(data[:n])
        load_fails(copy, r"p/arrays\.npz: cannot read the saved arrays")


@pytest.mark.parametrize("key", ["X", "Y", "y_std", "raw_kernel_1", "raw_noise_0"])
def test_a_missing_array(copy, key):
    edit_arrays(copy, lambda z: z.pop(key))
    load_fails(copy, rf"p/arrays\.npz: no array '{key}' \(the saved policy is incomplete")


def test_missing_outputs_entry_and_missing_keys_inside_it(copy):
    edit_json(copy, lambda m: m["outputs"][1].pop("noise"))
    load_fails(copy, r"p/policy\.json: outputs\[1\]: no entry 'noise'")
    edit_json(copy, lambda m: m.pop("outputs"))
    load_fails(copy, r"p/policy\.json: no entry 'outputs'")


def test_outputs_shorter_or_longer_than_the_outputs(copy):
    """Was: the missing output predicted uninitialised np.empty memory."""
    edit_json(copy, lambda m: m.update(outputs=m["outputs"][:1]))
    load_fails(copy, r"p/policy\.json: 'outputs' describes 1 outputs but the policy has 2")
    edit_json(copy, lambda m: m.update(outputs=m["outputs"] * 3))
    load_fails(copy, r"p/policy\.json: 'outputs' describes 3 outputs")
    edit_json(copy, lambda m: m.update(outputs={"kernel": SE}))
    load_fails(copy, r"p/policy\.json: 'outputs' must be a list of objects")


@pytest.mark.parametrize("raw", [np.zeros(1), np.zeros(0), np.zeros(3), np.array([np.nan, 0.0])])
def test_raw_kernel_of_the_wrong_length_or_not_finite(copy, raw):
    edit_arrays(copy, lambda z: z.update(raw_kernel_0=raw))
    load_fails(copy, r"p/arrays\.npz: array 'raw_kernel_0' (holds \d raw values, the saved parameters take 2"
                     r"|has non-finite raw values)")


@pytest.mark.parametrize("y_std", [np.zeros(2), np.array([1.0, np.nan]), np.array([1.0, -2.0]), np.ones(3)])
def test_bad_standardisation(copy, y_std):
    """Was: y_std = 0 loaded and predicted NaN means."""
    edit_arrays(copy, lambda z: z.update(y_std=y_std))
    load_fails(copy, r"p/arrays\.npz: array 'y_std' \(output standardisation\) (must be finite and > 0|has shape)")


@pytest.mark.parametrize("change, match", [
    (lambda z: z.update(X=z["X"][:5]), r"array 'X' \(training inputs\) has shape \(5, 1\), expected \(20, 1\)"),
    (lambda z: z["X"].__setitem__((0, 0), np.inf), r"array 'X' \(training inputs\) has non-finite values"),
    (lambda z: z.update(Y=z["Y"][:, 0]), r"array 'Y' \(training outputs\) has shape \(20,\)"),
    (lambda z: z.update(X=np.array(["a"] * 20)), r"array 'X' has dtype <U1, expected numbers"),
])
def test_inconsistent_arrays(copy, change, match):
    edit_arrays(copy, change)
    load_fails(copy, r"p/arrays\.npz: " + match)


def test_shapes_must_agree_with_the_arrays(copy):
    edit_json(copy, lambda m: m["shapes"].update(input_dim=5))
    load_fails(copy, r"p/arrays\.npz: array 'X' .* expected \(20, 5\) from .*p/policy\.json")
    edit_json(copy, lambda m: m["shapes"].update(input_dim="1"))
    load_fails(copy, r"p/policy\.json: shapes\.input_dim must be an integer")


@pytest.mark.parametrize("policy, match", [
    ("gp", r"'policy' must be the policy's mapping"),
    ({"type": "nope"}, r"policy: .*unknown policy type 'nope'"),
])
def test_bad_policy_mapping(copy, policy, match):
    edit_json(copy, lambda m: m.update(policy=policy))
    load_fails(copy, r"p/policy\.json: " + match)


def test_a_kernel_spec_the_build_refuses_names_the_file(copy):
    edit_json(copy, lambda m: m["outputs"][0]["kernel"].update(lengthscale=-1))
    load_fails(copy, r"p/policy\.json: cannot restore the saved 'gp' policy.*lengthscale")


def test_format_and_version(copy):
    edit_json(copy, lambda m: m.update(lfdkit_version="9.9.9"))
    with pytest.warns(UserWarning, match=r"p/policy\.json: saved by lfdkit 9\.9\.9, newer than the installed"):
        lfdkit.load_policy(copy)
    edit_json(copy, lambda m: m.update(lfdkit_version=lfdkit.__version__))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lfdkit.load_policy(copy)
    edit_json(copy, lambda m: m.update(lfdkit_version=9))
    load_fails(copy, r"p/policy\.json: 'lfdkit_version' must be a version string")
    edit_json(copy, lambda m: m.update(format="lfdkit.policy/2"))
    load_fails(copy, r"p/policy\.json: not an lfdkit policy this lfdkit reads \(format 'lfdkit\.policy/2'")


def test_not_a_folder(tmp_path):
    (tmp_path / "task.yaml").write_text("name: x\n")
    load_fails(tmp_path / "task.yaml", r"task\.yaml: not a saved policy folder \(not a folder")
    load_fails(tmp_path / "nothing", r"nothing: not a saved policy folder \(no such folder")


def test_a_bad_input_schema_names_inputs_json(copy):
    (copy / "inputs.json").write_text('[{"name": "phase"}, {"name": "phase"}]')
    load_fails(copy, r"p/inputs\.json: cannot read the saved input schema: .*distinct names")


# ------------------------------------------------------------ the other policy types
def _fitted(kind: str):
    if kind == "lmc":
        return lfdkit.build("policy", {"type": "lmc", "kernels": [SE], "rank": 1, "optimize": False}).fit(X, Y)
    if kind == "gp_derivative":
        return lfdkit.build("policy", {"type": "gp_derivative", "kernel": SE, "optimize": False}).fit(
            X, Y, dY=np.cos(X).repeat(2, axis=1), dX=X)
    return lfdkit.build("policy", {"type": "gp", "kernel": SE, "restarts": 0, "maxiter": 5,
                                   "uncertainty": {"type": "heteroscedastic", "max_iter": 1}}).fit(X, Y)


@pytest.mark.parametrize("kind, raw_key, extra", [
    ("lmc", "raw_kernel", None),
    ("gp_derivative", "raw_derivative_noise_1", "dY"),
    ("heteroscedastic", "z_raw_kernel_1", "groups"),
])
def test_other_policy_types(tmp_path, kind, raw_key, extra):
    d = tmp_path / kind
    pol = _fitted(kind)
    pol.save(d)
    np.testing.assert_array_equal(lfdkit.load_policy(d).predict(X).mean, pol.predict(X).mean)
    with np.load(d / "arrays.npz") as z:
        good = dict(z)
    edit_arrays(d, lambda z: z.update({raw_key: z[raw_key][:-1]}))
    load_fails(d, rf"{kind}/arrays\.npz: array '{raw_key}' holds \d raw values, the saved parameters take \d")
    edit_arrays(d, lambda z: z.pop(raw_key))
    load_fails(d, rf"{kind}/arrays\.npz: no array '{raw_key}'")
    if extra is not None:
        np.savez(d / "arrays.npz", **{k: v for k, v in good.items() if k != extra})
        load_fails(d, rf"{kind}/(arrays\.npz: no array '{extra}'|policy\.json: cannot restore .*'dX' and 'dY')")
        np.savez(d / "arrays.npz", **dict(good, **{extra: good[extra][:3]}))
        load_fails(d, rf"{kind}/policy\.json: cannot restore the saved policy: .*'{extra}'")
    np.savez(d / "arrays.npz", **good)
    edit_json(d, lambda m: m.update(outputs=m["outputs"][:1]) if "outputs" in m else m["shapes"].update(output_dim=1))
    load_fails(d, rf"{kind}/(policy\.json: 'outputs' describes 1 outputs|arrays\.npz: array 'Y' .* expected \(20, 1\))")
