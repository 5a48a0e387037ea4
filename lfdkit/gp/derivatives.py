"""Derivative observations and predictions of a GP, thesis 6.1.2 (6.17)-(6.25).

Differentiation is linear, so f and its partial derivatives are jointly Gaussian with (thesis
(6.19)-(6.22), x of the first argument, x' of the second)

    cov(f(x),          f(x'))            = k(x, x')
    cov(f(x),          df(x')/dx'_j)     = dk(x, x') / dx'_j                     (6.21)
    cov(df(x)/dx_i,    f(x'))            = dk(x, x') / dx_i
    cov(df(x)/dx_i,    df(x')/dx'_j)     = d^2 k(x, x') / (dx_i dx'_j)           (6.20)

and the mean of the derivative is the derivative of the mean (6.19).

:func:`derivative_cov` computes these blocks analytically (differentiable in the
hyperparameters by autograd) for the kernels that have a *derivative rule* in
:data:`DERIVATIVE_RULES` (built in: ``se``, ``matern`` with nu = 2.5, ``rq``, ``linear``,
``constant``, and ``sum``/``product``/``anova`` (6.75) of those), honouring every kernel's ``active_dims``: a
kernel that does not see column i has zero derivative in x_i, so e.g. ``SE(phase) * K(letter)``
works whatever K is. A plugin kernel can add its rule with :func:`register_derivative_rule`.
:func:`derivative_problems` tells, without data, whether (and why not) a kernel can be
differentiated with respect to a column, e.g. when a derivative policy is built.

For r^2 = sum_c (x_c - x'_c)^2 / l_c^2 and tau = x - x', the stationary kernels used here have
``dk/dx'_j = a(r) tau_j / l_j^2`` and
``d^2k/(dx_i dx'_j) = a(r) delta_ij / l_i^2 - b(r) tau_i tau_j / (l_i^2 l_j^2)`` with

    SE (3.42):          a = b = s2 exp(-r^2/2)                         (1-D: (6.24), (6.25))
    Matérn 5/2 (3.44):  a = 5/3 s2 (1 + sqrt5 r) exp(-sqrt5 r),  b = 25/3 s2 exp(-sqrt5 r)
    RQ (3.45):          a = s2 u^(-alpha-1),  b = s2 (alpha+1)/alpha u^(-alpha-2),  u = 1 + r^2/(2 alpha)

(s2 the kernel variance). Thesis (6.24) writes dk(x_j, x_i)/dx_i with the same sign as
dk(x_i, x_j)/dx_j; by symmetry of k the former is -(x_i - x_j) s2/l^2 exp(.), the sign used here.
Matérn nu = 1/2 is not mean-square differentiable and nu = 3/2 only once (its second derivative
has a kink at r = 0); they have no rule.

Joint GP. :class:`DerivativeKernel` is the joint covariance above as an ordinary
:class:`Kernel` on *augmented* inputs (x, o): the last column o is -1 for a value f(x) and
j >= 0 for the partial derivative df/dx_j. :class:`DerivativeGP` is an
:class:`lfdkit.gp.exact.ExactGP` on such rows with one noise variance for values and one for
derivatives, so the likelihood (3.61), its autograd gradient, the posterior (6.11)-(6.12) and the
exact replication of :mod:`lfdkit.gp.replication` (a replicate has the same x and the same o) are
the single-output ones.

Units: a derivative is in output units per input unit. With the phase input s = t / T of a
demonstration of duration T, a velocity dy/dt (e.g. LASA's dx, dy in mm/s) becomes
dy/ds = T * dy/dt (mm per unit phase); in general dy/du = dy/dt * dt/du
(:func:`time_to_input_derivative`, e.g. with t the ``source_time`` of a DTW-aligned demonstration).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
import torch

from lfdkit.errors import DataError
from lfdkit.gp.exact import ExactGP, LatentPrediction
from lfdkit.gp.kernels.base import Kernel, as_tensor
from lfdkit.gp.params import DTYPE, Parameter

#: Value of the order column for a function value (any j >= 0 is df/dx_j).
VALUE = -1

Rule = Callable[[Kernel, torch.Tensor, torch.Tensor, "int | None", "int | None"], torch.Tensor]
Check = Callable[[Kernel], "str | None"]

#: type_name -> rule(kernel, A, B, i, j): d^[i]_x d^[j]_x' k(A, B), with A (n1, c), B (n2, c)
#: already restricted to the kernel's active_dims and i, j local column indices (None: no
#: derivative on that side). The dispatcher only calls a rule with i or j not None.
DERIVATIVE_RULES: dict[str, Rule] = {}

#: type_name -> check(kernel): why this kernel of a type with a rule still has no derivative
#: (e.g. Matérn with nu != 2.5), or None; used by :func:`derivative_problems`.
DERIVATIVE_CHECKS: dict[str, Check] = {}


def register_derivative_rule(type_name: str, rule: Rule, check: Check | None = None) -> None:
    """Declare how kernels of ``type_name`` are differentiated (see :data:`DERIVATIVE_RULES`);
    ``check(kernel)`` tells which settings of such a kernel the rule cannot differentiate
    (a message, or None; see :data:`DERIVATIVE_CHECKS`)."""
    DERIVATIVE_RULES[type_name] = rule
    if check is not None:
        DERIVATIVE_CHECKS[type_name] = check
    else:
        DERIVATIVE_CHECKS.pop(type_name, None)


def supported_kernels() -> str:
    """The kernel types that have a derivative rule, for messages."""
    plain = [n for n in sorted(DERIVATIVE_RULES) if DERIVATIVE_RULES[n] not in _COMPOSITE_RULES]
    plain = [f"{n} (nu = 2.5 only)" if n == "matern" else n for n in plain]
    composite = [n for n in sorted(DERIVATIVE_RULES) if DERIVATIVE_RULES[n] in _COMPOSITE_RULES]
    return f"{', '.join(plain)}" + (f", and {'/'.join(composite)} of them" if composite else "")


def _columns(kernel: Kernel, ncols: int) -> list[int]:
    return list(range(ncols)) if kernel.active_dims is None else list(kernel.active_dims)


def _local(kernel: Kernel, ncols: int, i: int | None) -> tuple[bool, int | None]:
    """(kernel depends on column i, local index of i). ``i=None``: (True, None)."""
    if i is None:
        return True, None
    cols = _columns(kernel, ncols)
    if i not in cols:
        return False, None
    if cols.count(i) > 1:
        raise NotImplementedError(f"derivatives of a kernel whose active_dims repeat column {i}")
    return True, cols.index(i)


def depends_on(kernel: Kernel, ncols: int, i: int) -> bool:
    """Whether ``kernel`` (seeing inputs with ``ncols`` columns) can depend on column i."""
    return _local(kernel, ncols, i)[0]


def derivative_cov(kernel: Kernel, X1: torch.Tensor, X2: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    """d^[i]/dx_i d^[j]/dx'_j k(x, x') for all rows of X1 (n1, d), X2 (n2, d): shape (n1, n2).

    ``i``/``j`` are input columns (of X1/X2, before ``active_dims``) or ``None`` for no
    derivative on that side. ``derivative_cov(k, A, B, None, j)`` is cov(f(A), df(B)/dx_j), thesis
    (6.21); ``(k, A, B, i, j)`` is (6.20). Differentiable in the hyperparameters.

    Raises:
        NotImplementedError: the kernel (or a sub-kernel that sees column i or j) has no rule.
    """
    X1, X2 = as_tensor(X1), as_tensor(X2)
    if i is None and j is None:
        return kernel.K(X1, X2)
    ncols = X1.shape[1]
    di, li = _local(kernel, ncols, i)
    dj, lj = _local(kernel, ncols, j)
    if not (di and dj):
        return torch.zeros((X1.shape[0], X2.shape[0]), dtype=DTYPE)
    rule = DERIVATIVE_RULES.get(kernel.type_name)
    if rule is None:
        raise NotImplementedError(
            f"kernel {kernel.type_name or type(kernel).__name__!r} has no derivative rule, so it cannot be used "
            f"with derivative observations/predictions on the input columns it sees; supported: "
            f"{supported_kernels()}; restrict it with active_dims or register a rule "
            f"(lfdkit.gp.derivatives.register_derivative_rule)"
        )
    return rule(kernel, kernel._select(X1), kernel._select(X2), li, lj)


def derivative_problems(kernel: Kernel, dim: int, path: str = "kernel") -> list[str]:
    """Why derivatives of ``kernel`` with respect to input column ``dim`` cannot be formed: one
    message per sub-kernel that sees that column and has no derivative rule (or a setting its rule
    does not cover, e.g. Matérn nu = 1.5); empty when :func:`derivative_cov` can form them.

    Follows the dispatch of :func:`derivative_cov` (``active_dims`` at every level, the children
    of ``sum``/``product``/``anova``) without evaluating the kernel, so it needs no data: a kernel
    without ``active_dims`` sees every column, whatever their number. ``path`` names the kernel
    in the messages (its children as ``path.kernels[i]``).
    """
    name = kernel.type_name or type(kernel).__name__
    where = f"{path} ({name})"
    if kernel.active_dims is not None:
        cols = list(kernel.active_dims)
        if dim not in cols:
            return []  # does not see the column: zero derivative
        if cols.count(dim) > 1:
            return [f"{where}: its active_dims repeat column {dim}"]
        dim = cols.index(dim)
    rule = DERIVATIVE_RULES.get(kernel.type_name)
    if rule is None:
        return [f"{where} has no derivative rule"]
    check = DERIVATIVE_CHECKS.get(kernel.type_name)
    reason = check(kernel) if check is not None else None
    if reason:
        return [f"{where}: {reason}"]
    if rule in _COMPOSITE_RULES:
        if rule is _multilinear_rule and getattr(kernel, "_combine", None) is None:
            return [f"{where} has no _combine for the multilinear derivative rule"]
        return [p for i, child in enumerate(kernel.children())
                for p in derivative_problems(child, dim, f"{path}.kernels[{i}]")]
    return []


def derivative_cov_diag(kernel: Kernel, X: torch.Tensor, i: int | None, j: int | None, chunk: int = 256) -> torch.Tensor:
    """The diagonal of ``derivative_cov(kernel, X, X, i, j)``, shape (n,), computed in blocks of
    ``chunk`` rows (memory O(n chunk)); e.g. cov(f(x), df(x)/dx_j) at each row with ``i=None``."""
    X = as_tensor(X)
    if i is None and j is None:
        return kernel.Kdiag(X)
    out = []
    for s in range(0, X.shape[0], chunk):
        xr = X[s:s + chunk]
        out.append(torch.diagonal(derivative_cov(kernel, xr, xr, i, j)))
    return torch.cat(out) if out else torch.zeros(0, dtype=DTYPE)


# ------------------------------------------------------------------------------------ rules
def _stationary_ab(kernel: Kernel, r2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    s2 = kernel.variance.value
    name = kernel.type_name
    if name == "se":
        e = s2 * torch.exp(-0.5 * r2)
        return e, e
    if name == "matern":
        if getattr(kernel, "nu", None) != 2.5:
            raise NotImplementedError(
                f"derivatives of the Matérn kernel need nu = 2.5 (twice mean-square differentiable); got nu = "
                f"{getattr(kernel, 'nu', None)}"
            )
        r = torch.sqrt(r2.clamp_min(1e-300))  # clamp: finite gradient at r = 0, value error < 1e-150
        e = torch.exp(-math.sqrt(5.0) * r)
        return (5.0 / 3.0) * s2 * (1.0 + math.sqrt(5.0) * r) * e, (25.0 / 3.0) * s2 * e
    if name == "rq":
        alpha = kernel.alpha.value
        u = 1.0 + r2 / (2.0 * alpha)
        return s2 * torch.pow(u, -alpha - 1.0), s2 * (alpha + 1.0) / alpha * torch.pow(u, -alpha - 2.0)
    raise NotImplementedError(f"no stationary derivative rule for {name!r}")


def _stationary_rule(kernel: Kernel, A: torch.Tensor, B: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    ls = kernel.lengthscale.value
    d = A.shape[1]
    ls2 = (ls * ls).expand(d) if ls.ndim == 0 else ls * ls
    if ls2.shape[0] != d:
        raise ValueError(f"{type(kernel).__name__} has {ls2.shape[0]} lengthscales but the inputs have {d} columns")
    r2 = torch.zeros((A.shape[0], B.shape[0]), dtype=DTYPE)
    for c in range(d):
        diff = A[:, c, None] - B[None, :, c]
        r2 = r2 + diff * diff / ls2[c]
    a, b = _stationary_ab(kernel, r2)
    if i is None:  # cov(f(x), df(x')/dx'_j)
        assert j is not None
        return a * (A[:, j, None] - B[None, :, j]) / ls2[j]
    ti = (A[:, i, None] - B[None, :, i]) / ls2[i]
    if j is None:  # cov(df(x)/dx_i, f(x'))
        return -a * ti
    tj = (A[:, j, None] - B[None, :, j]) / ls2[j]
    out = -b * ti * tj
    if i == j:
        out = out + a / ls2[i]
    return out


def _constant_rule(kernel: Kernel, A: torch.Tensor, B: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    return torch.zeros((A.shape[0], B.shape[0]), dtype=DTYPE)


def _linear_rule(kernel: Kernel, A: torch.Tensor, B: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    # k = bias + v x.x': dk/dx'_j = v x_j, dk/dx_i = v x'_i, d2k/dx_i dx'_j = v delta_ij
    v = kernel.variance.value
    n1, n2 = A.shape[0], B.shape[0]
    if i is None:
        assert j is not None
        return (v * A[:, j, None]).expand(n1, n2)
    if j is None:
        return (v * B[None, :, i]).expand(n1, n2)
    if i != j:
        return torch.zeros((n1, n2), dtype=DTYPE)
    return (v * torch.ones((n1, n2), dtype=DTYPE))


def _sum_rule(kernel: Kernel, A: torch.Tensor, B: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    out = torch.zeros((A.shape[0], B.shape[0]), dtype=DTYPE)
    for child in kernel.children():
        out = out + derivative_cov(child, A, B, i, j)
    return out


def _product_rule(kernel: Kernel, A: torch.Tensor, B: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    # Leibniz: each derivative goes to one factor; factors that do not see its column contribute 0.
    kids = kernel.children()
    c = A.shape[1]
    Ks = [child.K(A, B) for child in kids]

    def prod_except(skip: set[int]) -> torch.Tensor:
        out = torch.ones((A.shape[0], B.shape[0]), dtype=DTYPE)
        for e, K in enumerate(Ks):
            if e not in skip:
                out = out * K
        return out

    ci = [e for e, ch in enumerate(kids) if i is None or depends_on(ch, c, i)]
    cj = [e for e, ch in enumerate(kids) if j is None or depends_on(ch, c, j)]
    out = torch.zeros((A.shape[0], B.shape[0]), dtype=DTYPE)
    if i is None or j is None:
        dim_i, dim_j = i, j
        for e in (cj if i is None else ci):
            out = out + derivative_cov(kids[e], A, B, dim_i, dim_j) * prod_except({e})
        return out
    for e1 in ci:
        for e2 in cj:
            if e1 == e2:
                out = out + derivative_cov(kids[e1], A, B, i, j) * prod_except({e1})
            else:
                out = out + (derivative_cov(kids[e1], A, B, i, None) * derivative_cov(kids[e2], A, B, None, j)
                             * prod_except({e1, e2}))
    return out


def _multilinear_rule(kernel: Kernel, A: torch.Tensor, B: torch.Tensor, i: int | None, j: int | None) -> torch.Tensor:
    # k = f(k_1, ..., k_n) with f multilinear in the child values (its ``_combine``), e.g. ANOVA (6.75):
    # d k = sum_c f_c d k_c;  dd k = sum_c f_c dd k_c + sum_{c != e} f_ce d_i k_c d_j k_e, where the
    # partials of a multilinear f are differences of f with a child set to 1 and to 0.
    combine = getattr(kernel, "_combine", None)
    if combine is None:
        raise NotImplementedError(f"kernel {kernel.type_name!r} has no _combine for the multilinear derivative rule")
    kids = kernel.children()
    c = A.shape[1]
    parts = [child.K(A, B) for child in kids]
    one, zero = torch.ones_like(parts[0]), torch.zeros_like(parts[0])

    def f_with(sub: dict[int, torch.Tensor]) -> torch.Tensor:
        return combine([sub.get(e, p) for e, p in enumerate(parts)])

    def partial(e: int) -> torch.Tensor:
        return f_with({e: one}) - f_with({e: zero})

    ci = [e for e, ch in enumerate(kids) if i is None or depends_on(ch, c, i)]
    cj = [e for e, ch in enumerate(kids) if j is None or depends_on(ch, c, j)]
    out = torch.zeros_like(parts[0])
    if i is None or j is None:
        for e in (cj if i is None else ci):
            out = out + partial(e) * derivative_cov(kids[e], A, B, i, j)
        return out
    for e1 in ci:
        for e2 in cj:
            if e1 == e2:
                out = out + partial(e1) * derivative_cov(kids[e1], A, B, i, j)
            else:
                mixed = (f_with({e1: one, e2: one}) - f_with({e1: one, e2: zero})
                         - f_with({e1: zero, e2: one}) + f_with({e1: zero, e2: zero}))
                out = out + mixed * derivative_cov(kids[e1], A, B, i, None) * derivative_cov(kids[e2], A, B, None, j)
    return out


def _matern_check(kernel: Kernel) -> str | None:
    nu = getattr(kernel, "nu", None)
    if nu == 2.5:
        return None
    return (f"Matérn nu = {nu} is {'not mean-square differentiable' if nu == 0.5 else 'differentiable only once'}"
            f" (derivatives need nu = 2.5)")


#: the rules that differentiate a kernel through its children (checked recursively)
_COMPOSITE_RULES: tuple[Rule, ...] = (_sum_rule, _product_rule, _multilinear_rule)

for _name in ("se", "rq"):
    register_derivative_rule(_name, _stationary_rule)
register_derivative_rule("matern", _stationary_rule, check=_matern_check)
register_derivative_rule("constant", _constant_rule)
register_derivative_rule("linear", _linear_rule)
register_derivative_rule("sum", _sum_rule)
register_derivative_rule("product", _product_rule)
register_derivative_rule("anova", _multilinear_rule)


# ------------------------------------------------------------------------- joint kernel
def augment(X: np.ndarray, order: int | Sequence[int] | np.ndarray) -> np.ndarray:
    """Append the order column: (n, d) -> (n, d + 1); ``order`` -1 (value) or j (df/dx_j),
    one int for all rows or one per row."""
    X = np.asarray(X, dtype=np.float64)
    X = X[:, None] if X.ndim == 1 else X
    o = np.broadcast_to(np.asarray(order, dtype=np.float64), (X.shape[0],))
    return np.concatenate([X, o[:, None]], axis=1)


class DerivativeKernel(Kernel):
    """Joint covariance of values and partial derivatives (6.22) on augmented inputs (x, o).

    The last input column o is -1 for f(x), j >= 0 for df(x)/dx_j (see :func:`augment`).

    Args:
        base: the covariance function k of f (its parameters are this kernel's).
    """

    type_name = "derivative_kernel"  # internal: not a registered task-file kernel

    #: rows per block when computing the diagonal (memory O(n * DIAG_CHUNK))
    DIAG_CHUNK = 256

    def __init__(self, base: Kernel):
        super().__init__(active_dims=None)
        if base.depends_on_index:
            raise ValueError("derivative observations need a kernel of the inputs only (no white/index-dependent term)")
        self.base = base

    def children(self) -> list[Kernel]:
        return [self.base]

    @staticmethod
    def _split(X: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
        o = X[:, -1].detach().numpy()
        oi = o.astype(np.int64)
        if np.any(oi != o) or np.any(oi < VALUE) or np.any(oi >= X.shape[1] - 1):
            raise ValueError(f"the last input column must be -1 (value) or a derivative column 0..{X.shape[1] - 2}")
        return X[:, :-1], oi

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        x1, o1 = self._split(X1)
        x2, o2 = (x1, o1) if X2 is X1 else self._split(X2)
        u1, u2 = np.unique(o1), np.unique(o2)
        if u1.size == 1 and u2.size == 1:  # one block (e.g. values only): no scatter
            g1, g2 = int(u1[0]), int(u2[0])
            if g1 == VALUE and g2 == VALUE:
                return self.base.K(x1, None if X2 is X1 else x2)
            return derivative_cov(self.base, x1, x2, None if g1 == VALUE else g1, None if g2 == VALUE else g2)
        out = torch.zeros((x1.shape[0], x2.shape[0]), dtype=DTYPE)
        for g1 in u1:
            r1 = torch.as_tensor(np.flatnonzero(o1 == g1))
            for g2 in u2:
                r2 = torch.as_tensor(np.flatnonzero(o2 == g2))
                block = derivative_cov(self.base, x1[r1], x2[r2], None if g1 == VALUE else int(g1),
                                       None if g2 == VALUE else int(g2))
                out = out.index_put((r1[:, None], r2[None, :]), block)
        return out

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        x, o = self._split(X)
        u = np.unique(o)
        if u.size == 1:
            dim = None if u[0] == VALUE else int(u[0])
            return derivative_cov_diag(self.base, x, dim, dim, chunk=self.DIAG_CHUNK)
        out = torch.zeros(x.shape[0], dtype=DTYPE)
        for g in u:
            r = torch.as_tensor(np.flatnonzero(o == g))
            dim = None if g == VALUE else int(g)
            out = out.index_put((r,), derivative_cov_diag(self.base, x[r], dim, dim, chunk=self.DIAG_CHUNK))
        return out

    def to_spec(self) -> dict:
        return self.base.to_spec()


class DerivativeGP(ExactGP):
    """Exact GP trained on values and/or partial-derivative observations of one output.

    y_k = f(x_k) + eps (variance ``noise``), dy_l = df(x_l)/dx_{j_l} + eps_d (variance
    ``derivative_noise``), both independent (plus optional fixed per-sample variances).

    Args:
        kernel: covariance function of f (must have derivative rules, see :func:`derivative_cov`).
        noise: value noise variance (float or :class:`Parameter`).
        derivative_noise: derivative noise variance (float or :class:`Parameter`), in
            (output units / input unit)^2.
        replication: ``"auto"`` or ``"off"`` (see :class:`ExactGP`).
    """

    def __init__(
        self,
        kernel: Kernel,
        noise: float | Parameter = 0.01,
        derivative_noise: float | Parameter = 0.01,
        replication: str = "auto",
    ):
        super().__init__(DerivativeKernel(kernel), noise, replication=replication)
        self.base = kernel
        self.derivative_noise = (
            derivative_noise if isinstance(derivative_noise, Parameter) else Parameter(derivative_noise)
        )
        self.is_derivative: torch.Tensor | None = None

    def set_observations(
        self,
        X: np.ndarray,
        y: np.ndarray,
        dX: np.ndarray | None = None,
        dy: np.ndarray | None = None,
        dims: int | Sequence[int] | np.ndarray = 0,
        noise_var: np.ndarray | None = None,
        derivative_noise_var: np.ndarray | None = None,
    ) -> None:
        """Values y (N,) at X (N, d) and derivatives dy (Nd,) of f wrt input column(s) ``dims``
        (one int, or one per row) at dX (Nd, d). Optional fixed per-sample noise variances
        (N,) / (Nd,) added to the learnt ones."""
        X = np.asarray(X, dtype=np.float64)
        X = X[:, None] if X.ndim == 1 else X
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        if y.shape[0] != X.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but y has {y.shape[0]}")
        d = X.shape[1]
        parts_X, parts_y = [augment(X, VALUE)], [y]
        nvs = [np.zeros(X.shape[0]) if noise_var is None else np.asarray(noise_var, dtype=np.float64).reshape(-1)]
        if dy is not None:
            dX = X if dX is None else np.asarray(dX, dtype=np.float64)
            dX = dX[:, None] if dX.ndim == 1 else dX
            dy = np.asarray(dy, dtype=np.float64).reshape(-1)
            if dX.shape != (dy.shape[0], d):
                raise ValueError(f"derivative inputs must have shape ({dy.shape[0]}, {d}), got {dX.shape}")
            o = np.broadcast_to(np.asarray(dims, dtype=np.int64), dy.shape)
            if np.any(o < 0) or np.any(o >= d):
                raise ValueError(f"derivative dims must be input columns 0..{d - 1}, got {np.unique(o).tolist()}")
            parts_X.append(augment(dX, o))
            parts_y.append(dy)
            nvs.append(np.zeros(dy.shape[0]) if derivative_noise_var is None
                       else np.asarray(derivative_noise_var, dtype=np.float64).reshape(-1))
        Xa, ya, nv = np.concatenate(parts_X), np.concatenate(parts_y), np.concatenate(nvs)
        if Xa.shape[0] == 0:
            raise ValueError("no observations")
        if nv.shape != ya.shape:
            raise ValueError("per-sample noise variances must have one entry per observation")
        self.is_derivative = torch.as_tensor(Xa[:, -1] != VALUE)
        super().set_data(Xa, ya, noise_var=nv if np.any(nv != 0) else None)

    def noise_vector(self) -> torch.Tensor:
        """Per-row noise: ``noise`` for values, ``derivative_noise`` for derivatives (+ fixed part)."""
        assert self.is_derivative is not None and self.noise is not None
        r = torch.where(self.is_derivative, self.derivative_noise.value, self.noise.value)
        if self.noise_var is not None:
            r = r + self.noise_var
        return r

    def parameters(self) -> list[Parameter]:
        ps = super().parameters()
        if not self.derivative_noise.fixed:
            ps = ps + [self.derivative_noise]
        return ps

    def log_prior(self) -> torch.Tensor:
        out = super().log_prior()
        if not self.derivative_noise.fixed:
            out = out + self.derivative_noise.log_prior()
        return out

    def predict_at(self, Xs: np.ndarray, order: int | Sequence[int] = VALUE, full_cov: bool = False) -> LatentPrediction:
        """Latent posterior of f (``order=-1``) or df/dx_j (``order=j``) at Xs (n*, d)."""
        return self.predict(augment(Xs, order), full_cov=full_cov)

    def predict_value_and_derivative(self, Xs: np.ndarray, dim: int) -> dict[str, np.ndarray]:
        """Latent posterior of (f(x), df(x)/dx_dim) jointly at each row of Xs (n*, d).

        Returns ``mean`` (n*, 2) and ``cov`` (n*, 2, 2): [value, derivative] at each input,
        with their cross-covariance (6.22 conditioned on the data)."""
        post = self._post or self.fit_posterior()
        with torch.no_grad():
            Xs_t = as_tensor(Xs)
            ns = Xs_t.shape[0]
            Xa = torch.as_tensor(np.concatenate([augment(Xs_t.numpy(), VALUE), augment(Xs_t.numpy(), dim)]), dtype=DTYPE)
            Ks = self.kernel.K(post.Xu, Xa)
            mean = (Ks.T @ post.alpha).reshape(2, ns).T
            V = torch.linalg.solve_triangular(post.L, Ks, upper=False)
            Vv, Vd = V[:, :ns], V[:, ns:]
            cov = torch.empty((ns, 2, 2), dtype=DTYPE)
            cov[:, 0, 0] = (self.base.Kdiag(Xs_t) - (Vv * Vv).sum(0)).clamp_min(0.0)
            cov[:, 1, 1] = (derivative_cov_diag(self.base, Xs_t, dim, dim) - (Vd * Vd).sum(0)).clamp_min(0.0)
            cov[:, 0, 1] = cov[:, 1, 0] = derivative_cov_diag(self.base, Xs_t, None, dim) - (Vv * Vd).sum(0)
            return {"mean": mean.numpy().copy(), "cov": cov.numpy()}


class InputNotIncreasingError(DataError, ValueError):
    """The input derivatives refer to is not strictly increasing along a demonstration (a
    :class:`~lfdkit.errors.DataError`, and a ``ValueError`` as before)."""


def time_to_input_derivative(dydt: np.ndarray, t: np.ndarray, u: np.ndarray, *,
                             demonstration: str | None = None, input_name: str | None = None) -> np.ndarray:
    """Chain rule for derivative data: dy/du = dy/dt * dt/du, per sample.

    Args:
        dydt: (T,) or (T, k) time derivatives of a demonstration (e.g. LASA ``dx``, mm/s).
        t: (T,) the times at which ``dydt`` holds, s: the recording time (for a demonstration
            warped by DTW, its ``source_time`` channel).
        u: (T,) the policy input the derivative must refer to, strictly increasing: the phase
            s = (t - t0) / T of the demonstration (then dt/du = T exactly on a uniform grid),
            the common phase of aligned demonstrations, or the time itself (dt/du = 1).
        demonstration, input_name: the demonstration's name and the task input u is (the
            ``derivatives.wrt`` of a task file), named in the error.

    Raises:
        InputNotIncreasingError: u is not strictly increasing (a :class:`DataError`).

    Returns:
        dy/du with the shape of ``dydt`` (units of y per unit of u), dt/du by ``np.gradient``
        (second order in the interior, exact for t linear in u).
    """
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    u = np.asarray(u, dtype=np.float64).reshape(-1)
    v = np.asarray(dydt, dtype=np.float64)
    if t.shape != u.shape or v.shape[0] != t.shape[0] or t.size < 2:
        raise ValueError(f"dydt {v.shape}, t {t.shape} and u {u.shape} need the same number (>= 2) of samples")
    steps = np.diff(u)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        what = "the input u" if input_name is None else f"input {input_name!r}"
        demo = "the demonstration" if demonstration is None else f"demonstration {demonstration!r}"
        raise InputNotIncreasingError(
            f"derivatives: {what} must be strictly increasing along {demo} to convert its time derivatives "
            f"(dt/du is undefined otherwise), but it goes from {u[k]:.6g} to {u[k + 1]:.6g} at samples {k}-{k + 1}; "
            f"take the derivatives with respect to an input that increases (e.g. the phase)"
        )
    dtdu = np.gradient(t, u)
    return v * (dtdu[:, None] if v.ndim == 2 else dtdu)


__all__ = [
    "DERIVATIVE_CHECKS", "DERIVATIVE_RULES", "VALUE", "DerivativeGP", "DerivativeKernel", "InputNotIncreasingError",
    "augment", "depends_on", "derivative_cov", "derivative_cov_diag", "derivative_problems",
    "register_derivative_rule", "supported_kernels", "time_to_input_derivative",
]
