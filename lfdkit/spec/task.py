"""The task-file model: what a ``tasks/*.yaml`` file may hold.

Component fields (``demonstrations``, ``align``, ``policy``, ``adapt``,
``execute``) accept any registered component of their kind; the union is
assembled from the registry when the schema is first built.
"""

from __future__ import annotations

from pathlib import Path
import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.types import NonNegativeInt, OpenUnitFloat, PositiveInt, level_text

#: Upper bounds that keep a typo from exhausting the memory (a dense GP on 10^5 samples per
#: demonstration is already far beyond what fits).
MAX_RESAMPLE = 100_000
MAX_DPI = 1200

#: A task name is the default output folder ``runs/<name>``: one plain path component.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", defer_build=True)


class VariableSpec(_Strict):
    """One typed policy input variable."""

    name: str = Field(description="channel or attribute of the demonstrations, or 'phase'")
    type: Literal["real", "integer", "categorical", "se3"] = Field(
        "real", description="variable type; decides which kernels make sense on it. An se3 input NAME reads "
                            "six channels of the demonstrations: NAME_rx, NAME_ry, NAME_rz (axis-angle, rad) "
                            "and NAME_x, NAME_y, NAME_z (translation)"
    )
    levels: list[str] | None = Field(
        None, description="categorical only: the categories, in the order used as codes 0, 1, ... "
                          "(numbers are read as their text: [1, 2] means ['1', '2'])"
    )

    @field_validator("levels", mode="before")
    @classmethod
    def _numbers_as_text(cls, value: Any) -> Any:
        return [level_text(v) for v in value] if isinstance(value, list) else value

    @field_validator("levels")
    @classmethod
    def _distinct_levels(cls, levels: list[str] | None) -> list[str] | None:
        for i, level in enumerate(levels or []):
            if level in levels[:i]:
                raise ValueError(f"level {level!r} is listed twice; each category needs one code")
        return levels


AttrValue = str | int | float


class SplitSpec(_Strict):
    """A train/test split by demonstration attributes (a demonstration is in a part when every
    listed attribute has one of the listed values)."""

    train: dict[str, list[AttrValue]] = Field(description="attribute -> accepted values for training")
    test: dict[str, list[AttrValue]] = Field(description="attribute -> accepted values for testing")


class VariantSpec(_Strict):
    """Another policy evaluated with the same protocol, for side-by-side comparisons."""

    policy: Component("policy") = Field(description="the policy of this variant")  # type: ignore[valid-type]


class DerivativesSpec(_Strict):
    """Derivative observations: velocity channels of the demonstrations as training data.

    Each listed output's time-derivative channel is converted to a derivative with respect to
    the input ``wrt`` by the chain rule (``dy/du = dy/dt * dt/du`` along each demonstration, with
    the recording time ``source_time`` when the demonstrations were aligned).
    """

    channels: dict[str, str] = Field(description="output -> channel holding its time derivative, e.g. {x: dx}")
    wrt: str = Field("phase", description="input variable the derivatives refer to")
    every: int = Field(1, ge=1, strict=True, description="use every k-th sample's derivative")


class OrientationOutputSpec(_Strict):
    """A rotation output recorded as four quaternion channels, learnt in the tangent space of a
    reference rotation (the Karcher mean of the training demonstrations, refitted per evaluation
    fold) and mapped back with the exponential map, so predictions are exact rotations
    (docs/orientation.md). List its derived channels NAME_tx, NAME_ty, NAME_tz (rad) in
    ``outputs``; the quaternion channels themselves are not outputs."""

    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$",
                      description="orientation name; its tangent outputs are NAME_tx, NAME_ty, NAME_tz (rad)")
    quaternion: list[str] = Field(min_length=4, max_length=4,
                                  description="the four quaternion channels, (x, y, z, w) unless scalar_first; "
                                              "q and -q are the same rotation (either sign may be recorded)")
    scalar_first: bool = Field(False, description="the channels are (w, x, y, z)")


