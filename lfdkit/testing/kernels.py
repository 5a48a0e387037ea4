"""Kernel contract checks, reusable by any plugin package.

Every kernel registered with lfdkit must pass :func:`check_kernel`::

    from lfdkit.testing import check_kernel, check_registered_kernel

    def test_my_kernel():
        check_kernel(CosineSpec(period=2.0))              # a spec object (or spec class, or mapping)
        check_registered_kernel("cosine")                 # builds {"type": "cosine"} (or the
                                                          # spec class's ``contract_example``)
        check_kernel(k, spec_roundtrip=False)             # a runtime Kernel made in Python

The checks (each raises ``AssertionError`` with a message saying which):

1. ``K(X, X)`` has shape (n, n), is finite and symmetric;
2. it is positive semi-definite on random inputs (smallest eigenvalue >= -tol * largest);
3. ``diag(X)`` equals the diagonal of ``K(X, X)``, and ``K(X2, X1) = K(X1, X2)^T``;
4. autograd gradients of a random projection of ``K(X1, X2)`` with respect to every free
   raw hyperparameter match central finite differences;
5. the spec round trip: ``to_spec()`` is JSON-serialisable, its ``type`` is the spec's ``type``,
   and rebuilding from it (through the spec class when a spec was given, else
   ``lfdkit.build("kernel", spec)``) gives the same matrix and the same spec.

A spec (object, class or mapping) is built first; its class then serves the round trip, so a
plugin's kernel passes before its package is installed.

Inputs come from ``kernel.example_inputs(n, rng)`` (override it for poses, integers or
categories). A kernel whose spec needs children (sum, product, ...) gives its spec class a
``contract_example: ClassVar[dict]`` mapping used by :func:`check_registered_kernel`.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import torch

from lfdkit.gp.kernels.base import Kernel


def _perturbed(kernel: Kernel, rng: np.random.Generator) -> Kernel:
    """A copy with hyperparameters moved away from round defaults (exercises every parameter)."""
    k = kernel.copy()
    for _, p in k.named_parameters():
        lo, hi = p.bounds
        v = np.clip(p.numpy() * np.exp(rng.uniform(-0.3, 0.3, size=p.shape)), lo * 1.01, hi / 1.01)
        p.set_value(v)
    return k


def check_symmetric_psd(kernel: Kernel, X: np.ndarray, tol: float = 1e-8) -> None:
    K = kernel(X)
    n = X.shape[0]
    assert K.shape == (n, n), f"K(X) has shape {K.shape}, expected {(n, n)}"
    assert np.all(np.isfinite(K)), "K(X) has non-finite entries"
    assert np.allclose(K, K.T, rtol=1e-12, atol=1e-12), "K(X) is not symmetric"
    ev = np.linalg.eigvalsh(0.5 * (K + K.T))
    scale = max(float(np.abs(ev).max()), 1e-300)
    assert ev.min() >= -tol * scale, f"K(X) is not PSD: smallest eigenvalue {ev.min():.3g} (largest {ev.max():.3g})"


def check_diag(kernel: Kernel, X1: np.ndarray, X2: np.ndarray) -> None:
    d = kernel.diag(X1)
    assert d.shape == (X1.shape[0],), f"diag has shape {d.shape}"
    np.testing.assert_allclose(d, np.diag(kernel(X1)), rtol=1e-12, atol=1e-14, err_msg="diag(X) != diagonal of K(X)")
    np.testing.assert_allclose(kernel(X2, X1), kernel(X1, X2).T, rtol=1e-12, atol=1e-14, err_msg="K(X2, X1) != K(X1, X2)^T")


def check_gradients(kernel: Kernel, X1: np.ndarray, X2: np.ndarray, rng: np.random.Generator,
                    eps: float = 1e-6, rtol: float = 1e-5, atol: float = 1e-7) -> None:
    params = kernel.parameters()
    if not params:
        return
    W12 = torch.as_tensor(rng.standard_normal((X1.shape[0], X2.shape[0])), dtype=torch.float64)
    W11 = torch.as_tensor(rng.standard_normal((X1.shape[0], X1.shape[0])), dtype=torch.float64)

    def f() -> torch.Tensor:  # a random projection of K(X1, X2) and K(X1, X1)
        return (kernel.K(X1, X2) * W12).sum() + (kernel.K(X1) * W11).sum()

    val = f()
    grads = torch.autograd.grad(val, [p.raw for p in params], allow_unused=True)
    theta = kernel.get_unconstrained()
    g = np.concatenate([np.zeros(p.size) if gr is None else gr.numpy().reshape(-1) for p, gr in zip(params, grads)])
    fd = np.empty_like(theta)
    for i in range(theta.size):
        t = theta.copy()
        t[i] += eps
        kernel.set_unconstrained(t)
        with torch.no_grad():
            up = float(f())
        t[i] -= 2 * eps
        kernel.set_unconstrained(t)
        with torch.no_grad():
            down = float(f())
        fd[i] = (up - down) / (2 * eps)
    kernel.set_unconstrained(theta)
    scale = max(1.0, float(np.abs(fd).max()))
    np.testing.assert_allclose(g, fd, rtol=rtol, atol=atol * scale, err_msg="autograd gradient != finite differences")


def check_spec_roundtrip(kernel: Kernel, X: np.ndarray, spec_class: type | None = None) -> None:
    import lfdkit

    spec = kernel.to_spec()
    again = json.loads(json.dumps(spec))
    if spec_class is not None:
        want = spec_class.type_name()
        assert spec.get("type") == want, f"to_spec() has type {spec.get('type')!r}, the spec's type is {want!r}"
        built = spec_class.model_validate(again).build()
    else:
        assert isinstance(spec.get("type"), str) and spec["type"], f"to_spec() has no type: {spec}"
        built = lfdkit.build("kernel", again)
    assert built.to_spec() == spec, f"spec round trip changed the spec: {spec} -> {built.to_spec()}"
    np.testing.assert_allclose(built(X), kernel(X), rtol=1e-12, atol=1e-14, err_msg="rebuilt kernel differs")


def check_kernel(kernel: Any, n: int = 12, seed: int = 0, spec_roundtrip: bool = True) -> Kernel:
    """Run every contract check on ``kernel`` (a runtime :class:`Kernel`, or a kernel spec object,
    spec class or mapping, which is built first), and on a copy with perturbed
    hyperparameters. Returns the kernel checked."""
    spec_class: type | None = None
    if not isinstance(kernel, Kernel):
        from lfdkit.testing._common import as_spec

        spec = as_spec("kernel", kernel)
        spec_class = type(spec)
        kernel = spec.build()
        assert isinstance(kernel, Kernel), \
            f"kernel {spec.type!r}: build() returned a {type(kernel).__name__}, not a lfdkit.plugin.Kernel"
    rng = np.random.default_rng(seed)
    for k in (kernel, _perturbed(kernel, rng)):
        X1 = k.example_inputs(n, rng)
        X2 = k.example_inputs(n + 3, rng)
        check_symmetric_psd(k, X1)
        check_symmetric_psd(k, np.concatenate([X1, X1[:3]]))  # with replicated rows
        check_diag(k, X1, X2)
        check_gradients(k, X1, X2, rng)
        if spec_roundtrip:
            check_spec_roundtrip(k, X1, spec_class)
    return kernel


def check_registered_kernel(name: str, mapping: dict[str, Any] | None = None, **kwargs: Any) -> None:
    """Build the registered kernel ``name`` (from ``mapping``, the spec class's
    ``contract_example``, or ``{"type": name}``) and run :func:`check_kernel` on it."""
    from lfdkit.registry import get_registry

    if mapping is None:
        spec_cls = get_registry().get("kernel", name).spec_class
        mapping = dict(getattr(spec_cls, "contract_example", None) or {"type": name})
    check_kernel(mapping, **kwargs)
