"""The abstract covariance function of lfdkit, in torch float64.

How to write a kernel (built-in or in a plugin package)
--------------------------------------------------------
Subclass :class:`Kernel` (plugins import it from :mod:`lfdkit.plugin`), declare its positive
hyperparameters with :meth:`Kernel.add_hyperparameter` in ``__init__``, read them in
:meth:`Kernel.forward` as ``self.<name>.value`` (a float64 torch tensor, shape () or (d,)) and
implement :meth:`Kernel.forward_diag` too (the contract tests compare it with ``forward``)::

    class Cosine(Kernel):
        def __init__(self, period=1.0, variance=1.0, active_dims=None, **hp):
            super().__init__(active_dims=active_dims, **hp)
            self.add_hyperparameter("period", period)
            self.add_hyperparameter("variance", variance)

        def forward(self, X1, X2):              # (n1, d), (n2, d) -> (n1, n2)
            d = X1[:, None, 0] - X2[None, :, 0]
            return self.variance.value * torch.cos(2 * torch.pi * d / self.period.value)

        def forward_diag(self, X):              # (n, d) -> (n,)
            return self.variance.value.expand(X.shape[0])

The type name has one source, the spec's ``type``: a kernel built by a kernel spec
(:class:`lfdkit.spec.kernel.KernelSpecBase` and its subclass ``KernelSpec``) is stamped with
it, and :meth:`Kernel.to_spec` writes it. The class attribute ``type_name`` is only the
fallback of kernels made directly in Python (the built-ins set it so that ``SE()`` can be
saved); a kernel with neither has no task-file form, and ``to_spec`` says so.

Rules:

- ``forward``/``forward_diag`` receive float64 tensors whose columns are already restricted
  to ``active_dims``; they must be differentiable by autograd with respect to the
  hyperparameter tensors (use ``param.value``; never ``.item()`` or numpy inside).
- Every hyperparameter is a :class:`lfdkit.gp.params.Parameter` (positive, stored raw behind a
  transform, with bounds, ``fixed`` and an optional prior; an initial value outside its bounds
  is a ``ValueError``). Kernels made of other kernels return them from :meth:`Kernel.children`;
  their parameters are then found recursively. A combination of kernels over the same inputs
  subclasses :class:`Composite` (sum, product, ANOVA), which draws contract-test inputs per child.
- :meth:`Kernel.to_spec` returns the task-file mapping with the current hyperparameter values;
  ``lfdkit.build("kernel", k.to_spec())`` must give an equal kernel (this is how kernels are
  saved). The default implementation emits ``type``, every parameter by name,
  :meth:`Kernel.spec_extra` (non-hyperparameter settings such as Matérn's ``nu``),
  ``active_dims``, and ``fixed`` / ``bounds`` / ``priors`` when they differ from the defaults
  (priors only when they have ``to_spec``, as those of :mod:`lfdkit.gp.priors`).
- Kernels over non-real inputs (poses, integers, categories encoded as numbers) override
  :meth:`Kernel.example_inputs` so that contract tests draw valid inputs, in the columns of
  ``active_dims`` wherever they start (:meth:`Kernel._inputs_on_active_dims`).
- A kernel that depends on the sample index rather than the input value (like White) sets
  ``index_dependent = True``; exact inference then does not use the replicated path.
- ``input_type`` declares what the columns a kernel sees must hold (default ``"real"``; see
  :attr:`Kernel.input_type`): ``lfdkit validate`` compares it with the types of the task inputs
  behind those columns, so that e.g. a categorical kernel on the real phase is refused.
- :func:`lfdkit.testing.check_kernel` runs the contract every kernel must satisfy (on the kernel
  or on its spec); ``docs/plugins.md`` walks through a complete plugin kernel.

Common constructor keywords (``**hp`` above): ``fixed`` (names of parameters never optimised),
``bounds`` (name -> (lower, upper) on the positive value), ``priors`` (name -> prior) and
``transform`` (``"exp"`` or ``"softplus"``).
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Iterable, Iterator, Mapping, Sequence

import numpy as np
import torch

from lfdkit.gp.params import DEFAULT_BOUNDS, DTYPE, Parameter, Prior

ArrayLike = Any


def as_tensor(X: ArrayLike) -> torch.Tensor:
    """``X`` as a 2-D float64 tensor (a 1-D input is one column)."""
    t = torch.as_tensor(X, dtype=DTYPE) if not isinstance(X, torch.Tensor) else X.to(DTYPE)
    if t.ndim == 1:
        t = t[:, None]
    if t.ndim != 2:
        raise ValueError(f"kernel inputs must have shape (n, d), got {tuple(t.shape)}")
    return t


class Kernel(ABC):
    """A covariance function k(x, x') on rows of (n, d) float64 inputs.

    Args:
        active_dims: the input columns this kernel sees (``None``: all columns).
        fixed: names of hyperparameters that are never optimised.
        bounds: name -> (lower, upper) bounds on the positive value (default (1e-5, 1e5)).
        priors: name -> prior with ``log_prob(value)``.
        transform: positivity transform of every hyperparameter, ``"exp"`` or ``"softplus"``.
    """

    #: Registered type name (``type:`` in the task file). A kernel built by its spec carries the
    #: spec's ``type`` here (:meth:`_set_type_name`); the class attribute is only the fallback of
    #: kernels made directly in Python. Plugin kernels need not set it.
    type_name: ClassVar[str] = ""
    #: True when k depends on the sample index, not only on the inputs (White). Such a
    #: kernel breaks the replication identity, so exact inference then uses the full path.
    index_dependent: ClassVar[bool] = False
    #: What the input columns this kernel sees must hold, checked against the task's input types
    #: by ``lfdkit validate``: ``"real"`` (real or integer inputs; the default), ``"integer"``,
    #: ``"categorical"`` (category codes), ``"se3"`` (pose columns), ``"any"`` (k does not depend
    #: on the input values, e.g. Constant), or ``None``: a combination whose :meth:`children`
    #: are checked instead (each on the columns it selects).
    input_type: ClassVar[str | None] = "real"
    #: The hyperparameters ``k`` is jointly proportional to (multiplying them all by ``a``
    #: multiplies ``k`` by ``a``), e.g. ``("variance",)``; ``()`` when there is no such scale.
    #: In a product only one factor's scale is identifiable (:func:`fix_redundant_scales
    #: <lfdkit.gp.kernels.combination.fix_redundant_scales>`).
    scale_parameters: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        active_dims: Sequence[int] | None = None,
        *,
        fixed: Iterable[str] = (),
        bounds: Mapping[str, tuple[float, float]] | None = None,
        priors: Mapping[str, Prior] | None = None,
        transform: str = "exp",
    ):
        self.active_dims: list[int] | None = None if active_dims is None else [int(i) for i in active_dims]
        if self.active_dims is not None and (not self.active_dims or min(self.active_dims) < 0):
            raise ValueError(f"{self._label()} kernel: active_dims must list at least one "
                             f"input column >= 0 (leave active_dims out for all columns), got {self.active_dims}")
        self._params: dict[str, Parameter] = {}
        self._fixed = set(fixed)
        self._bounds = dict(bounds or {})
        self._priors = dict(priors or {})
        self._transform = transform

    # ----------------------------------------------------------- parameters
    def add_hyperparameter(
        self,
        name: str,
        value: float | Sequence[float] | np.ndarray | Parameter,
        *,
        bounds: tuple[float, float] | None = None,
        fixed: bool | None = None,
        prior: Prior | None = None,
    ) -> Parameter:
        """Declare the positive hyperparameter ``name``; afterwards ``self.<name>`` is its
        :class:`~lfdkit.gp.params.Parameter` and ``self.<name>.value`` its float64 torch tensor
        (shape () for a float, (d,) for a sequence: e.g. one lengthscale per input column).

        Args:
            name: the hyperparameter's name, as in the spec (``fixed``/``bounds``/``priors`` keys
                and :meth:`to_spec`); declared once per kernel.
            value: the initial value(s), finite and > 0 (or a ready ``Parameter``, taken as is).
            bounds: ``(lower, upper)`` on the positive value; default: the constructor's
                ``bounds[name]``, else (1e-5, 1e5).
            fixed: never optimised; default: ``name in`` the constructor's ``fixed``.
            prior: an object with ``log_prob(value)``; default: the constructor's ``priors[name]``.

        Raises:
            ValueError: a name declared twice, or a value that is not finite and positive or lies
                outside its bounds; the message names the kernel and the parameter.
        """
        if name in self._params:
            raise ValueError(f"{self._label()} kernel: hyperparameter {name!r} is declared twice")
        if isinstance(value, Parameter):
            p = value
        else:
            if bounds is None and name in self._bounds:
                bounds = tuple(self._bounds[name])  # type: ignore[assignment]
            try:
                p = Parameter(
                    value,
                    transform=self._transform,
                    bounds=bounds,
                    fixed=(name in self._fixed) if fixed is None else bool(fixed),
                    prior=self._priors.get(name) if prior is None else prior,
                    name=name,
                )
            except ValueError as exc:  # say which kernel: the task file may hold several
                raise ValueError(f"{self._label()} kernel: {exc}") from None
        self._params[name] = p
        return p

    def _add_parameter(self, name: str, value: float | Sequence[float] | Parameter) -> Parameter:
        """Internal alias of :meth:`add_hyperparameter` (kept for older kernels)."""
        return self.add_hyperparameter(name, value)

    def _set_type_name(self, name: str) -> None:
        """Record the registered type name ``name`` (the spec's ``type``; called by the kernel
        spec's ``build``). It overrides the class attribute ``type_name`` for this instance."""
        self.__dict__["type_name"] = str(name)

    def _label(self) -> str:
        """The kernel's name in messages: its type name, else its class name."""
        return self.type_name or type(self).__name__

    def __getattr__(self, name: str) -> Any:
        params = self.__dict__.get("_params")
        if params is not None and name in params:
            return params[name]
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    def children(self) -> list["Kernel"]:
        """Sub-kernels (for composite kernels); their parameters are found recursively."""
        return []

    def scale(self) -> list[Parameter]:
        """The hyperparameters of :attr:`scale_parameters` this kernel has (``[]``: no known scale)."""
        return [self._params[n] for n in self.scale_parameters if n in self._params]

    @property
    def depends_on_index(self) -> bool:
        """True if this kernel or any sub-kernel is index dependent (see ``index_dependent``)."""
        return self.index_dependent or any(c.depends_on_index for c in self.children())

    def input_dim_hint(self) -> int:
        """A plausible number of input columns (for :meth:`example_inputs`)."""
        dims = [max(self.active_dims) + 1] if self.active_dims else []
        dims += [p.size for _, p in self.named_parameters() if p.size > 1]
        dims += [c.input_dim_hint() for c in self.children()]
        return max(dims + [2])

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Random valid inputs (n, d) for contract tests; override for non-real input types
        (poses, integers, categories): the default draws standard normal reals.

        ``d`` covers ``active_dims`` (an override must honour an offset such as
        ``active_dims: [1, 2, ..., 6]``; :meth:`_inputs_on_active_dims` places its values)."""
        return rng.standard_normal((n, self.input_dim_hint()))

    def _inputs_on_active_dims(self, values: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Inputs (n, input_dim_hint()) with ``values`` (n, len(active_dims)) in the ``active_dims``
        columns and standard normal reals in the others (``values`` itself without active_dims)."""
        if self.active_dims is None:
            return values
        X = rng.standard_normal((values.shape[0], max(self.input_dim_hint(), max(self.active_dims) + 1)))
        X[:, self.active_dims] = values
        return X

    def named_parameters(self, prefix: str = "") -> Iterator[tuple[str, Parameter]]:
        """Every hyperparameter, fixed ones included, as ``(dotted name, Parameter)``."""
        for name, p in self._params.items():
            yield prefix + name, p
        for i, child in enumerate(self.children()):
            yield from child.named_parameters(f"{prefix}{i}.")

    def parameters(self) -> list[Parameter]:
        """The free (not fixed) hyperparameters, in a fixed order: what the optimiser sees."""
        return [p for _, p in self.named_parameters() if not p.fixed]

    def get_unconstrained(self) -> np.ndarray:
        """Flat vector of the raw values of the free parameters."""
        ps = self.parameters()
        return np.concatenate([p.get_raw() for p in ps]) if ps else np.zeros(0)

    def set_unconstrained(self, theta: np.ndarray) -> None:
        """Set the raw values of the free parameters from a flat vector."""
        set_unconstrained(self.parameters(), theta)

    def unconstrained_bounds(self) -> list[tuple[float | None, float | None]]:
        """L-BFGS-B box on the raw vector."""
        return [b for p in self.parameters() for b in p.raw_bounds()]

    def log_prior(self) -> torch.Tensor:
        """Sum of the log priors of all free parameters."""
        out = torch.zeros((), dtype=DTYPE)
        for p in self.parameters():
            out = out + p.log_prior()
        return out

    # --------------------------------------------------------------- maths
    @abstractmethod
    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        """Covariance matrix, shape (n1, n2), from inputs (n1, d) and (n2, d) on active_dims."""

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        """k(x_i, x_i), shape (n,). Default: the diagonal of ``forward(X, X)`` (override it)."""
        return torch.diagonal(self.forward(X, X))

    def _select(self, X: torch.Tensor) -> torch.Tensor:
        if self.active_dims is None:
            return X
        if max(self.active_dims) >= X.shape[1]:
            raise ValueError(f"active_dims {self.active_dims} out of range for inputs with {X.shape[1]} columns")
        return X[:, self.active_dims]

    def K(self, X1: ArrayLike, X2: ArrayLike | None = None) -> torch.Tensor:
        """Differentiable covariance tensor (n1, n2); ``X2=None`` means ``X2 = X1``."""
        A = self._select(as_tensor(X1))
        # X2 is X1 keeps the identity visible to index-dependent kernels (White)
        B = A if X2 is None or X2 is X1 else self._select(as_tensor(X2))
        out = self.forward(A, B)
        if tuple(out.shape) != (A.shape[0], B.shape[0]):  # a kernel's bug, named here (lfdkit.attribution)
            raise RuntimeError(f"{type(self).__name__}.forward returned shape {tuple(out.shape)} for "
                               f"{A.shape[0]} x {B.shape[0]} inputs; expected ({A.shape[0]}, {B.shape[0]})")
        return out

    def Kdiag(self, X: ArrayLike) -> torch.Tensor:
        """Differentiable diagonal tensor (n,)."""
        A = self._select(as_tensor(X))
        out = self.forward_diag(A)
        if tuple(out.shape) != (A.shape[0],):
            raise RuntimeError(f"{type(self).__name__}.forward_diag returned shape {tuple(out.shape)} for "
                               f"{A.shape[0]} inputs; expected ({A.shape[0]},)")
        return out

    def __call__(self, X1: ArrayLike, X2: ArrayLike | None = None) -> np.ndarray:
        """The covariance matrix (n1, n2) as a numpy float64 array."""
        with torch.no_grad():
            return self.K(X1, X2).numpy().copy()

    def diag(self, X: ArrayLike) -> np.ndarray:
        """k(x_i, x_i) as a numpy array of shape (n,)."""
        with torch.no_grad():
            return self.Kdiag(X).numpy().copy()

    # --------------------------------------------------------------- specs
    def spec_extra(self) -> dict[str, Any]:
        """Settings other than hyperparameters to put in the spec (e.g. ``{"nu": 2.5}``)."""
        return {}

    def spec_type(self) -> str:
        """The ``type`` of :meth:`to_spec`: the spec's type this kernel was built from (else the
        class's ``type_name``).

        Raises:
            TypeError: a kernel made directly in Python from a class without ``type_name``: it has
                no registered type, so it cannot be written as a task-file mapping (build it with
                ``lfdkit.build("kernel", {"type": ...})`` instead)."""
        if not self.type_name:
            raise TypeError(f"{type(self).__name__} kernel has no type name: it was not built by a kernel spec "
                            "(build it with lfdkit.build('kernel', {'type': ...}) or set the class attribute "
                            "type_name), so it has no task-file mapping")
        return self.type_name

    def to_spec(self) -> dict[str, Any]:
        """The task-file mapping with the current values; ``lfdkit.build("kernel", ...)`` accepts it.
        Its ``type`` is :meth:`spec_type` (never empty)."""
        spec: dict[str, Any] = {"type": self.spec_type()}
        spec.update(self.spec_extra())
        for name, p in self._params.items():
            spec[name] = p.tolist()
        if self.active_dims is not None:
            spec["active_dims"] = list(self.active_dims)
        fixed = sorted(n for n, p in self._params.items() if p.fixed)
        if fixed:
            spec["fixed"] = fixed
        bounds = {n: list(p.bounds) for n, p in self._params.items() if p.bounds != DEFAULT_BOUNDS}
        if bounds:
            spec["bounds"] = bounds
        priors = {n: p.prior.to_spec() for n, p in self._params.items() if hasattr(p.prior, "to_spec")}
        if priors:
            spec["priors"] = priors
        if self._transform != "exp" and self._params:
            spec["transform"] = self._transform
        return spec

    def copy(self) -> "Kernel":
        """A deep, independent copy (own parameter tensors)."""
        return copy.deepcopy(self)

    def __repr__(self) -> str:
        try:
            items = self.to_spec().items()
        except TypeError:  # no type name: show the hyperparameters alone
            items = {n: p.tolist() for n, p in self._params.items()}.items()
        inner = ", ".join(f"{k}={v!r}" for k, v in items if k != "type")
        return f"{type(self).__name__}({inner})"

    # -------------------------------------------------------------- algebra
    def __add__(self, other: "Kernel") -> "Kernel":
        from lfdkit.gp.kernels.combination import Sum

        return Sum([self, other])

    def __mul__(self, other: "Kernel") -> "Kernel":
        from lfdkit.gp.kernels.combination import Product

        return Product([self, other])


class Composite(Kernel):
    """A kernel made of the child kernels ``self.kernels`` on the same inputs (sum, product,
    ANOVA); each child applies its own ``active_dims`` to the columns this kernel sees.

    Subclasses set ``self.kernels`` in ``__init__``. This class gives them :meth:`children` and
    :meth:`example_inputs`, which lets every child draw the columns it names (integers,
    categories, poses, ...), so that a mixed-input composite passes the contract checks.
    """

    kernels: list[Kernel]
    input_type: ClassVar[str | None] = None  # each child is checked on its own columns

    def children(self) -> list[Kernel]:
        return list(self.kernels)

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Inputs (n, d): a child's ``active_dims`` columns from its own ``example_inputs``, a child
        without ``active_dims`` in the first columns (if they fit), standard normal reals elsewhere;
        all inside this kernel's own ``active_dims`` when it has them."""
        width = len(self.active_dims) if self.active_dims is not None else self.input_dim_hint()
        Z = rng.standard_normal((n, width))  # the columns the children see
        for k in self.kernels:
            Zk = k.example_inputs(n, rng)
            if k.active_dims is not None:
                Z[:, k.active_dims] = Zk[:, k.active_dims]
            elif Zk.shape[1] <= width:
                Z[:, :Zk.shape[1]] = Zk
        return self._inputs_on_active_dims(Z, rng)


def set_unconstrained(params: Sequence[Parameter], theta: np.ndarray) -> None:
    """Distribute a flat raw vector over ``params`` (in order)."""
    theta = np.asarray(theta, dtype=np.float64).reshape(-1)
    total = sum(p.size for p in params)
    if theta.size != total:
        raise ValueError(f"expected {total} unconstrained values, got {theta.size}")
    i = 0
    for p in params:
        p.set_raw(theta[i:i + p.size])
        i += p.size


def pd_hints(kernel: Kernel) -> list[str]:
    """The ``pd_hint`` texts of ``kernel`` and its sub-kernels, for error messages.

    A kernel that is positive definite only for some hyperparameters (e.g. a stationary kernel
    on the SO(3) geodesic distance) exposes ``pd_hint``: a sentence saying where it is, or an
    empty string while it is inside that range. The GP adds them to a failing Cholesky's message.
    """
    out = []
    if getattr(type(kernel), "pd_hint", None) is not None:
        hint = kernel.pd_hint  # type: ignore[attr-defined]
        if hint:
            out.append(str(hint))
    for child in kernel.children():
        out += pd_hints(child)
    return out

