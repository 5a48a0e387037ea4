"""The runtime contracts of plugin contract 1.0: one ``typing.Protocol`` per component kind.

A spec class (``ComponentSpec`` subclass, registered through the kind's hook in
:mod:`lfdkit.hookspecs`) validates the task-file mapping; its ``build()`` returns a *runtime
object* that must satisfy the protocol of its kind below. The protocols describe what the core
really calls (``lfdkit.pipeline``, ``lfdkit.evaluation``, ``lfdkit.persist``) and are checked by
the contract suites of :mod:`lfdkit.testing` (one ``check_<kind>`` function per kind).

Kernels are the exception: their runtime side is the abstract base class
:class:`lfdkit.gp.kernels.base.Kernel` (subclass it; :class:`KernelLike` below is its structural
summary), because the GP needs differentiable torch tensors and hyperparameter objects.

Errors: a component raises the lfdkit error that names what is wrong (:mod:`lfdkit.errors`):

- :class:`~lfdkit.errors.DataError` for bad or missing *data* (a demonstration file that does
  not exist or cannot be read, a channel that is missing, non-finite values, inputs of the wrong
  shape at ``predict``, a saved policy folder that is incomplete);
- :class:`~lfdkit.errors.SpecError` (or a ``ValueError`` inside a pydantic validator, which
  becomes a ``FILE:LINE:COL`` problem) for a *setting* that is invalid on its own;
- :class:`~lfdkit.errors.NumericalError` for a numerical failure (a Cholesky that fails even
  with jitter: :class:`~lfdkit.errors.NotPositiveDefiniteError`).

Every message is one line naming what is wrong and where (the file, the demonstration, the
setting). Any other exception escaping a component is a bug in that component; the core reports
it as such, naming the stage, kind and type.

Import the protocols from :mod:`lfdkit.plugin` (``from lfdkit.plugin import Aligner``); this
module may move.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from lfdkit.data.demonstration import Demonstration

PathLike = str | os.PathLike[str]

__all__ = [
    "PathLike", "KernelLike", "Prediction", "Policy", "Interface", "Aligner", "Alignment",
    "Adaptation", "Uncertainty", "Backend",
]


# --------------------------------------------------------------------------- kernel
@runtime_checkable
class KernelLike(Protocol):
    """What the core calls on a kernel (implement it by subclassing
    :class:`lfdkit.gp.kernels.base.Kernel`, which provides all of this around ``forward``).

    - ``k(X1, X2=None) -> (n1, n2)`` float64 numpy covariance of inputs ``X1 (n1, d)``,
      ``X2 (n2, d)`` (``None``: ``X2 = X1``); in input units, output units squared of the GP.
      Postconditions: ``k(X)`` is symmetric positive semi-definite; ``k(X2, X1) = k(X1, X2).T``.
    - ``k.diag(X) -> (n,)``: exactly ``np.diag(k(X))``.
    - ``k.to_spec() -> dict``: the task-file mapping with the current hyperparameter values
      (JSON-compatible; ``type`` is the spec's ``type``); ``lfdkit.build("kernel", spec)``
      gives an equal kernel. This is how kernels are saved.

    Bad inputs (wrong number of columns for ``active_dims``) are a ``ValueError`` naming the
    kernel; contract: :func:`lfdkit.testing.check_kernel`.
    """

    def __call__(self, X1: Any, X2: Any = None) -> np.ndarray: ...

    def diag(self, X: Any) -> np.ndarray: ...

    def to_spec(self) -> dict[str, Any]: ...


# ------------------------------------------------------------------------ prediction
@runtime_checkable
class Prediction(Protocol):
    """The predictive distribution a policy returns at n* query inputs, m outputs, in the
    outputs' own units (thesis 6.102). :class:`lfdkit.policies.gp.Prediction` is the built-in
    dataclass; a plugin policy may return it or any object with these attributes.

    Attributes:
        mean: (n*, m) float64 predictive mean, finite.
        var: (n*, m) float64 predictive variance of a new observation, finite and >= 0
            (``latent_var + noise_var``).
        latent_var: (n*, m) variance of the latent function, >= 0.
        noise_var: (n*, m) the noise part of ``var``, >= 0.
        cov: (m, n*, n*) full covariance of y* (only with ``full_cov=True``, else None).
        latent_cov: (m, n*, n*) full covariance of f* (only with ``full_cov=True``, else None).
        white_var: (n*, m) the part of ``var`` independent between distinct query inputs, or
            None (taken as 0); via-point adaptation conditions only the rest.
    """

    mean: np.ndarray
    var: np.ndarray
    latent_var: np.ndarray
    noise_var: np.ndarray
    cov: np.ndarray | None
    latent_cov: np.ndarray | None
    white_var: np.ndarray | None


# ---------------------------------------------------------------------------- policy
@runtime_checkable
class Policy(Protocol):
    """A learnt model from task inputs to outputs (kind ``policy``; also what an adaptation or an
    uncertainty model returns).

    ``fit(X, Y, **data) -> self``:
        ``X (N, d)`` float64 design matrix of the task inputs (columns as the task's input schema
        encodes them: reals in their units, phase in [0, 1], category codes, SE(3) pose columns),
        ``Y (N, m)`` float64 outputs in their units. The pipeline may pass keyword data the
        policy declares it takes: ``groups (N,)`` int demonstration index of each row (policies
        with ``takes_groups = True``), and ``dX (Nd, d)``, ``dY (Nd, m)`` (NaN: no derivative of
        that output), ``derivative_dim`` (policies with ``takes_derivatives = True``).
        Raise :class:`~lfdkit.errors.DataError` for non-finite or mis-shaped data, and
        :class:`~lfdkit.errors.NumericalError` when the fit fails numerically.
    ``predict(Xs, full_cov=False) -> Prediction``:
        ``Xs (n*, d)`` (or a mapping input name -> values, encoded with ``input_schema``).
        Postconditions: ``mean``/``var`` of shape (n*, m), finite, ``var >= 0``; deterministic
        (the same ``Xs`` gives the same numbers). ``predict`` before ``fit`` is a
        ``RuntimeError``; inputs of the wrong width are a :class:`~lfdkit.errors.DataError`
        (:class:`lfdkit.inputs.InputError`).
    ``save(directory) -> Path``:
        writes ``directory/policy.json`` and ``directory/arrays.npz`` (use
        :func:`lfdkit.persist.write_policy`; never pickle) such that
        ``lfdkit.load_policy(directory)`` returns a policy whose ``predict`` gives *bit for bit*
        the same mean and variance. The ``policy`` entry of ``policy.json`` is the policy's
        task-file mapping (``to_spec()``), which ``lfdkit.build("policy", .)`` accepts; its
        ``load_state(meta, arrays, build_kernel)`` then restores the fitted state.
    ``load(directory)`` (classmethod): the policy saved there (through ``lfdkit.load_policy``);
        a missing, incomplete or inconsistent folder is a :class:`~lfdkit.errors.DataError`
        naming the file.
    ``input_dim`` / ``output_dim``: d and m once fitted (0 before).
    ``input_schema``: set by the pipeline after ``fit`` (typed inputs); ``save`` writes it.
    ``takes_groups`` / ``takes_derivatives``: class attributes declaring which keyword data
    ``fit`` takes (both ``False`` for a plain ``fit(X, Y)``); the pipeline reads them, it never
    inspects signatures. ``predicts_variance``: ``False`` for a deterministic policy (its
    ``var`` is then not a predictive variance, and the variance metrics are not computed).
    ``native_via_points``: ``True`` for a policy with its own via-point rule (a movement
    primitive: ProMP conditioning, KMP's extended reference); the ``via_points`` adaptation then
    calls ``with_via_points(inputs (M, d), outputs (M, m), variance (M, m)) -> Policy`` (a new
    policy, the given one unchanged; it saves and reloads as its own type) instead of
    conditioning the policy's joint predictive. ``False`` (the GP policies): the operator
    conditions ``predict(..., full_cov=True)``.

    Contract: :func:`lfdkit.testing.check_policy`.
    """

    input_schema: Any
    takes_groups: bool
    takes_derivatives: bool
    predicts_variance: bool
    native_via_points: bool

    def fit(self, X: np.ndarray, Y: np.ndarray, **data: Any) -> "Policy": ...

    def predict(self, Xs: Any, full_cov: bool = False) -> Prediction: ...

    def save(self, directory: PathLike) -> Path: ...

    @property
    def input_dim(self) -> int: ...

    @property
    def output_dim(self) -> int: ...


# ------------------------------------------------------------------------- interface
@runtime_checkable
class Interface(Protocol):
    """A demonstration source (kind ``interface``): files, a device, a dataset, a simulator.

    ``load(rng=None, base_dir=None) -> list[Demonstration]``:
        ``rng`` is the task's ``numpy.random.Generator`` (synthetic sources draw from it;
        recorded data ignores it; ``None``: a fresh default generator). ``base_dir`` is the
        folder relative paths are resolved against (the pipeline passes the task file's folder;
        ``None``: the current directory). Both are always passed by keyword.

    Postconditions: at least one demonstration; each a valid
    :class:`~lfdkit.data.demonstration.Demonstration` (``validate()`` passes: strictly
    increasing time ``t`` in seconds, every channel (T,) or (T, k) finite float64, in the units
    stated in ``units``); unique names; the same files and ``rng`` give the same demonstrations.
    Nothing on disk is written or changed.

    Errors: a file that is missing, unreadable or malformed, or lacks a channel, is a
    :class:`~lfdkit.errors.DataError` naming the file (and the channel / line); never a bare
    ``KeyError``/``FileNotFoundError``. Contract: :func:`lfdkit.testing.check_interface`.
    """

    def load(self, rng: np.random.Generator | None = None,
             base_dir: PathLike | None = None) -> "list[Demonstration]": ...


# --------------------------------------------------------------------------- aligner
@runtime_checkable
class Alignment(Protocol):
    """What an aligner's optional ``fit`` returns: the fitted alignment of the training
    demonstrations.

    ``demos``: the aligned demonstrations (as :meth:`Aligner.align` returns them).
    Optional, for ``evaluate.test_alignment: causal``: ``causal_phase(demo, template=None) ->
    (T,)`` phase in [0, 1] of each sample of a *new* demonstration from the samples before it,
    ``reference_t (T_ref,)`` the reference's time stamps (s), ``channels``; and ``info() ->
    dict`` (JSON-compatible) for ``report.json``.
    """

    demos: "list[Demonstration]"


@runtime_checkable
class Aligner(Protocol):
    """Temporal alignment of demonstrations onto a common phase (kind ``aligner``).

    ``align(demos, channels) -> list[Demonstration]``:
        ``demos``: the training demonstrations as recorded (held-out ones are never passed);
        ``channels``: the task's output channel names (the aligner may compare others it is
        configured with). Both are always passed by keyword.

    Postconditions: a *new* list with the same number of demonstrations in the same order and
    with the same names; the inputs are not modified; each output is a valid
    ``Demonstration`` whose ``phase`` is non-decreasing in [0, 1] (0 at the start, 1 at the
    end); every channel of the input is kept (resampled onto the new time stamps), so the
    task's outputs stay available; the original time of each sample may be kept in a channel
    ``source_time``.

    An aligner may also provide ``fit(demos, channels) -> Alignment`` (the pipeline prefers it:
    it keeps what is needed to place a new demonstration; see :class:`Alignment`).

    Errors: demonstrations that cannot be aligned (a channel missing, no admissible warping
    path, an empty list) are a :class:`~lfdkit.errors.DataError` naming the demonstration.
    Contract: :func:`lfdkit.testing.check_aligner`.
    """

    def align(self, demos: "Sequence[Demonstration]",
              channels: Sequence[str] | None = None) -> "list[Demonstration]": ...


# ------------------------------------------------------------------------ adaptation
@runtime_checkable
class Adaptation(Protocol):
    """A policy-adaptation operator (kind ``adaptation``): via-points, products, ...

    ``apply(policy, context=None) -> Policy``:
        ``policy``: a fitted :class:`Policy`; ``context``: the run's context (``None`` outside
        a run: the operator then needs nothing from it). Always passed by keyword.

    Postconditions: returns a *new* policy; the given one is not modified (its predictions are
    unchanged). The returned policy satisfies :class:`Policy` for ``predict`` (same input
    width, same outputs) and, to be saved as ``policy_adapted/``, its ``save(directory)`` writes
    the adapted state with ``lfdkit.plugin.write_adapted(directory, {"type": <the spec's type>,
    ...settings}, arrays, {"base": policy})``, and the adaptation's spec (an
    ``lfdkit.plugin.AdaptationSpec``) rebuilds it in its classmethod ``restore(saved, arrays,
    parts)``, so that ``lfdkit.load_policy(directory)`` reloads it bit for bit.

    Errors: settings that do not fit the policy (a via-point with the wrong number of inputs or
    outputs) are a :class:`~lfdkit.errors.DataError` / ``ValueError`` naming the setting.
    Contract: :func:`lfdkit.testing.check_adaptation`.
    """

    def apply(self, policy: Any, context: Any = None) -> Any: ...


# ----------------------------------------------------------------------- uncertainty
@runtime_checkable
class Uncertainty(Protocol):
    """A task-uncertainty (noise) model (kind ``uncertainty``), named in a policy's
    ``uncertainty:`` setting.

    ``make_policy(base) -> Policy``:
        ``base``: the unfitted GP policy the policy spec built (its kernel, noise and optimiser
        settings). Returns the policy to fit: ``base`` itself (homoscedastic) or a new policy
        that uses it (heteroscedastic). Postconditions: the result satisfies :class:`Policy`
        (fit, predict with ``var >= 0``, save/load bit for bit); ``base`` is not fitted here.
    ``to_spec() -> dict``: its task-file mapping (saved with the policy).

    Errors: as :class:`Policy`. Contract: :func:`lfdkit.testing.check_uncertainty`.
    """

    def make_policy(self, base: Any) -> Any: ...

    def to_spec(self) -> dict[str, Any]: ...


# --------------------------------------------------------------------------- backend
@runtime_checkable
class Backend(Protocol):
    """A robot or simulator that executes a policy (kind ``backend``).

    ``execute(policy, context) -> dict[str, float]``:
        ``policy``: the fitted (possibly adapted) :class:`Policy`; the backend queries it with
        ``policy.predict(X)`` on inputs laid out as ``context.inputs``. ``context``: an
        :class:`lfdkit.context.ExecutionContext` (``None`` outside a run): ``inputs`` the
        policy's input schema, ``outputs`` its output names (the columns of ``predict(X).mean``),
        ``attributes`` the demonstrations' common attributes (the task's constants, e.g. a
        target angle), ``seed``, ``rng``, ``progress`` (``note(text)`` or None), ``out_dir`` and
        ``files``: every file goes into the run folder through ``context.files.file(name)`` /
        ``context.files.folder(name)`` (registered, then written atomically) or, for a file
        the backend must write itself, ``context.files.claim(name)`` *before* writing it.

    Postconditions: returns a flat dict metric name -> finite number, bool or list of them
    (JSON-compatible; merged into ``report.json``'s ``metrics``); the policy is not modified;
    every file written is a claimed output.

    Errors: a policy whose outputs the robot cannot execute (missing outputs) is a
    ``ValueError``/:class:`~lfdkit.errors.DataError` naming them, raised before the robot moves.
    Contract: :func:`lfdkit.testing.check_backend`.
    """

    def execute(self, policy: Any, context: Any = None) -> Mapping[str, float]: ...


# ============================================================================
# Evaluation contracts (owned by A2): the evaluation ``Protocol`` and ``Metric``
# kinds go in this section. Keep the rest of the file above unchanged.
# ============================================================================


@runtime_checkable
class PredictiveDistribution(Protocol):
    """A :class:`Prediction` that is not Gaussian carries its own distribution (e.g. the
    Student-t predictive of the heteroscedastic policy, thesis 6.49): the built-in ``nlpd`` and
    ``coverage95`` metrics then use it instead of ``N(mean, var)``.

    ``logpdf(Y) -> (n*, m)``: log density of ``Y (n*, m)`` (output units) under each marginal.
    ``interval(level) -> (lo (n*, m), hi (n*, m))``: central ``level`` interval of each marginal.
    """

    def logpdf(self, Y: np.ndarray) -> np.ndarray: ...

    def interval(self, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]: ...


@runtime_checkable
class EvaluationProtocol(Protocol):
    """An evaluation protocol (kind ``protocol``; ``lfdkit.plugin.Protocol``), named by a task
    file's ``evaluate.protocol`` and registered with ``lfdkit_register_protocols``.

    Subclass it (the defaults below then apply) and return an instance from the hook::

        class LastOut(EvaluationProtocol):
            \"\"\"Fit on all demonstrations but the last one and score on it.\"\"\"
            name = "last_out"
            uses = frozenset({"metrics"})

            def run(self, context):
                ...

    Attributes:
        name: the registered name (``evaluate.protocol: last_out``); unique among protocols.
        uses: the ``evaluate`` settings it reads, any of ``test``, ``test_fraction``,
            ``stratify``, ``variants``, ``splits``, ``metrics``, ``test_alignment`` (default: none).
            ``lfdkit validate`` reports each other one a task file gives as ignored.
        options: the pydantic model (``extra="forbid"``) of its ``evaluate.options``; ``None``
            (default): it takes none, and every key is an error at validation. The validated
            options are ``lfdkit.evaluation.protocol_options(context)``.
        The class docstring is its description in ``docs/task-file.md``.

    ``run(context) -> None``:
        ``context`` is the run's context: ``context.task`` (validated task; ``evaluate`` its
        settings), ``context.raw`` (the demonstrations learnt from, as recorded, before any
        alignment), ``context.holdout`` (``evaluate.holdout`` demonstrations or None),
        ``context.policy`` (the learnt, possibly adapted, policy), ``context.fit_policy(data,
        spec=None)`` (a fresh policy fitted to ``data``, aligned with ``context.align(data)``
        first when the task aligns), ``context.test_design(test, alignment, policy)`` (``X, Y``
        of every recorded sample), ``context.seed`` and ``context.progress``.
        Postconditions: the scores are in ``context.metrics`` (name -> finite float, or a list
        of them per fold), JSON-compatible details in ``context.details``; no test
        demonstration is ever learnt from or aligned with; nothing is written to disk
        (``report.json`` holds what it records). Score predictions with the task's metrics
        through ``lfdkit.evaluation.score(name, Y, prediction)``.

    Errors: demonstrations that do not allow the protocol (too few, no held-out ones) are a
    :class:`~lfdkit.errors.DataError` naming the setting (``evaluate.holdout: ...``); an option
    the data cannot honour likewise (``evaluate.options.step: ...``). Any other exception is
    reported as a bug of the protocol (``evaluate: protocol 'last_out' (pkg 1.0) raised ...``).
    Contract: :func:`lfdkit.testing.check_protocol`.
    """

    name: str
    uses: frozenset[str] = frozenset()
    options: Any = None

    def run(self, context: Any) -> None: ...


@runtime_checkable
class Metric(Protocol):
    """A metric of a predictive distribution against true values (kind ``metric``), listed in a
    task file's ``evaluate.metrics`` and registered with ``lfdkit_register_metrics``.

    Subclass it (the defaults below then apply) and return an instance from the hook.

    Attributes:
        name: the registered name (``evaluate.metrics: [max_error]``); unique among metrics.
        unit: the unit of the metric of one output whose unit is ``u``, as a pattern:
            ``"{u}"`` (same unit as the output), ``"{u}^2"``, ``"1"`` (dimensionless), ...;
            ``None`` (default): unknown. ``report.json``'s ``details.metric_units`` uses it.
        The class docstring is its description.

    ``score(y_true, prediction) -> float``:
        ``y_true (n, m)`` float64 true outputs of ``n`` test samples, in the outputs' units;
        ``prediction`` a :class:`Prediction` at those samples (``mean``, ``var`` (n, m);
        it may also be a :class:`PredictiveDistribution`). Both are finite and ``var >= 0``
        (the core checks before calling). Returns one finite float aggregated over samples and
        outputs.
    ``per_output(y_true, prediction) -> (m,)``: the same metric of each output alone
        (float64, finite). Default: ``score`` of each output's column.

    Postconditions: deterministic; the arguments are not modified. Errors: a score that is not
    finite is reported by the core (``NumericalError``); raise
    :class:`~lfdkit.errors.NumericalError` for a degenerate prediction the metric cannot score.
    Contract: :func:`lfdkit.testing.check_metric`.
    """

    name: str
    unit: str | None = None
    #: which value is best, for ``lfdkit compare``: ``"min"`` (default; errors, NLPD), ``"max"``
    #: (R2), or a number the metric should be close to (95% coverage: ``0.95``)
    goal: str | float = "min"
    #: whether the metric scores the predictive variance (NLPD, coverage): it is not computed for
    #: a policy that declares ``predicts_variance = False`` (e.g. a DMP)
    needs_variance: bool = False

    def score(self, y_true: np.ndarray, prediction: Any) -> float: ...

    def per_output(self, y_true: np.ndarray, prediction: Any) -> np.ndarray:
        y = np.asarray(y_true, dtype=np.float64)
        y = y[:, None] if y.ndim == 1 else y
        mean, var = np.asarray(prediction.mean), np.asarray(prediction.var)
        mean = mean[:, None] if mean.ndim == 1 else mean
        var = var[:, None] if var.ndim == 1 else var
        return np.array([self.score(y[:, [j]], _Column(mean[:, [j]], var[:, [j]]))
                         for j in range(y.shape[1])], dtype=np.float64)


class _Column:
    """One output's marginals of a prediction (``Metric.per_output``'s default)."""

    def __init__(self, mean: np.ndarray, var: np.ndarray):
        self.mean = mean
        self.var = var
        self.latent_var = var
        self.noise_var = np.zeros_like(var)
        self.cov = self.latent_cov = self.white_var = None


@runtime_checkable
class FittingAligner(Aligner, Protocol):
    """An :class:`Aligner` that also provides ``fit(demos, channels) -> Alignment`` (keyword
    arguments as ``align``): the pipeline then uses ``fit`` (``Alignment.demos`` are the aligned
    demonstrations) and keeps the fitted alignment for the evaluation. Declared by having the
    method (``isinstance(aligner, FittingAligner)``)."""

    def fit(self, demos: "Sequence[Demonstration]",
            channels: Sequence[str] | None = None) -> Alignment: ...


@runtime_checkable
class DescribedAlignment(Alignment, Protocol):
    """An :class:`Alignment` with ``info() -> dict`` (JSON-compatible: the reference's name, ...),
    recorded in ``report.json`` as ``details.alignment``."""

    def info(self) -> dict[str, Any]: ...


@runtime_checkable
class CausalAlignment(Alignment, Protocol):
    """An :class:`Alignment` that can place a *new* demonstration on the common phase from the
    samples before each one (``evaluate.test_alignment: causal``).

    ``causal_phase(demo, template=None) -> (T,)``: phase in [0, 1] of each sample of ``demo``;
    ``template``: ``(phase (S,), mean (S, c))`` to match onto instead of the reference.
    ``reference_t (T_ref,)``: the reference's time stamps (s). ``channels``: the channels compared.
    """

    reference_t: np.ndarray
    channels: Any

    def causal_phase(self, demo: Any, template: Any = None) -> np.ndarray: ...


__all__ += ["PredictiveDistribution", "EvaluationProtocol", "Metric", "FittingAligner",
            "DescribedAlignment", "CausalAlignment"]