def _orientation_problems(task: TaskSpec) -> list[tuple[tuple[Any, ...], str]]:
    """Cross-field problems of ``task.orientation_outputs`` (location, message)."""
    from lfdkit.data.orientation import tangent_channels

    problems: list[tuple[tuple[Any, ...], str]] = []
    seen: set[str] = set()
    for i, o in enumerate(task.orientation_outputs):
        loc = ("orientation_outputs", i)
        if o.name in seen:
            problems.append(((*loc, "name"), f"orientation {o.name!r} is declared twice"))
        seen.add(o.name)
        lacking = [c for c in tangent_channels(o.name) if c not in task.outputs]
        if lacking:
            problems.append(((*loc, "name"), f"list its tangent channels {', '.join(tangent_channels(o.name))} in "
                                             f"outputs (missing {', '.join(lacking)})"))
        if len(set(o.quaternion)) != 4:
            problems.append(((*loc, "quaternion"), "the four quaternion channels must be distinct"))
        both = [c for c in o.quaternion if c in task.outputs]
        if both:
            problems.append(((*loc, "quaternion"), f"{', '.join(both)} would be learnt independently as well; "
                                                   "remove the quaternion channels from outputs"))
        if task.derivatives is not None and set(task.derivatives.channels) & set(tangent_channels(o.name)):
            problems.append(((*loc, "name"), "derivative observations of tangent channels are not supported"))
    if task.orientation_outputs and task.align is not None:
        problems.append((("orientation_outputs",), "orientation outputs cannot be aligned yet (the aligners "
                         "compare channels, not rotations); remove 'align' or learn the quaternion channels"))
    if task.orientation_outputs and task.adapt:
        problems.append((("orientation_outputs",), "orientation outputs cannot be adapted yet (via-points are "
                         "given per channel, not as rotations); remove 'adapt'"))
    return problems


class EvaluateSpec(_Strict):
    """How the learnt policy is measured.

    The protocol measures the task's policy (metrics ``rmse``, ``r2``, ..., each also per
    output as ``<metric>[<output>]``, units in ``details.metric_units``); each named split fits
    the task's policy on its train part and tests on its test part (``<split>.<metric>``);
    each variant is measured on exactly the same folds and splits (``<variant>.<metric>``,
    ``<variant>.<split>.<metric>``). ``train_test`` with ``splits`` and none of ``test``,
    ``test_fraction``, ``stratify`` runs the named splits only. With ``align``, the alignment
    is fitted on the training demonstrations of each fold only and every recorded sample of the
    test demonstrations is scored (``test_alignment``). Settings the protocol does not use are
    refused (``protocol: none`` uses none of them).
    """

    protocol: str = Field(
        "leave_one_out",
        description="leave_one_out: refit without each demonstration in turn and test on it; "
        "train_test: test on the demonstrations named in 'test' (or a random 'test_fraction'); "
        "none: skip (no other evaluate setting but holdout may then be given); plugins and built-ins may "
        "add others (see below)",
    )
    metrics: list[str] = Field(
        ["rmse", "r2", "nlpd", "coverage95"], description="metric names (see docs/task-file.md)"
    )
    test: list[str] | None = Field(None, description="train_test: names of the test demonstrations")
    test_fraction: OpenUnitFloat = Field(
        0.5, description="train_test without 'test': fraction held out at random (0 would test nothing, "
                         "1 would learn from nothing)")
    stratify: list[str] | None = Field(
        None, description="train_test with test_fraction: attributes to stratify the random split by"
    )
    variants: dict[str, VariantSpec] = Field(
        default_factory=dict, description="named alternative policies measured on the same folds and named "
        "splits as the task's policy (<variant>.<metric>, <variant>.<split>.<metric>)"
    )
    splits: dict[str, SplitSpec] = Field(
        default_factory=dict, description="named train/test splits by attribute values, e.g. interpolation; "
        "each is run for the task's policy and for every variant"
    )
    holdout: dict[str, list[AttrValue]] | None = Field(
        None,
        description="attribute -> values: matching demonstrations are never learnt from nor aligned; they "
        "are the test executions of protocols such as online_adaptation",
    )
    test_alignment: Literal["own_phase", "causal"] = Field(
        "own_phase",
        description="with align: how a test demonstration (never part of the alignment, which is fitted on "
        "each fold's training demonstrations) is placed on the common phase: own_phase (its own recorded "
        "phase) or causal (each sample at the phase that open-end DTW of the samples before it onto the "
        "reference gives, as a robot could estimate it online)",
    )
    options: dict[str, AttrValue | list[AttrValue]] = Field(
        default_factory=dict, description="settings of protocols that need them (see the protocol's docs; "
        "keys a protocol does not take are errors)"
    )

    def check(self, protocols: dict[str, Any]) -> list[tuple[tuple[Any, ...], str]]:
        """Settings the chosen protocol would ignore or cannot use, as (location, message) pairs.

        ``protocols``: name -> registered protocol (:class:`lfdkit.contracts.EvaluationProtocol`),
        which declares the settings it reads (``uses``) and its ``options`` model.
        """
        problems: list[tuple[tuple[Any, ...], str]] = []
        fn = protocols.get(self.protocol)
        if fn is None and self.protocol != "none":
            return problems
        uses = frozenset() if fn is None else frozenset(fn.uses)  # declared by every protocol
        for key in _CHECKED:
            value = getattr(self, key)
            given = key in self.model_fields_set and value is not None and value != {} and value != []
            if given and key not in uses and self.protocol == "none":
                problems.append((("evaluate", key), f"protocol 'none' runs no evaluation, so {key!r} "
                                 "would be ignored; remove it or choose a protocol"
                                 f"{_where_used(key, protocols)}"))
            elif given and key not in uses:
                problems.append((("evaluate", key),
                                 f"protocol {self.protocol!r} does not use {key!r}; remove it (it would "
                                 f"be ignored){_where_used(key, protocols)}"))
        if "test" in uses and self.test is not None:
            for key in ("test_fraction", "stratify"):
                if key in self.model_fields_set and getattr(self, key) is not None:
                    problems.append((("evaluate", key),
                                     f"{key!r} is for a random split; 'test' already names the test "
                                     "demonstrations, so it would be ignored"))
        from lfdkit.evaluation import option_problems

        if self.protocol == "none" and self.options:
            problems.append((("evaluate", "options"), "protocol 'none' runs no evaluation, so 'options' would "
                             "be ignored; remove it or choose a protocol"))
        problems += option_problems(self.protocol, self.options, protocols)
        for name, split in self.splits.items():
            problems += _split_overlap(name, split)
        return problems


