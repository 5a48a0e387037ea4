"""lfdkit.policies.base: scale-aware output standardisation of the GP policies (and of the
heteroscedastic one, which shares it) and the checks on query noise variances (issue 12, case 8)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfdkit
from lfdkit import metrics
from lfdkit.errors import DataError
from lfdkit.inputs import InputError
from lfdkit.policies.base import query_noise_var

RNG = np.random.default_rng(0)
X = np.repeat(np.linspace(0.0, 1.0, 12), 3)[:, None]
Y = np.sin(5 * X) + (0.05 + 0.1 * X) * RNG.normal(size=X.shape)
XT = np.linspace(0.02, 0.98, 15)[:, None]
YT = np.sin(5 * XT)
SE = {"type": "se", "lengthscale": 0.3}
SPECS = {
    "gp": {"type": "gp", "kernel": SE, "restarts": 0},
    "heteroscedastic": {"type": "gp", "kernel": SE, "restarts": 0,
                        "uncertainty": {"type": "heteroscedastic", "max_iter": 2}},
}


def scores(kind: str, k: float) -> dict[str, float]:
    """Fit the policy on k * Y; its test metrics, rmse in units of k."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pred = lfdkit.build("policy", SPECS[kind]).fit(X, k * Y).predict(XT)
    assert np.isfinite(pred.mean).all() and (pred.var > 0).all() and np.isfinite(pred.var).all()
    return {"r2": metrics.r2(k * YT, pred.mean), "rmse": metrics.rmse(k * YT, pred.mean) / k,
            "coverage95": metrics.coverage95(k * YT, pred.mean, pred.var),
            "var": float(np.mean(pred.var)) / k**2 if k > 1e-100 else np.nan}


@pytest.fixture(scope="module", params=list(SPECS))
def unit(request) -> tuple[str, dict[str, float]]:
    return request.param, scores(request.param, 1.0)


@pytest.mark.parametrize("k", [1e-140, 1e-16, 2.0**-40, 1e6, 1e150])
def test_metrics_do_not_depend_on_the_units(unit, k):
    """Old: at 1e-16 (std below the absolute 2.2e-15) the outputs were not standardised and the
    policy learnt nothing (r2 ~ 0); at 1e-140 the squares underflowed, the same."""
    kind, ref = unit
    got = scores(kind, k)
    assert ref["r2"] > 0.95
    assert got["r2"] == pytest.approx(ref["r2"], abs=1e-6)
    assert got["rmse"] == pytest.approx(ref["rmse"], rel=1e-5)
    assert got["coverage95"] == ref["coverage95"]
    if np.isfinite(got["var"]):
        assert got["var"] == pytest.approx(ref["var"], rel=1e-5)


@pytest.mark.parametrize("kind", list(SPECS))
@pytest.mark.parametrize("k", [1e-300, 1e-150])
def test_outputs_whose_variances_float64_cannot_hold_are_refused(kind, k):
    """Old: at 1e-300 the fit saw (numerically) zeros and the report said r2 = 1.0, rmse 0,
    coverage 1.0 for data the model never saw."""
    with pytest.raises(DataError, match=r"output 0 \(column 0 of Y\): its standard deviation .* is outside "
                                        r"\[3\.13e-148, 3\.27e\+150\]"):
        lfdkit.build("policy", SPECS[kind]).fit(X, k * Y)


def test_a_constant_output_is_predicted_in_its_own_scale():
    """An output constant up to rounding is scaled by its magnitude: the prediction is the constant
    and its variance follows the units (old: scaled by 1 whatever the units)."""
    out = {}
    for k in (1e-100, 1.0, 1e100):
        Yc = np.c_[Y[:, 0], np.full(X.shape[0], 3.0 * k)]
        pred = lfdkit.build("policy", {"type": "gp", "kernel": SE, "optimize": False}).fit(X, Yc).predict(XT)
        np.testing.assert_allclose(pred.mean[:, 1], 3.0 * k, rtol=1e-12)
        out[k] = pred.var[:, 1] / k**2
    np.testing.assert_allclose(out[1e-100], out[1.0], rtol=1e-10)
    np.testing.assert_allclose(out[1e100], out[1.0], rtol=1e-10)


