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


# ------------------------------------------------ issue 12: hostile arrays.npz (case 6)
def _forged_arrays(d: Path, key: str, shape: tuple[int, ...], source: Path) -> None:
    """Write ``d/arrays.npz``: the arrays of ``source/arrays.npz``, with array ``key`` replaced by
    a header declaring ``shape`` over 16 bytes of data."""
    import io
    import zipfile

    import numpy.lib.format as npy_format

    with np.load(source / "arrays.npz") as z:
        arrays = dict(z)
    with zipfile.ZipFile(d / "arrays.npz", "w") as out:
        for k, v in arrays.items():
            buf = io.BytesIO()
            if k == key:
                npy_format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
                buf.write(b"\0" * 16)
            else:
                np.save(buf, v)
            out.writestr(f"{k}.npy", buf.getvalue())


@pytest.mark.parametrize("key", ["X", "raw_kernel_0"])
def test_an_array_header_claiming_8_tib_is_refused_before_allocating(saved, copy, key):
    """Was: a MemoryError traceback (numpy allocates the declared shape before reading)."""
    _forged_arrays(copy, key, (2**40,), saved)
    err = load_fails(copy, rf"p/arrays\.npz: array '{key}': declares shape \(1099511627776,\) of float64 "
                           r"\(8\.0 TiB\), more than the limit")
    assert "\n" not in str(err)
    _forged_arrays(copy, key, (1000, 1000), saved)  # under the limit, but the file holds 16 bytes
    load_fails(copy, rf"p/arrays\.npz: array '{key}': .* but the file holds 16 bytes of data for it")