#: ``evaluate`` settings a protocol must declare (``uses``) to be given them.
_CHECKED = ("test", "test_fraction", "stratify", "variants", "splits", "metrics", "test_alignment")


def _where_used(key: str, protocols: dict[str, Any]) -> str:
    users = sorted(n for n, fn in protocols.items() if key in fn.uses)
    return f"; protocols that use it: {', '.join(users)}" if users else ""


def _split_overlap(name: str, split: SplitSpec) -> list[tuple[tuple[Any, ...], str]]:
    """A split whose train and test selectors select the same kind of demonstrations: when both
    name the same attributes and share a value of each, those demonstrations are in both parts."""
    if set(split.train) != set(split.test):
        return []  # different attributes: an overlap depends on the data (checked when run)
    shared = {k: [v for v in split.test[k] if v in split.train[k]] for k in split.test}
    if all(shared.values()):
        both = ", ".join(f"{k} in {v}" for k, v in shared.items())
        return [(("evaluate", "splits", name, "test"),
                 f"demonstrations with {both} would be in both the train and the test part; a test "
                 "demonstration must not be learnt from")]
    return []


class ReportSpec(_Strict):
    """What the report stage writes besides report.json."""

    plots: bool = Field(True, description="write PNG plots into the output folder")
    dpi: PositiveInt = Field(110, le=MAX_DPI, description="resolution of the PNG plots")
    html: bool = Field(True, description="write report.html: one self-contained page (metrics, plots, "
                       "robot animation, the task) that opens offline in a browser")