@pytest.fixture(scope="module")
def fitted():
    return lfdkit.build("policy", {"type": "gp", "kernel": SE, "optimize": False}).fit(X, np.c_[Y, 2 * Y])


@pytest.mark.parametrize("noise_var", [-5, -5.0 * np.ones((4, 1)), np.array([0.1, -1e-9, 0.0, 0.2]),
                                       np.full((4, 2), -1.0)])
def test_negative_query_noise_is_refused(fitted, noise_var):
    """Old: predict(Xs, noise_var=-5 * ones) returned negative variances."""
    with pytest.raises(InputError, match=r"noise_var must be >= 0 \(variances\), got -"):
        fitted.predict(XT[:4], noise_var=noise_var)


@pytest.mark.parametrize("noise_var, match", [(np.nan, "non-finite"), (np.ones((3, 1)), r"has shape \(3, 1\)"),
                                              (np.ones((4, 3)), r"has shape \(4, 3\)")])
def test_bad_query_noise(fitted, noise_var, match):
    with pytest.raises(InputError, match=match):
        fitted.predict(XT[:4], noise_var=noise_var)


def test_query_noise_is_added_to_the_variance(fitted):
    base = fitted.predict(XT[:4])
    for nv in (0.5, 0.5 * np.ones(4), 0.5 * np.ones((4, 1)), 0.5 * np.ones((4, 2))):
        pred = fitted.predict(XT[:4], noise_var=nv)
        np.testing.assert_allclose(pred.var, base.var + 0.5)
        assert (pred.var >= 0).all()
    np.testing.assert_array_equal(query_noise_var(2.0, 3, 2), np.full((3, 2), 2.0))


TASK = """\
name: scaled
demonstrations: {type: files, paths: ["demos/*.npz"]}
outputs: [y]
policy: {type: gp, kernel: {type: se, lengthscale: 0.3}, restarts: 0}
report: {plots: false}
"""


def _run_scaled(tmp_path, k: float, capsys) -> tuple[int, dict | None, str]:
    import json

    from lfdkit import cli
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    base = tmp_path / f"k{k:g}"
    (base / "demos").mkdir(parents=True)
    rng = np.random.default_rng(1)
    for i in range(3):
        t = np.linspace(0.0, 2.0, 15)
        write_npz(Demonstration(f"d{i}", t, {"y": k * (np.sin(3 * t) + 0.05 * rng.normal(size=15))}),
                  base / "demos" / f"d{i}.npz")
    (base / "task.yaml").write_text(TASK)
    capsys.readouterr()
    code = cli.main(["run", str(base / "task.yaml"), "--out", str(base / "out")])
    report = base / "out" / "report.json"
    return code, json.loads(report.read_text())["metrics"] if report.exists() else None, capsys.readouterr().err


def test_a_run_on_scaled_demonstrations_reports_what_the_model_saw(tmp_path, capsys):
    """Issue 12: demonstrations scaled by 1e-300 reported r2 = 1.0, rmse 0, coverage 1.0; at
    1e-16 r2 ~ 0. Now 1e-16 scores as unit scale, and 1e-300 is one line, exit 2, no report."""
    _, unit, _ = _run_scaled(tmp_path, 1.0, capsys)
    _, small, _ = _run_scaled(tmp_path, 1e-16, capsys)
    assert unit["r2"] > 0.9
    assert small["r2"] == pytest.approx(unit["r2"], abs=1e-6)
    assert small["rmse"] == pytest.approx(1e-16 * unit["rmse"], rel=1e-5)
    assert small["coverage95"] == unit["coverage95"]
    code, tiny, err = _run_scaled(tmp_path, 1e-300, capsys)
    assert code == 2 and tiny is None and "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("lfdkit: error: ") and "output 0" in last and "rescale the output" in last
