"""The one reading of thesis eq. (6.113) (lfdkit.data.eq6113), shared by tests and benchmarks."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lfdkit.data.eq6113 import eq6113_mean, eq6113_noise_sd, eq6113_noise_var, eq6113_sample

ROOT = Path(__file__).resolve().parents[2]


def test_the_documented_reading_at_known_points():
    # x = 0: 5 sin(-pi/4) e^0 / (1 + e^0) = -5 / (2 sqrt 2); variance 0.5 / (1 + e^2.5)
    assert eq6113_mean(0.0) == pytest.approx(-5.0 / (2.0 * np.sqrt(2.0)), rel=1e-14)
    assert eq6113_noise_var(0.0) == pytest.approx(0.5 / (1.0 + np.exp(2.5)), rel=1e-14)
    # x = 5: sin(2 pi - pi/4) = -1/sqrt 2; variance 0.5 / 2
    assert eq6113_mean(5.0) == pytest.approx(-5.0 / np.sqrt(2.0) * np.exp(-1.5) / (1.0 + np.exp(-2.5)), rel=1e-13)
    assert eq6113_noise_var(5.0) == pytest.approx(0.25, rel=1e-14)
    # zero of the sine at x = 2.5 / 4 (0.4 pi x = pi / 4)
    assert eq6113_mean(0.625) == pytest.approx(0.0, abs=1e-14)
    x = np.linspace(0.0, 10.0, 11)
    np.testing.assert_allclose(eq6113_noise_sd(x) ** 2, eq6113_noise_var(x), rtol=1e-14)
    assert np.all(np.diff(eq6113_noise_var(x)) > 0)  # the noise grows with x


def test_samples_have_the_stated_mean_and_variance():
    rng = np.random.default_rng(0)
    x = np.full(200_000, 7.0)
    y = eq6113_sample(x, rng)
    assert y.shape == x.shape
    assert y.mean() == pytest.approx(float(eq6113_mean(7.0)), abs=5e-3)
    assert y.var() == pytest.approx(float(eq6113_noise_var(7.0)), rel=1e-2)


def test_the_replication_benchmark_uses_the_same_reading():
    spec = importlib.util.spec_from_file_location("replication_benchmark", ROOT / "benchmarks" / "replication.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    data = mod.data_eq6113(seed=0)
    x = data["X"][:, 0]
    assert x.size == 1969 and np.unique(x).size == 40
    np.testing.assert_allclose(data["noise_var"], eq6113_noise_var(x), rtol=1e-14)
    np.testing.assert_allclose(data["noise_var_s"], eq6113_noise_var(data["Xs"][:, 0]), rtol=1e-14)
    # the outputs scatter around the reading's mean with its variance (standardised residuals)
    z = (data["y"] - eq6113_mean(x)) / eq6113_noise_sd(x)
    assert abs(z.mean()) < 0.1 and z.std() == pytest.approx(1.0, abs=0.05)


def test_the_heteroscedastic_tests_use_the_same_reading():
    spec = importlib.util.spec_from_file_location(
        "het_tests", ROOT / "tests" / "uncertainty" / "test_heteroscedastic.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    X, Y = mod.data_6113(seed=1, n=10, reps=3)
    np.testing.assert_allclose(mod.true_sd(X[:, 0]), eq6113_noise_sd(X[:, 0]), rtol=1e-14)
    np.testing.assert_allclose(Y[:, 0], eq6113_sample(X[:, 0], np.random.default_rng(1)), rtol=1e-14)
