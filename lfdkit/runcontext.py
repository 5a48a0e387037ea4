"""The run's state and the services the stages share: :class:`RunContext`.

Plumbing only. It lives apart from the stages (:mod:`lfdkit.pipeline`) so that the evaluation
protocols (:mod:`lfdkit.evaluation`) and the plots (:mod:`lfdkit.report.plots`), which take it,
do not import the pipeline that calls them (that import cycle went through ``RunContext``).
Components get narrower inputs: a backend an :class:`lfdkit.context.ExecutionContext`; every
output goes through :class:`lfdkit.context.RunOutputs` (:attr:`RunContext.outputs`).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np

from lfdkit import attribution
from lfdkit.context import ExecutionContext, RunOutputs, common_attributes
from lfdkit.contracts import CausalAlignment, FittingAligner
from lfdkit.data.demonstration import Dataset
from lfdkit.data.orientation import OrientationFrame
from lfdkit.errors import DataError, LfdkitError
from lfdkit.inputs import InputSchema
from lfdkit.report.progress import StageProgress

if TYPE_CHECKING:  # pragma: no cover
    from lfdkit.runfolder import RunFolder
    from lfdkit.spec.task import TaskSpec

#: every call into a component's code runs inside it (one line naming stage, kind, type and
#: package for whatever escapes it; see :mod:`lfdkit.attribution`)
component_errors = attribution.component_errors


@dataclass
class RunContext:
    """The run's state (task, demonstrations, alignment, policy, metrics, details) and the services
    the stages and the evaluation protocols share (design matrices, alignment, fitting). Backends
    get the narrow :meth:`execution_context` instead; every output goes through :attr:`outputs`."""

    task: TaskSpec
    out_dir: Path
    rng: np.random.Generator
    progress: StageProgress
    seed: int
    dataset: Dataset | None = None  #: the demonstrations learnt from (after alignment)
    holdout: Dataset | None = None  #: held-out demonstrations (``evaluate.holdout``), never learnt from nor aligned
    raw: Dataset | None = None  #: the demonstrations learnt from, as recorded (before alignment)
    alignment: Any = None  #: the alignment fitted on ``raw`` (``aligner.fit``), None without ``align``
    policy: Any = None
    metrics: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)  #: larger per-stage results for report.json
    #: this run's outputs, relative to out_dir (the folder's list once prepared; read it, add through ``outputs``)
    artifacts: list[str] = field(default_factory=list)
    cache: dict[str, Any] = field(default_factory=dict)  #: in-memory results for plots (not in report)
    folder: RunFolder | None = None  #: the output folder, once prepared (:func:`_prepare_out`)
    #: runs the evaluation's independent jobs (folds, splits, variants: :mod:`lfdkit.executors`);
    #: None: one after another in this process
    executor: Any = None

    @property
    def outputs(self) -> RunOutputs:
        """The run's outputs (:class:`lfdkit.context.RunOutputs`, the one output API): every name
        registered in the folder's marker before it is written. Only once the folder is prepared."""
        if self.folder is None:
            raise LfdkitError("the output folder is not prepared yet")
        return RunOutputs(self.folder)

    def add_artifact(self, name: str) -> str:
        """Claim ``name`` (relative to ``out_dir``; a folder ends with ``/``) before a component
        writes it itself (:meth:`RunOutputs.claim`). Prefer :meth:`output_file` / :meth:`output_dir`."""
        self.outputs.claim(name)
        return name

    @contextmanager
    def output_file(self, name: str) -> Iterator[Path]:
        """A path to write the output file ``name`` (top level of ``out_dir``) to: a fresh
        temporary file, registered first and moved to ``name`` only when the block ends without
        error (:meth:`RunOutputs.file`)."""
        with self.outputs.file(name) as path:
            yield path

    @contextmanager
    def output_dir(self, name: str) -> Iterator[Path]:
        """A fresh folder to write the output folder ``name`` (``policy/``) into, registered first
        and moved into place only when the block ends without error (:meth:`RunOutputs.folder`)."""
        with self.outputs.folder(name) as path:
            yield path

    def execution_context(self) -> ExecutionContext:
        """What the backend gets (:class:`lfdkit.context.ExecutionContext`): the policy's inputs
        and outputs, the demonstrations' common attributes, seed, rng, outputs, progress."""
        return ExecutionContext(inputs=self.schema, outputs=tuple(self.task.outputs), files=self.outputs,
                                attributes=common_attributes(self.raw if self.raw is not None else self.dataset),
                                seed=self.seed, rng=self.rng, progress=self.progress,
                                base_dir=self.task.base_dir)

    @property
    def input_names(self) -> list[str]:
        return [v.name for v in self.task.inputs]

    @property
    def levels(self) -> dict[str, list[str]]:
        return {v.name: list(v.levels) for v in self.task.inputs if v.levels}

    @property
    def schema(self) -> InputSchema:
        """The typed inputs of the task (column layout of the design matrix)."""
        return InputSchema.from_specs(self.task.inputs)

    def design(self, data: Dataset) -> tuple[np.ndarray, np.ndarray]:
        """``X (N, D)``, ``Y (N, m)`` of ``data`` for this task's inputs and outputs."""
        return self.schema.design(data, self.task.outputs)

    def align(self, data: Dataset) -> tuple[Dataset, Any]:
        """``data`` (training demonstrations, as recorded) aligned by the task's aligner, and the
        fitted alignment (``aligner.fit(demos, channels)``; None for an aligner with ``align``
        only, or a task without ``align``). Nothing but ``data`` is seen by the aligner."""
        spec = self.task.align
        if spec is None:
            return data, None
        with component_errors("align", "aligner", spec.type):
            aligner = spec.build()
        demos, channels = list(data), list(self.task.outputs)
        with component_errors("align", "aligner", spec.type):
            if isinstance(aligner, FittingAligner):  # declared: it also places new demonstrations
                fitted = aligner.fit(demos=demos, channels=channels)
                aligned = fitted.demos
            else:
                fitted, aligned = None, aligner.align(demos=demos, channels=channels)
        return (aligned if isinstance(aligned, Dataset) else Dataset(aligned)), fitted

    def test_design(self, test: Dataset, alignment: Any = None, policy: Any = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``X (N, D)``, ``Y (N, m)`` of every recorded sample of the test demonstrations ``test``
        (never aligned as a whole): at their own phase (``evaluate.test_alignment: own_phase``)
        or at the causal phase estimate of ``alignment`` (``causal``: each sample placed from the
        samples before it, :meth:`~lfdkit.alignment.align.DTWAlignment.causal_phase`), matched onto
        ``policy``'s mean for the demonstration's task inputs where :meth:`causal_template` gives
        one, else onto the fold's reference demonstration."""
        frame = getattr(policy if policy is not None else self.policy, "orientation_frame", None)
        test = test if frame is None else frame.apply(test)  # tangent channels at the fold's reference
        X, Y = self.design(test)
        if self.task.align is None or self.task.evaluate.test_alignment != "causal":
            return X, Y
        if not isinstance(alignment, CausalAlignment):
            raise LfdkitError(f"evaluate.test_alignment: causal needs an aligner that can place a new "
                              f"demonstration (fit(...).causal_phase); '{self.task.align.type}' cannot; "
                              "use test_alignment: own_phase")
        names = self.schema.column_names()
        rows = np.cumsum([0, *(len(d) for d in test)])
        for k, d in enumerate(test):
            block = slice(rows[k], rows[k + 1])
            template = self.causal_template(X[block], alignment, policy)
            with component_errors("evaluate", "aligner", self.task.align.type):
                s = np.asarray(alignment.causal_phase(d, template) if template is not None
                               else alignment.causal_phase(d), dtype=np.float64)
            t_ref = alignment.reference_t
            for col, value in (("phase", s), ("t", t_ref[0] + s * (t_ref[-1] - t_ref[0]))):
                if col in names:
                    X[block, names.index(col)] = value
        return X, Y

    def causal_template(self, X: np.ndarray, alignment: Any, policy: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """``(phase (S,), mean (S, c))``: ``policy``'s mean along the common phase grid at the task
        inputs of one test demonstration (its rows ``X``), in the alignment's channels; None where
        that is not defined (no policy, no ``phase`` input, inputs other than the phase that vary
        along the demonstration, or alignment channels that are not outputs)."""
        names = self.schema.column_names()
        channels = list(getattr(alignment, "channels", []) or [])
        grid = getattr(getattr(alignment, "result", None), "phase", None)
        if (policy is None or grid is None or "phase" not in names or not channels
                or not set(channels) <= set(self.task.outputs)):
            return None
        col = names.index("phase")
        others = [j for j in range(X.shape[1]) if j != col]
        if others and not np.all(X[:, others] == X[0, others]):
            return None
        Xg = np.repeat(X[:1], len(grid), axis=0)
        Xg[:, col] = grid
        mean = np.asarray(policy.predict(Xg).mean)
        return np.asarray(grid, dtype=np.float64), mean[:, [self.task.outputs.index(c) for c in channels]]

    def training_set(self, data: Dataset) -> Dataset:
        """``data`` as used for learning: with the task's ``resample: n``, each demonstration cut
        to n evenly spaced samples; one with n or fewer samples keeps its own (resampling never
        invents samples between the recorded ones)."""
        n = self.task.resample
        return data.map(lambda d: d.resample(n) if len(d) > n else d) if n else data

    def new_policy(self, spec: Any = None) -> Any:
        """A fresh, unfitted policy built from ``spec`` (default: the task's policy spec)."""
        spec = spec if spec is not None else self.task.policy
        with component_errors("learn", "policy", spec.type):
            return spec.build()

    def fit_policy(self, data: Dataset, spec: Any = None) -> Any:
        """A policy built from ``spec`` (default: the task's) and fitted to ``data``."""
        frame = self.orientation_frame(data)
        train = self.training_set(data if frame is None else frame.apply(data))
        X, Y = self.design(train)
        policy = self.new_policy(spec)
        name = (spec or self.task.policy).type
        with component_errors("learn", "policy", name):  # declared (lfdkit.contracts.Policy)
            takes_groups, takes_derivatives = bool(policy.takes_groups), bool(policy.takes_derivatives)
        extra = {"groups": train.groups()} if takes_groups else {}
        if self.task.derivatives is None:
            with component_errors("learn", "policy", name):
                policy.fit(X, Y, **extra)
        else:
            dX, dY, dim = self.derivative_data(train)
            if not takes_derivatives:
                raise LfdkitError(
                    f"policy '{name}' does not take derivative observations; "
                    "use a policy that does (e.g. gp_derivative) or remove 'derivatives'"
                )
            with component_errors("learn", "policy", name):
                policy.fit(X, Y, dY=dY, dX=dX, derivative_dim=dim, **extra)
        policy.input_schema = self.schema
        if frame is not None:
            policy.orientation_frame = frame
        return policy

    def orientation_frame(self, data: Dataset) -> OrientationFrame | None:
        """The reference rotations of the task's ``orientation_outputs`` fitted on ``data`` (the
        training demonstrations only; docs/orientation.md), None without orientation outputs."""
        if not self.task.orientation_outputs:
            return None
        return OrientationFrame.fit(data, self.task.outputs, self.task.orientation_outputs)

    def derivative_data(self, data: Dataset) -> tuple[np.ndarray, np.ndarray, int]:
        """``dX (Nd, D)``, ``dY (Nd, m)`` (NaN for outputs without a derivative channel) and the
        design column the derivatives refer to, from the task's ``derivatives`` section."""
        from lfdkit.gp.derivatives import time_to_input_derivative

        spec = self.task.derivatives
        dim = self.schema.slices()[spec.wrt].start
        rows_x, rows_y = [], []
        for d in data:
            X, _ = self.design(Dataset([d]))
            t_src = d.channels.get("source_time", d.t)
            dY = np.full((len(d), len(self.task.outputs)), np.nan)
            for j, out in enumerate(self.task.outputs):
                if out in spec.channels:
                    ch = spec.channels[out]
                    if ch not in d.channels:
                        raise DataError(f"derivatives: demonstration {d.name!r} has no channel {ch!r}")
                    dY[:, j] = time_to_input_derivative(d.channels[ch], t_src, X[:, dim],
                                                        demonstration=d.name, input_name=spec.wrt)
            rows_x.append(X[:: spec.every])
            rows_y.append(dY[:: spec.every])
        return np.concatenate(rows_x), np.concatenate(rows_y), dim