@pytest.mark.parametrize("how, match", [
    ("forged", "arrays.npz: array 'Y': declares shape"),
    ("y_std", "arrays.npz: array 'y_std' (output standardisation) must lie in"),
    ("Y_nan", "arrays.npz: array 'Y' (training outputs) has no value for output 0"),
])
def test_product_with_a_forged_saved_policy_is_one_line(saved, tmp_path, capsys, how, match):
    """Through ``adapt: product with_policies`` (lfdkit.load_policy), the run stops with one line
    (was: a MemoryError traceback, or a clean-looking report from NaN / inf predictions)."""
    from lfdkit import cli
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    (tmp_path / "demos").mkdir()
    for k in range(3):
        t = np.linspace(0.0, 2.0, 12)
        write_npz(Demonstration(f"d{k}", t, {"y": np.sin(t + k)}), tmp_path / "demos" / f"d{k}.npz")
    bad = tmp_path / "bad"
    shutil.copytree(saved, bad)
    if how == "forged":
        _forged_arrays(bad, "Y", (2**40, 2), saved)
    elif how == "y_std":
        edit_arrays(bad, lambda z: z.update(y_std=np.array([1e300, 1.0])))
    else:
        edit_arrays(bad, lambda z: z.update(Y=np.full_like(z["Y"], np.nan)))
    task = tmp_path / "task.yaml"
    task.write_text("name: product\ndemonstrations: {type: files, paths: [\"demos/*.npz\"]}\noutputs: [y]\n"
                    "policy: {type: gp, kernel: {type: se, lengthscale: 0.3}, optimize: false}\n"
                    "adapt: [{type: product, with_policies: [bad]}]\n"
                    "evaluate: {protocol: none}\nreport: {plots: false}\n")
    assert cli.main(["run", str(task), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and "MemoryError" not in err
    assert last.startswith("lfdkit: error: ") and f"{bad}/{match}" in last


# --------------------------------- issue 12: loaded policies are checked like data (case 8)
@pytest.mark.parametrize("change, match", [
    (lambda z: z.update(Y=np.full_like(z["Y"], np.nan)), r"array 'Y' \(training outputs\) has no value for output 0 \(all NaN\)"),
    (lambda z: z["Y"].__setitem__((3, 1), np.nan), r"array 'Y' \(training outputs\) has NaN values, which a 'gp' policy never fits on"),
    (lambda z: z.update(y_std=np.array([1.0, 1e300])), r"array 'y_std' \(output standardisation\) must lie in \[3\.13e-148, 3\.27e\+150\]"),
    (lambda z: z.update(y_std=np.array([1e-300, 1.0])), r"array 'y_std' \(output standardisation\) must lie in"),
    (lambda z: z.update(y_mean=np.array([0.0, -1e300])), r"array 'y_mean' \(output standardisation\) must lie in \[-3\.27e\+150"),
    (lambda z: z.update(Y=z["Y"] * 1e-300), r"array 'Y' \(training outputs\): output 0 \(column 0 of Y\): its standard deviation"),
    # each in range (Y's spread 2e150 is not rounding against 1e164), but (Y - y_mean) / y_std is inf
    (lambda z: z.update(y_std=np.array([1e-147, 1.0]), Y=z["Y"] * 3e150 + 1e164), r"the standardised training outputs .* overflow"),
    (lambda z: z.update(noise_var=-np.ones_like(z["Y"])), r"array 'noise_var' .* must be finite and >= 0"),
])
def test_tampered_numbers_are_refused(copy, change, match):
    """Was: Y all NaN or y_std = 1e300 loaded and predicted NaN means or infinite variances."""
    edit_arrays(copy, change)
    load_fails(copy, r"p/arrays\.npz: " + match)


@pytest.mark.parametrize("change, match", [
    (lambda z: z.update(Y=np.full_like(z["Y"], np.nan)), r"array 'Y' \(training outputs\) has no value for output 0"),
    (lambda z: z.update(y_std=np.array([1e300, 1.0])), r"array 'y_std' \(output standardisation\) must lie in"),
])
def test_tampered_heteroscedastic_policies_are_refused(tmp_path, change, match):
    d = tmp_path / "heteroscedastic"
    _fitted("heteroscedastic").save(d)
    edit_arrays(d, change)
    load_fails(d, r"heteroscedastic/arrays\.npz: " + match)


def test_a_missing_output_still_loads_where_fit_takes_it(tmp_path):
    """LMC takes NaN as a missing output: a saved Y with NaN (but a value per output) loads."""
    Yn = Y.copy()
    Yn[::3, 1] = np.nan
    pol = lfdkit.build("policy", {"type": "lmc", "kernels": [SE], "rank": 1, "optimize": False}).fit(X, Yn)
    pol.save(tmp_path / "lmc")
    pred = lfdkit.load_policy(tmp_path / "lmc").predict(X)
    assert np.isfinite(pred.mean).all() and (pred.var >= 0).all()


# ------------------------------ found by tests/fuzz/test_fuzz_policies.py (issue 12)
def test_a_spec_error_in_policy_json_is_one_line(copy):
    """Was: the SpecError's problems, one per line (the second without the file)."""
    edit_json(copy, lambda m: m["policy"].update(kernel={"type": "se", "lengthscale": "x", "variance": "y",
                                                         "bad\nkey": 1}))
    err = load_fails(copy, r"p/policy\.json: policy: kernel.*; ")
    assert "\n" not in str(err) and "bad\\nkey" in str(err)


def test_a_value_the_component_refuses_is_a_data_error(copy):
    """Was: a ValueError traceback (a lengthscale outside its bounds, checked by the kernel)."""
    edit_json(copy, lambda m: m["policy"]["kernel"].update(lengthscale=100001.0))
    load_fails(copy, r"p/policy\.json: policy: .*lengthscale.*outside its bounds")


def test_an_unknown_zip_version_is_a_data_error(copy):
    """Was: NotImplementedError ("zip file version ...") from zipfile."""
    data = bytearray((copy / "arrays.npz").read_bytes())
    i = data.rfind(b"PK\x01\x02")  # the last central directory entry: its "version needed" field
    data[i + 6] = 235
    (copy / "arrays.npz").write_bytes(bytes(data))
    load_fails(copy, r"p/arrays\.npz: cannot read the saved arrays.*zip file version")


@pytest.mark.parametrize("key", ["a_u", "nu_u"])
def test_heteroscedastic_counts_must_match_the_unique_inputs(tmp_path, key):
    """Was: a 0-d 'a_u' loaded and predict raised IndexError."""
    d = tmp_path / "heteroscedastic"
    _fitted("heteroscedastic").save(d)
    edit_arrays(d, lambda z: z.update({key: np.array(2.0)}))
    load_fails(d, rf"heteroscedastic/arrays\.npz: array '{key}' must hold 10 counts >= 1")
    edit_arrays(d, lambda z: z.update({key: np.zeros(10)}))
    load_fails(d, rf"array '{key}' must hold 10 counts >= 1")


def test_arrays_that_are_not_a_regular_file(copy):
    (copy / "arrays.npz").unlink()
    (copy / "arrays.npz").symlink_to("/dev/zero")
    load_fails(copy, r"p/arrays\.npz: cannot read the saved arrays: not a regular file")


@pytest.mark.parametrize("name", ["policy.json", "inputs.json"])
def test_json_files_that_are_fifos_or_too_deep_are_refused(copy, name):
    import os

    target = copy / name
    target.unlink(missing_ok=True)  # the fixture's policy has no inputs.json
    os.mkfifo(target)  # reading it would block for ever
    load_fails(copy, "regular file|not a file|FIFO|fifo")
    target.unlink()
    target.write_text("[" * 5000 + "]" * 5000)
    load_fails(copy, "deep|nest")
