"""Adaptation contract checks (:class:`lfdkit.contracts.Adaptation`), reusable by any plugin
package::

    from lfdkit.testing import check_adaptation

    def test_my_operator(tmp_path):
        check_adaptation({"type": "my_shift", "offset": [0.1, 0.0]}, tmp_path)

:func:`check_adaptation` (each failure an ``AssertionError`` saying which) fits a small GP policy
(or takes ``policy``, fitted), applies the operator and checks:

1. ``apply(policy=..., context=...)`` returns a *new* object, not the given policy;
2. the given policy predicts exactly as before (it was not modified);
3. the adapted policy predicts ``mean``/``var`` of shape (n*, m), finite, ``var >= 0``;
4. ``save(dir)`` writes it and ``lfdkit.load_policy(dir)`` reloads it with equal predictions,
   bit for bit (``saves=False`` skips this for an operator whose policies are not meant to be
   saved; the pipeline then says so in the run's output).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.testing._common import as_spec, example_design, spec_label
from lfdkit.testing.policies import check_prediction


def example_policy(m: int = 2) -> Any:
    """A fitted ``gp`` policy (SE kernel, lengthscale 0.3, not optimised) on
    :func:`~lfdkit.testing._common.example_design`: input the phase (1 column), ``m`` outputs."""
    import lfdkit

    X, Y = example_design(m=m)
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3},
                                     "optimize": False})
    return policy.fit(X, Y)


def check_adaptation(spec: Any, directory: str | Path | None = None, policy: Any = None,
                     context: Any = None, saves: bool = True) -> Any:
    """Run the adaptation contract on the operator ``spec`` builds (a spec object, class or
    mapping), applied to ``policy`` (default :func:`example_policy`: one phase input, two
    outputs) with ``context`` (default None: outside a run). Returns the adapted policy."""
    from lfdkit.contracts import Adaptation

    spec = as_spec("adaptation", spec)
    where = spec_label(spec)
    op = spec.build()
    assert isinstance(op, Adaptation), f"{where}: build() returned a {type(op).__name__} without apply()"
    policy = policy if policy is not None else example_policy()
    Xs = np.linspace(-0.1, 1.1, 23)[:, None]
    before = policy.predict(Xs)
    mean0, var0 = np.array(before.mean, copy=True), np.array(before.var, copy=True)
    with tempfile.TemporaryDirectory() as tmp:
        adapted = op.apply(policy=policy, context=context)
        assert adapted is not None and adapted is not policy, \
            f"{where}: apply() must return a new policy, not the one it was given"
        now = policy.predict(Xs)
        assert np.array_equal(now.mean, mean0) and np.array_equal(now.var, var0), \
            f"{where}: apply() modified the policy it was given (its predictions changed)"
        pred = adapted.predict(Xs)
        check_prediction(pred, len(Xs), mean0.shape[1], f"{where} (adapted policy)")
        if saves:
            import lfdkit

            assert callable(getattr(adapted, "save", None)), \
                f"{where}: the adapted policy ({type(adapted).__name__}) has no save()"
            target = Path(directory) if directory is not None else Path(tmp) / "adapted"
            adapted.save(target)
            try:
                loaded = lfdkit.load_policy(target)
            except Exception as exc:  # noqa: BLE001  (the rule broken is "saves and reloads")
                raise AssertionError(f"{where}: the saved adapted policy does not reload with "
                                     f"lfdkit.load_policy: {type(exc).__name__}: {exc}") from exc
            after = loaded.predict(Xs)
            assert np.array_equal(np.asarray(after.mean), np.asarray(pred.mean)) and \
                np.array_equal(np.asarray(after.var), np.asarray(pred.var)), \
                f"{where}: the reloaded adapted policy predicts differently; save/load must be bit for bit"
    return adapted