class TaskSpec(_Strict):
    """A complete task: demonstrations -> alignment -> policy -> adaptation -> robot -> evaluation."""

    name: str = Field(description="task name, copied into report.json; the default output folder is "
                                  "runs/<name>, so letters, digits, '-', '_' and '.' only (not first)")
    description: str = Field("", description="free text")
    seed: NonNegativeInt = Field(0, description="seed of every random choice (overridden by --seed)")
    inputs: list[VariableSpec] = Field(
        default_factory=lambda: [VariableSpec(name="phase")], min_length=1,
        description="policy input variables; 'phase' is the normalised time s = (t - t0)/(t_end - t0)",
    )
    outputs: list[str] = Field(min_length=1, description="channels the policy predicts, e.g. [x, y]")
    demonstrations: Component("interface") = Field(description="where demonstrations come from")  # type: ignore[valid-type]
    resample: int | None = Field(
        None, strict=True, ge=2, le=MAX_RESAMPLE,
        description="cut each training demonstration to this many evenly spaced samples before learning "
                    "(one with fewer samples keeps its own: no samples are invented)"
    )
    derivatives: DerivativesSpec | None = Field(
        None, description="train on derivative observations too (policies that accept them, e.g. gp_derivative)"
    )
    align: Component("aligner") | None = Field(None, description="temporal alignment of the demonstrations")  # type: ignore[valid-type]
    policy: Component("policy") = Field(description="the policy model")  # type: ignore[valid-type]
    adapt: list[Component("adaptation")] = Field(  # type: ignore[valid-type]
        default_factory=list, description="adaptation operators applied in order to the learnt policy"
    )
    execute: Component("backend") | None = Field(None, description="robot backend that executes the policy")  # type: ignore[valid-type]
    orientation_outputs: list[OrientationOutputSpec] = Field(
        default_factory=list, description="rotations recorded as quaternion channels, learnt as tangent outputs "
                                          "NAME_tx, NAME_ty, NAME_tz at the training mean (docs/orientation.md)"
    )
    evaluate: EvaluateSpec = Field(default_factory=EvaluateSpec, description="evaluation of the policy")
    report: ReportSpec = Field(default_factory=ReportSpec, description="plots and report options")

    _source_path: Path | None = PrivateAttr(None)
    #: the formatted lines of :meth:`warnings` (``FILE:LINE:COL: field: warning: ...``), set by
    #: ``load_task_file``
    _warning_lines: list[str] = PrivateAttr(default_factory=list)
    _source: Any = PrivateAttr(None)  #: the parsed task file (lfdkit.spec.yamlsource.YamlSource), for positions

    @field_validator("name")
    @classmethod
    def _plain_name(cls, name: str) -> str:
        if not NAME_PATTERN.match(name) or len(name) > 100:
            raise ValueError(
                f"{name!r} is not a usable task name: it is the default output folder runs/<name>, so use "
                "1 to 100 letters, digits, '-', '_' and '.' (not first), e.g. 'door-opening'"
            )
        return name

    @model_validator(mode="before")
    @classmethod
    def _input_names_to_columns(cls, data: Any) -> Any:
        """Kernels may name task inputs in ``active_dims`` (``[phase]``); replace them by columns.

        An unknown name is left in place, so that it is reported at its own line as not a column.
        """
        if not isinstance(data, dict) or not isinstance(data.get("inputs", []), list):
            return data
        from lfdkit.spec.input_names import resolve_input_names

        inputs = data.get("inputs") or [{"name": "phase"}]
        if not all(isinstance(v, dict) and isinstance(v.get("name"), str) for v in inputs):
            return data

        def resolve(mapping: Any) -> Any:
            try:
                return resolve_input_names(mapping, inputs, strict=False)
            except (ValueError, TypeError, KeyError):  # malformed input list: reported by validation
                return mapping

        data = dict(data)
        if "policy" in data:
            data["policy"] = resolve(data["policy"])
        evaluate = data.get("evaluate")
        if isinstance(evaluate, dict) and isinstance(evaluate.get("variants"), dict):
            evaluate = dict(evaluate)
            evaluate["variants"] = {k: (dict(v, policy=resolve(v["policy"])) if isinstance(v, dict) and "policy" in v else v)
                                    for k, v in evaluate["variants"].items()}
            data["evaluate"] = evaluate
        return data

    @property
    def base_dir(self) -> Path:
        """Folder relative paths in the task are resolved against (the task file's folder)."""
        return self._source_path.parent if self._source_path else Path.cwd()

    def warnings(self) -> list[tuple[tuple[Any, ...], str]]:
        """What is valid but probably not what was meant, as (location, message) pairs: an
        adaptation's optional ``task_warnings(task, position) -> [(loc, message)]`` (loc relative
        to ``adapt[position]``), e.g. via-points that can only make a one-sample spike."""
        found: list[tuple[tuple[Any, ...], str]] = []
        for i, spec in enumerate(self.adapt):  # declared with a default by ComponentSpec
            found += [(("adapt", i, *loc), msg) for loc, msg in spec.task_warnings(self, i)]
        return found

    def check(self) -> list[tuple[tuple[Any, ...], str]]:
        """Cross-field problems as (location, message) pairs."""
        from lfdkit.evaluation import protocols
        from lfdkit.registry import get_registry

        registry = get_registry()  # protocols and metrics are registered kinds (their hooks)
        PROTOCOLS = protocols()
        problems: list[tuple[tuple[Any, ...], str]] = []
        if self.evaluate.protocol != "none" and self.evaluate.protocol not in PROTOCOLS:
            known = ", ".join(sorted([*PROTOCOLS, "none"]))
            clash = registry.conflict_message("protocol", self.evaluate.protocol)
            problems.append((("evaluate", "protocol"),
                             clash or f"unknown protocol {self.evaluate.protocol!r}; known: {known}"))
        for i, name in enumerate(self.evaluate.metrics):
            if name not in registry.entries["metric"]:
                known = ", ".join(registry.names("metric"))
                problems.append((("evaluate", "metrics", i),
                                 registry.conflict_message("metric", name) or f"unknown metric {name!r}; known: {known}"))
        seen: dict[str, int] = {}
        for i, var in enumerate(self.inputs):
            if var.name in seen:
                problems.append((("inputs", i, "name"),
                                 f"input {var.name!r} is already given as inputs[{seen[var.name]}]; "
                                 "input names must be unique"))
            seen.setdefault(var.name, i)
            if var.type == "categorical" and not var.levels:
                problems.append((("inputs", i, "levels"), "a categorical input needs its levels"))
            elif var.type != "categorical" and var.levels is not None:
                problems.append((("inputs", i, "levels"),
                                 f"levels are for categorical inputs only; this input is {var.type} "
                                 "(remove 'levels' or set type: categorical)"))
        if self.derivatives is not None:
            for out in self.derivatives.channels:
                if out not in self.outputs:
                    problems.append((("derivatives", "channels", out), f"{out!r} is not one of the outputs {self.outputs}"))
            if self.derivatives.wrt not in [v.name for v in self.inputs]:
                problems.append((("derivatives", "wrt"), f"{self.derivatives.wrt!r} is not one of the inputs"))
        if len(set(self.outputs)) != len(self.outputs):
            problems.append((("outputs",), "output names must be unique"))
        if self.evaluate.protocol == "train_test" and self.evaluate.test is not None and not self.evaluate.test:
            problems.append((("evaluate", "test"), "empty list of test demonstrations"))
        problems += self.evaluate.check(PROTOCOLS)
        problems += _orientation_problems(self)
        if (self.align is None and "test_alignment" in self.evaluate.model_fields_set
                and self.evaluate.test_alignment == "causal"):
            problems.append((("evaluate", "test_alignment"), "causal places test demonstrations on the phase of "
                             "an alignment; this task has no 'align' section (without one, test "
                             "demonstrations are at their own phase)"))
        # the kernels, sizes and components are checked against the inputs and outputs, so only
        # when those are sound (whatever else is wrong, so that one pass reports everything)
        if not any(loc[:1] in (("inputs",), ("outputs",)) for loc, _ in problems):
            from lfdkit.spec.kernelcheck import kernel_problems

            problems += kernel_problems(self.policy, self.inputs, outputs=self.outputs, adapt=self.adapt)
            # components that depend on the rest of the task (e.g. a backend that needs certain
            # outputs) say so through an optional ``task_problems(task) -> [(loc, message)]``,
            # with loc relative to their own section
            for section, spec in (("execute", self.execute), ("align", self.align),
                                  ("demonstrations", self.demonstrations)):
                if isinstance(spec, ComponentSpec):  # task_problems: declared with a default
                    problems += [((section, *loc), msg) for loc, msg in spec.task_problems(self)]
            for i, spec in enumerate(self.adapt):
                problems += [(("adapt", i, *loc), msg) for loc, msg in spec.task_problems(self)]
            if self.derivatives is not None:
                from lfdkit.spec.kernelcheck import derivative_problems

                problems += derivative_problems(self.policy, self.inputs, self.derivatives.wrt)
            for name, variant in self.evaluate.variants.items():
                if variant.policy is not None:
                    problems += kernel_problems(variant.policy, self.inputs, ("evaluate", "variants", name, "policy"),
                                                outputs=self.outputs)
        return problems
