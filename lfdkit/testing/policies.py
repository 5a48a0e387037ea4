"""Policy and uncertainty contract checks (:class:`lfdkit.contracts.Policy`,
:class:`lfdkit.contracts.Uncertainty`), reusable by any plugin package::

    from lfdkit.testing import check_policy, check_uncertainty

    def test_my_policy(tmp_path):
        check_policy({"type": "my_policy", "kernel": {"type": "se"}}, tmp_path)

    def test_my_noise_model(tmp_path):
        check_uncertainty({"type": "my_noise"}, tmp_path)

:func:`check_policy` (each failure an ``AssertionError`` saying which):

1. the built object satisfies :class:`~lfdkit.contracts.Policy` (fit, predict, save, input_dim,
   output_dim, input_schema, takes_groups, takes_derivatives, predicts_variance) and ``fit``
   returns the policy;
2. ``predict(Xs)`` gives ``mean``/``var`` of shape (n*, m), finite, ``var >= 0``, the same numbers
   twice; with ``full_cov=True`` a ``cov`` of shape (m, n*, n*) whose diagonal is ``var``;
3. query inputs of the wrong width are a :class:`~lfdkit.errors.DataError`;
4. ``save(dir)`` then ``load(dir)`` (the class's ``load``, else ``lfdkit.load_policy``) gives a
   policy whose mean and variance are equal *bit for bit*, at the training inputs and elsewhere.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.testing._common import as_spec, assert_protocol, example_design, spec_label


def _reload(policy: Any, directory: Path) -> Any:
    load = getattr(type(policy), "load", None)
    if callable(load):
        return load(directory)
    import lfdkit

    return lfdkit.load_policy(directory)


def check_prediction(pred: Any, n: int, m: int, where: str) -> None:
    """``pred`` has ``mean`` and ``var`` of shape (n, m), finite, ``var >= 0``."""
    mean, var = np.asarray(pred.mean), np.asarray(pred.var)
    assert mean.shape == (n, m), f"{where}: predict().mean has shape {mean.shape}, expected {(n, m)}"
    assert var.shape == (n, m), f"{where}: predict().var has shape {var.shape}, expected {(n, m)}"
    assert np.all(np.isfinite(mean)), f"{where}: predict().mean has non-finite values"
    assert np.all(np.isfinite(var)), f"{where}: predict().var has non-finite values"
    assert np.all(var >= 0), f"{where}: predict().var is negative (min {float(var.min()):.3g})"


def check_fitted_policy(policy: Any, X: np.ndarray, Y: np.ndarray, directory: str | Path,
                        where: str = "policy") -> Any:
    """Checks 2-4 on a fitted ``policy`` (fitted to ``X (N, d)``, ``Y (N, m)``); returns the
    reloaded policy."""
    from lfdkit.errors import DataError

    n_grid = 17
    lo, hi = X.min(axis=0), X.max(axis=0)
    grid = lo + (hi - lo) * np.linspace(-0.1, 1.1, n_grid)[:, None]
    Xs = np.concatenate([X[: min(len(X), 7)], grid])
    m = Y.shape[1]
    first = policy.predict(Xs)
    check_prediction(first, len(Xs), m, where)
    again = policy.predict(Xs)
    assert np.array_equal(first.mean, again.mean) and np.array_equal(first.var, again.var), \
        f"{where}: predict is not deterministic (the same inputs gave other numbers)"
    full = policy.predict(Xs, full_cov=True)
    cov = getattr(full, "cov", None)
    if cov is not None:
        cov = np.asarray(cov)
        assert cov.shape == (m, len(Xs), len(Xs)), \
            f"{where}: predict(full_cov=True).cov has shape {cov.shape}, expected {(m, len(Xs), len(Xs))}"
        diag = np.stack([np.diag(c) for c in cov], axis=1)
        np.testing.assert_allclose(diag, np.asarray(full.var), rtol=1e-6, atol=1e-10,
                                   err_msg=f"{where}: the diagonal of cov is not var")
    bad = np.zeros((3, X.shape[1] + 1))
    try:
        policy.predict(bad)
    except DataError:
        pass
    except Exception as exc:  # noqa: BLE001  (any other exception breaks the contract)
        raise AssertionError(f"{where}: predict on inputs of the wrong width raised {type(exc).__name__}: "
                             f"{exc}; expected a DataError (lfdkit.inputs.InputError)") from exc
    else:
        raise AssertionError(f"{where}: predict on inputs of width {X.shape[1] + 1} (fitted on "
                             f"{X.shape[1]}) raised nothing; expected a DataError")
    directory = Path(directory)
    policy.save(directory)
    assert (directory / "policy.json").is_file() and (directory / "arrays.npz").is_file(), \
        f"{where}: save() did not write policy.json and arrays.npz into {directory}"
    try:
        loaded = _reload(policy, directory)
    except Exception as exc:  # noqa: BLE001  (the rule broken is "saves and reloads")
        raise AssertionError(f"{where}: the saved policy does not reload: {type(exc).__name__}: {exc}") from exc
    after = loaded.predict(Xs)
    assert np.array_equal(np.asarray(after.mean), np.asarray(first.mean)), \
        f"{where}: the reloaded policy's mean differs (max |diff| " \
        f"{float(np.max(np.abs(np.asarray(after.mean) - first.mean))):.3g}); save/load must be bit for bit"
    assert np.array_equal(np.asarray(after.var), np.asarray(first.var)), \
        f"{where}: the reloaded policy's variance differs (max |diff| " \
        f"{float(np.max(np.abs(np.asarray(after.var) - first.var))):.3g}); save/load must be bit for bit"
    return loaded


def check_policy(spec: Any, directory: str | Path | None = None, X: np.ndarray | None = None,
                 Y: np.ndarray | None = None, groups: np.ndarray | None = None) -> Any:
    """Run the policy contract on the policy ``spec`` builds (a spec object, class or mapping).

    ``X (N, d)``, ``Y (N, m)``: the data to fit (default: 3 demonstrations of 15 phases in [0, 1],
    2 outputs); ``groups=`` (N,) the demonstration of each row, passed to a policy that declares
    ``takes_groups`` (default: the 3 blocks of the default data); ``directory``: where to save
    (default: a temporary folder). Returns the fitted policy."""
    from lfdkit.contracts import Policy

    spec = as_spec("policy", spec)
    where = spec_label(spec)
    if X is None or Y is None:
        X, Y = example_design()
    X, Y = np.asarray(X, dtype=np.float64), np.asarray(Y, dtype=np.float64)
    policy = spec.build()
    assert_protocol(policy, Policy, f"{where}: build()")
    _fit(policy, X, Y, where, groups)
    if directory is None:
        with tempfile.TemporaryDirectory() as tmp:
            check_fitted_policy(policy, X, Y, Path(tmp) / "policy", where)
    else:
        check_fitted_policy(policy, X, Y, directory, where)
    return policy


def check_uncertainty(spec: Any, directory: str | Path | None = None,
                      policy: dict[str, Any] | None = None) -> Any:
    """Run the uncertainty contract on the noise model ``spec`` builds: ``to_spec()`` validates
    back to the same spec; ``make_policy`` of an unfitted GP policy (``policy``: its mapping,
    default an SE kernel, 50 iterations) returns a policy that passes the checks of
    :func:`check_policy` (fit, ``var >= 0``, save/load bit for bit). Returns the fitted policy."""
    import lfdkit
    from lfdkit.contracts import Policy, Uncertainty

    spec = as_spec("uncertainty", spec)
    where = spec_label(spec)
    model = spec.build()
    assert isinstance(model, Uncertainty), \
        f"{where}: build() returned a {type(model).__name__}, which lacks make_policy or to_spec"
    again = type(spec).model_validate(model.to_spec())
    assert again.to_mapping() == spec.to_mapping(), \
        f"{where}: to_spec() {model.to_spec()} does not validate back to the spec {spec.to_mapping()}"
    base = lfdkit.build("policy", dict(policy or {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3},
                                                  "maxiter": 50, "restarts": 0}))
    made = model.make_policy(base)
    assert_protocol(made, Policy, f"{where}: make_policy()")
    X, Y = example_design()
    _fit(made, X, Y, where)
    if directory is None:
        with tempfile.TemporaryDirectory() as tmp:
            check_fitted_policy(made, X, Y, Path(tmp) / "policy", where)
    else:
        check_fitted_policy(made, X, Y, directory, where)
    return made


def _fit(policy: Any, X: np.ndarray, Y: np.ndarray, where: str, groups: np.ndarray | None = None) -> None:
    """``policy.fit(X, Y)`` (with ``groups``, each row's demonstration, when it declares
    ``takes_groups``), checked to return the policy and set its dimensions."""
    extra: dict[str, Any] = {}
    if getattr(policy, "takes_groups", False):
        extra["groups"] = groups if groups is not None else _example_groups(len(X))
    fitted = policy.fit(X, Y, **extra)
    assert fitted is policy, f"{where}: fit() must return the policy itself"
    assert policy.input_dim == X.shape[1] and policy.output_dim == Y.shape[1], \
        f"{where}: after fit input_dim/output_dim are {policy.input_dim}/{policy.output_dim}, " \
        f"expected {X.shape[1]}/{Y.shape[1]}"


def _example_groups(n: int, n_demos: int = 3) -> np.ndarray:
    """The demonstration index of each row of :func:`example_design` (n rows, ``n_demos`` blocks)."""
    return (np.arange(n) * n_demos) // max(n, 1)
