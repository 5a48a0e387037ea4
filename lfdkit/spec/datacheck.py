"""``lfdkit validate --data``: check a valid task file against its demonstrations.

A task file can be valid and still not fit its data: a categorical input whose levels do not
match the attribute values (``levels: [left, rigth]``), an input or output that no channel or
attribute provides, a holdout or split selector that selects nothing. :func:`data_problems`
acquires the demonstrations through the task's interface exactly as ``lfdkit run`` does (its
``load(rng=, base_dir=)``, then ``Demonstration.validate``; nothing is fitted, aligned or
written) and reports every such problem in one pass, one line each::

    FILE:LINE:COL: inputs[2].levels: attr 'side' is 'right' in demonstrations 'r03', 'r04' (2 of 6),
    which is not one of the levels [left, rigth]; levels no demonstration has: 'rigth'

located at the task-file setting the data contradicts and naming the demonstrations. What is
checked: inputs (every missing channel or attribute of every demonstration, the six channels of
an ``se3`` input), outputs (with orientation outputs: their quaternion channels), derivative
channels, categorical levels against the attribute values (or, for a categorical channel, the
codes), text attributes read by real or integer inputs, integer inputs that are not whole
numbers, the demonstration selectors of ``evaluate`` (``holdout``, ``test``, ``stratify``,
``splits``) against the names and attributes found, ``train_test``'s ``test_fraction`` against
the number of demonstrations learnt from (the run's rule,
:func:`lfdkit.evaluation.split_size_problem`), and ``online_adaptation``'s ``options.step``
against the held-out demonstrations' samples. Only the interface is built, so nothing beyond
what loading needs is imported (no policy, no fitting, no report).

A task file with schema errors is checked too, through its
:class:`~lfdkit.spec.validate.TaskFileError`: the checks that depend on a value set aside wait
(:data:`_DATA_DEPENDS`), the others are reported in the same pass.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Sequence

import numpy as np

from lfdkit.errors import LfdkitError
from lfdkit.spec.yamlsource import YamlSource

Problem = tuple[tuple[Any, ...], str]

#: Demonstration names listed in one line before "and N more".
_SHOWN = 5


def _names(names: Sequence[str], total: int) -> str:
    """``'a', 'b' (2 of 6)`` (the first :data:`_SHOWN`, then how many more)."""
    shown = ", ".join(repr(n) for n in names[:_SHOWN])
    more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
    return f"{'demonstration' if len(names) == 1 else 'demonstrations'} {shown}{more} ({len(names)} of {total})"


def _values(values: Any) -> str:
    return ", ".join(repr(v) for v in values)


def acquire(task: Any) -> tuple[Any, list[Problem]]:
    """The task's demonstrations, loaded as ``lfdkit run`` loads them (``None`` when loading
    failed), and the problems met: the interface's error, and each demonstration that does not
    pass :meth:`Demonstration.validate` (left out of the returned dataset)."""
    from lfdkit.data.demonstration import Dataset

    from lfdkit.attribution import component_errors

    spec = task.demonstrations
    try:
        with component_errors("validate", "interface", spec.type):  # as the pipeline's acquire stage
            source = spec.build()
            demos = source.load(rng=np.random.default_rng(task.seed), base_dir=task.base_dir)  # contracts.Interface
    except LfdkitError as exc:  # attributed: the interface's own error, or its bug (one line either way)
        return None, [(("demonstrations",), str(exc))]
    demos = list(demos)
    if not demos:
        return None, [(("demonstrations",), f"demonstrations ({spec.type}): no demonstrations were loaded")]
    problems: list[Problem] = []
    good = []
    for d in demos:
        try:
            d.validate()
        except LfdkitError as exc:
            problems.append((("demonstrations",), str(exc)))
        else:
            good.append(d)
    return (Dataset(good) if good else None), problems


def _column_problems(task: Any, data: Any) -> list[Problem]:
    """Inputs, outputs and derivative channels that demonstrations lack, one line per setting."""
    from lfdkit.data.orientation import recorded_outputs
    from lfdkit.inputs import InputSchema

    schema = InputSchema.from_specs(task.inputs)
    total = len(data)
    problems: list[Problem] = []
    for i, v in enumerate(schema.variables):
        single = InputSchema([v])
        lacking = [(d.name, single.missing_columns(d, [])) for d in data]
        lacking = [(name, texts) for name, texts in lacking if texts]
        if not lacking:
            continue
        have = sorted({c for d in data for c in d.channels} | {a for d in data for a in d.attrs})
        who = _names([n for n, _ in lacking], total)
        what = (f"lack channels: {lacking[0][1][0]}" if v.type == "se3"
                else f"have no channel or attr {v.name!r}")
        problems.append((("inputs", i, "name"), f"{who} {what} (channels and attrs found: {', '.join(have) or '-'})"))
    recorded = recorded_outputs(task.outputs, task.orientation_outputs)
    where: dict[str, tuple[Any, ...]] = {o: ("outputs", j) for j, o in enumerate(task.outputs)}
    for j, o in enumerate(task.orientation_outputs):
        for k, c in enumerate(o.quaternion):
            where[c] = ("orientation_outputs", j, "quaternion", k)
    for name in recorded:
        lacking = [d.name for d in data if name not in d.channels and name not in d.attrs]
        if lacking:
            found = sorted({c for d in data for c in d.channels})
            problems.append((where.get(name, ("outputs",)),
                             f"{_names(lacking, total)} have no channel {name!r} (channels found: "
                             f"{', '.join(found) or '-'})"))
    if task.derivatives is not None:
        for out, channel in task.derivatives.channels.items():
            lacking = [d.name for d in data if channel not in d.channels]
            if lacking:
                problems.append((("derivatives", "channels", out),
                                 f"{_names(lacking, total)} have no channel {channel!r} (the time derivative "
                                 f"of {out!r})"))
    return problems


def _value_problems(task: Any, data: Any) -> list[Problem]:
    """Categorical levels against the attribute values or channel codes; text read by a real or
    integer input; integer inputs that are not whole numbers."""
    from lfdkit.data.demonstration import level_index

    total = len(data)
    problems: list[Problem] = []
    for i, v in enumerate(task.inputs):
        if v.type == "se3" or v.name in ("t", "phase"):
            continue
        by_value: dict[Any, list[str]] = defaultdict(list)  # attr value -> demonstrations
        bad_channel: list[str] = []
        for d in data:
            if v.name in d.channels:
                x = np.asarray(d.channels[v.name], dtype=np.float64)
                whole = np.all(np.isfinite(x)) and np.all(np.round(x) == x)
                if v.type == "categorical" and not (whole and np.all((x >= 0) & (x < len(v.levels or ())))):
                    bad_channel.append(d.name)
                elif v.type == "integer" and not whole:
                    bad_channel.append(d.name)
            elif v.name in d.attrs:
                by_value[d.attrs[v.name]].append(d.name)
        if v.type == "categorical":
            levels = list(v.levels or ())
            unknown = {x: names for x, names in by_value.items() if level_index(x, levels) is None}
            used = {level_index(x, levels) for x in by_value}
            unused = [lv for k, lv in enumerate(levels) if k not in used]
            note = f"; levels no demonstration has: {_values(unused)}" if unused and by_value else ""
            for x, names in unknown.items():
                hint = "" if isinstance(x, str) else " (a number matches the level written as it, e.g. 2 -> '2')"
                problems.append((("inputs", i, "levels"),
                                 f"attr {v.name!r} is {x!r} in {_names(names, total)}, which is not one of the "
                                 f"levels [{', '.join(levels)}]{hint}{note}"))
            if bad_channel:
                problems.append((("inputs", i, "levels"),
                                 f"channel {v.name!r} of {_names(bad_channel, total)} holds values that are not "
                                 f"category codes 0..{len(levels) - 1} of the levels [{', '.join(levels)}]"))
            continue
        text = {x: names for x, names in by_value.items() if isinstance(x, str)}
        for x, names in text.items():
            problems.append((("inputs", i, "type"),
                             f"attr {v.name!r} is text ({x!r}) in {_names(names, total)}; a {v.type} input "
                             "needs numbers: declare it 'type: categorical' with its levels"))
        if v.type == "integer":
            frac = [n for x, names in by_value.items() if not isinstance(x, str) and float(x) != round(float(x))
                    for n in names]
            if frac or bad_channel:
                problems.append((("inputs", i, "type"),
                                 f"{_names(frac + bad_channel, total)} give {v.name!r} values that are not whole "
                                 "numbers; an integer input needs them (declare it 'type: real')"))
    return problems


def _selector_problems(loc: tuple[Any, ...], selector: dict[str, list[Any]], data: Any,
                       what: str) -> tuple[list[Problem], list[str]]:
    """Problems of one ``attribute -> values`` selector against ``data``, and the names of the
    demonstrations it selects (with :func:`lfdkit.evaluation.matches`' equality)."""
    problems: list[Problem] = []
    for key, values in selector.items():
        found = [d.attrs[key] for d in data if key in d.attrs]
        if not found:
            attrs = sorted({a for d in data for a in d.attrs})
            problems.append(((*loc, key), f"no demonstration has an attr {key!r} (attrs found: "
                                          f"{', '.join(attrs) or '-'}), so {what} selects nothing"))
            continue
        distinct = list(dict.fromkeys(found))
        for j, value in enumerate(values):
            if value not in distinct:
                problems.append(((*loc, key, j), f"no demonstration has {key} = {value!r} (values found: "
                                                 f"{_values(distinct)})"))
    chosen = [d.name for d in data if all(d.attrs.get(k) in vals for k, vals in selector.items())]
    if not problems and not chosen:
        problems.append((loc, f"no demonstration matches {what} {selector} (each attr matches some, "
                              "but no demonstration matches them all)"))
    return problems, chosen


def _evaluate_problems(task: Any, data: Any) -> list[Problem]:
    """``evaluate.holdout``, ``test``, ``stratify`` and ``splits`` against the demonstrations."""
    ev = task.evaluate
    problems: list[Problem] = []
    learning = list(data)
    if ev.holdout:
        found, held = _selector_problems(("evaluate", "holdout"), ev.holdout, data, "holdout")
        problems += found
        if held and len(held) == len(data):
            problems.append((("evaluate", "holdout"), f"every demonstration matches holdout {ev.holdout}; none "
                                                     "is left to learn from"))
        learning = [d for d in data if d.name not in held]
    names = [d.name for d in learning]
    for j, name in enumerate(ev.test or []):
        if name not in names:
            where = " (it is held out)" if name in {d.name for d in data} else ""
            problems.append((("evaluate", "test", j), f"no demonstration to learn from is named {name!r}{where} "
                                                      f"(names: {', '.join(names) or '-'})"))
    for j, key in enumerate(ev.stratify or []):
        if not any(key in d.attrs for d in learning):
            attrs = sorted({a for d in learning for a in d.attrs})
            problems.append((("evaluate", "stratify", j), f"no demonstration has an attr {key!r} to stratify "
                                                          f"by (attrs found: {', '.join(attrs) or '-'})"))
    problems += _split_size_problems(ev, learning, bool(ev.stratify) and any(
        loc[:2] == ("evaluate", "stratify") for loc, _ in problems))
    kept = {d.name for d in learning}
    if ev.protocol == "online_adaptation" and any(d.name not in kept for d in data):
        problems += _step_problems(ev, [d for d in data if d.name not in kept])
    for name, split in ev.splits.items():
        loc = ("evaluate", "splits", name)
        found_train, train = _selector_problems((*loc, "train"), split.train, learning, f"split {name!r} train")
        found_test, test = _selector_problems((*loc, "test"), split.test, learning, f"split {name!r} test")
        problems += found_train + found_test
        both = sorted(set(train) & set(test))
        if both:
            problems.append((loc, f"{_names(both, len(learning))} match both the train part {split.train} "
                                  f"and the test part {split.test}; a test demonstration must not be learnt from"))
    return problems


def _split_size_problems(ev: Any, learning: list[Any], stratify_reported: bool) -> list[Problem]:
    """The random ``train_test`` split (no ``test`` names) against the number of demonstrations
    to learn from, with the run's own rule (:func:`lfdkit.evaluation.split_size_problem`): a
    ``test_fraction`` that tests none of them, or all."""
    from lfdkit.errors import DataError
    from lfdkit.evaluation import runs_main_split, split_size_problem, strata

    if ev.protocol != "train_test" or ev.test is not None or not runs_main_split(ev) or not learning:
        return []
    try:
        buckets = strata(learning, ev.stratify)
    except DataError as exc:  # some demonstrations lack a stratify attr (when none has it: reported)
        return [] if stratify_reported else [(("evaluate", "stratify"), str(exc).removeprefix("evaluate.stratify: "))]
    problem = split_size_problem(buckets, ev.test_fraction, ev.stratify)
    return [] if problem is None else [(("evaluate", "test_fraction"), problem)]


def _step_problems(ev: Any, held: list[Any]) -> list[Problem]:
    """``online_adaptation``'s ``step`` against the samples of each held-out demonstration (the
    run needs fewer: it adapts every ``step`` samples)."""
    from lfdkit.evaluation import option_problems, protocols

    if option_problems(ev.protocol, ev.options):  # reported by plain validation
        return []
    opts = protocols()[ev.protocol].options.model_validate(ev.options)
    short = [d for d in held if opts.step >= len(d)]
    if not short:
        return []
    fewest = min(len(d) for d in short)
    return [(("evaluate", "options", "step"),
             f"{opts.step} is not fewer than the samples of the held-out {_names([d.name for d in short], len(held))} "
             f"(fewest: {fewest}); online_adaptation adapts every 'step' samples of a held-out demonstration")]


#: Which data checks depend on which sections, for a task file with schema errors (``aside``
#: of :func:`data_problems`): a problem located under a key is reported only when nothing under
#: the listed sections was set aside. ``evaluate`` as a whole, since e.g. ``holdout`` decides
#: which demonstrations the split checks count. Loading itself needs ``demonstrations`` and
#: ``seed``: with either set aside, no data check runs.
_DATA_DEPENDS: dict[tuple[Any, ...], tuple[tuple[Any, ...], ...]] = {
    ("inputs",): (("inputs",),),
    ("outputs",): (("outputs",), ("orientation_outputs",)),
    ("orientation_outputs",): (("outputs",), ("orientation_outputs",)),
    ("derivatives",): (("derivatives",), ("outputs",)),
    ("evaluate",): (("evaluate",),),
    ("demonstrations",): (),
}


def _waits(loc: tuple[Any, ...], aside: Sequence[tuple[Any, ...]]) -> bool:
    """Whether the data problem at ``loc`` depends on a value set aside (:data:`_DATA_DEPENDS`;
    a section not listed there depends on every other section)."""
    if any(tuple(a[:len(loc)]) == tuple(loc[:len(a)]) for a in aside):  # at, inside or above it
        return True
    keys = [k for k in _DATA_DEPENDS if tuple(loc[:len(k)]) == k]
    if not keys:
        return bool(aside)
    return any(tuple(a[:len(d)]) == d for d in _DATA_DEPENDS[max(keys, key=len)] for a in aside)


def data_problems(task: Any, source: YamlSource | None = None,
                  aside: Sequence[tuple[Any, ...]] = ()) -> list[str]:
    """Every way ``task`` (a :class:`~lfdkit.spec.task.TaskSpec`) contradicts its
    demonstrations, one line each, sorted by position: ``FILE:LINE:COL: setting: message`` with
    ``source`` (the task file's :class:`YamlSource`), else ``setting: message``.

    For a task file with schema errors, ``task`` and ``aside`` are those of its
    :class:`~lfdkit.spec.validate.TaskFileError`: only the checks that do not depend on a value
    set aside are reported (:data:`_DATA_DEPENDS`), and none at all when ``demonstrations`` or
    ``seed`` was (the demonstrations could not be loaded as the run would load them)."""
    if any(a[:1] in (("demonstrations",), ("seed",)) or not a for a in aside):
        return []
    data, problems = acquire(task)
    if data is not None:
        problems += _column_problems(task, data)
        problems += _value_problems(task, data)
        problems += _evaluate_problems(task, data)
    problems = [(loc, msg) for loc, msg in problems if not _waits(loc, aside)]
    out: list[tuple[int, int, str]] = []
    for loc, msg in problems:
        if source is not None:
            line, col, dotted = source.position(loc)
            out.append((line, col, f"{source.path}:{line}:{col}: {dotted}: {msg}"))
        else:
            from lfdkit.spec.validate import _dotted

            out.append((0, 0, f"{_dotted(loc)}: {msg}"))
    return [text for *_, text in sorted(out, key=lambda p: (p[0], p[1]))]


__all__ = ["acquire", "data_problems"]
