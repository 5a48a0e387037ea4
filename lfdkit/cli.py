"""The ``lfdkit`` command line.

    lfdkit run TASK [--out DIR] [--seed N] [--allow-existing] [--jobs N] [--executor local|ray]
    lfdkit validate TASK... [--data]
    lfdkit init DIR
    lfdkit plot POLICY_DIR --at NAME=VALUE[,VALUE...] ... [--out FILE.png]
    lfdkit plugins
    lfdkit schema
    lfdkit --version

A user error (bad task file, bad data, unknown plugin) prints one clear
message and exits with status 2 (1 for ``validate`` with invalid files);
``--debug`` (before or after the sub-command) shows the traceback. An exception raised inside a
component's code (a plugin's or a built-in's: validate, build, load, align, fit, predict, adapt,
execute, evaluate) is one line naming the stage, the kind and type, the distribution and version
that provides it and the exception, e.g. ``lfdkit: error: learn: kernel 'spectral_mixture'
(lfdkit-spectral 0.3.1) raised RuntimeError: ...``; every such plugin failure exits with status 3
(:data:`EXIT_PLUGIN_ERROR`); an lfdkit error a component raises on purpose (``DataError``, ...)
keeps status 2 and gets the same ``stage: kind 'type' (package version):`` prefix
(:mod:`lfdkit.attribution`).

``--disable-plugin NAME`` (repeatable, before the sub-command; or
``LFDKIT_DISABLE_PLUGINS=NAME,NAME``) switches one plugin off by its entry-point or distribution
name, e.g. one of two packages that register the same type name (``lfdkit plugins`` lists such
conflicts; only a task that uses the name fails). ``LFDKIT_DISABLE_PLUGIN_AUTOLOAD=1`` switches off
every installed plugin (the built-ins stay). Any ``OSError`` (disk full, permissions, a name taken by the
wrong kind of file) is one line naming the path. SIGINT and SIGTERM, at any moment, print
``lfdkit: interrupted`` and exit with status 130: before the run folder is opened the process
ends at once (nothing has been written); after, the run unwinds so that the folder is left with
no half-written output, no ``report.json`` and the marker saying ``interrupted``
(:mod:`lfdkit.runfolder`).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path
from typing import Any

from lfdkit import __version__, _started_as_cli, runfolder
from lfdkit.errors import ComponentError, LfdkitError, SpecError

EXIT_USER_ERROR = 2
#: an exception that is not an lfdkit error escaped a component's (plugin's) code
EXIT_PLUGIN_ERROR = 3
EXIT_INTERRUPTED = 130
#: ``lfdkit validate`` prints at most this many problems of one file, then a line counting the rest
MAX_PROBLEM_LINES = 200


def _non_negative_int(text: str) -> int:
    """argparse type: a whole number >= 0 (seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lfdkit", description="Robot learning from demonstration with Gaussian processes.")
    p.add_argument("--version", action="version", version=f"lfdkit {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    p.add_argument("--trace-hooks", action="store_true", help="print every plugin hook call on stderr")
    p.add_argument("--disable-plugin", action="append", default=[], metavar="NAME",
                   help="switch off the plugin NAME (entry-point or distribution name; repeatable; "
                        "also $LFDKIT_DISABLE_PLUGINS=NAME,NAME)")
    p.add_argument("--threads", type=_non_negative_int, default=None, metavar="N",
                   help="threads of torch and of numpy's and scipy's BLAS (default: $LFDKIT_THREADS or 1; small dense GP "
                        "problems are fastest on one thread, and much slower on several when cores are busy)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    r = sub.add_parser("run", help="run a task: acquire, align, learn, adapt, execute, evaluate, report")
    r.add_argument("task", type=Path, nargs="+", help="task file (YAML); several: each one is a job of the "
                   "executor (--jobs N), into OUT/<task name>")
    r.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<task name>); with "
                   "several task files, the folder holding one run folder per task (default: runs)")
    r.add_argument("--seed", type=_non_negative_int, default=None, help="override the task's seed (>= 0)")
    r.add_argument("--quiet", action="store_true", help="no progress bars")
    r.add_argument("--allow-existing", action="store_true",
                   help="write into an existing folder that is not an lfdkit run folder; lfdkit still deletes "
                        "and replaces nothing it did not write there")
    from lfdkit.executors import add_arguments as add_executor_arguments

    add_executor_arguments(r)  # --jobs N, --executor {local,ray}, --ray-address (lfdkit.executors)

    v = sub.add_parser("validate", help="check task files; one line per problem")
    v.add_argument("tasks", type=Path, nargs="+", help="task files")
    v.add_argument("--data", action="store_true",
                   help="also load the demonstrations (nothing is fitted) and check the task against them")

    i = sub.add_parser("init", help="start a project: a commented task file and two example recordings")
    i.add_argument("folder", type=Path, help="a new (or empty) folder")

    pl = sub.add_parser("plot", help="plot a saved policy over its phase at chosen task-variable values")
    pl.add_argument("policy", type=Path, help="a saved policy folder (e.g. runs/<task>/policy)")
    pl.add_argument("--at", action="append", default=[], metavar="NAME=VALUE[,VALUE...]",
                    help="a value (or several: one curve each) of every input but the phase")
    pl.add_argument("--out", type=Path, default=Path("policy_plot.png"), help="PNG to write (default policy_plot.png)")
    pl.add_argument("--outputs", default=None, metavar="NAME,NAME", help="output names (default: the run's report.json)")
    pl.add_argument("--overwrite", action="store_true", help="replace an existing --out file")

    sub.add_parser("plugins", help="list every registered component: kind, type, package, version")
    sub.add_parser("schema", help="print the JSON Schema of task files")
    _add_plugin_commands(sub)
    for parser in _all_parsers(p):  # --debug is accepted before or after the sub-command
        if parser is not p:
            parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                                help="show tracebacks of errors")
    return p


def _all_parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """``parser`` and every (nested) sub-command parser below it."""
    out = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                out.extend(_all_parsers(child))
    return out


def _add_plugin_commands(sub: argparse._SubParsersAction) -> None:
    """Add the commands registered through ``lfdkit_register_commands`` (:mod:`lfdkit.command`);
    ``record`` is the group of recording sources (``lfdkit record tablet``)."""
    from lfdkit.registry import get_registry

    groups: dict[tuple[str, ...], argparse._SubParsersAction] = {(): sub}
    record = sub.add_parser("record", help="record demonstrations from a capture interface plugin")
    groups[("record",)] = record.add_subparsers(dest="record_source", metavar="SOURCE")
    record.set_defaults(_group="record")
    try:
        commands = get_registry().commands
    except LfdkitError:  # a broken plugin: the command that loads plugins reports it (exit 2)
        return
    for words, entry in sorted(commands.items()):
        for i in range(1, len(words)):
            if words[:i] not in groups:
                group = groups[words[:i - 1]].add_parser(words[i - 1], help=f"{words[i - 1]} commands")
                group.set_defaults(_group=" ".join(words[:i]))
                groups[words[:i]] = group.add_subparsers(metavar="COMMAND")
        leaf = groups[words[:-1]].add_parser(words[-1], help=f"{entry.command.help} [{entry.provider}]")
        entry.command.configure(leaf)
        leaf.set_defaults(_plugin_command=entry, _group=None)


def _record_sources() -> list[str]:
    from lfdkit.registry import get_registry

    return [" ".join(w[1:]) for w in get_registry().commands if w[0] == "record"]


def _run_plugin_command(entry: object, args: argparse.Namespace) -> int:
    """Run a plugin's command; an exception that is not an lfdkit error is one line naming the
    command and its package (the traceback with ``--debug``)."""
    from lfdkit.command import CommandEntry

    assert isinstance(entry, CommandEntry)
    try:
        return int(entry.command.run(args))
    except (LfdkitError, OSError, KeyboardInterrupt):
        raise
    except Exception as exc:
        if args.debug:
            raise
        raise ComponentError(f"command '{entry.command.name}' ({entry.provider}) raised "
                          f"{type(exc).__name__}: {exc}") from exc


def _claim_previous_run(out: Path | None, allow_existing: bool = False) -> runfolder.RunFolder | None:
    """With ``--out`` naming an earlier lfdkit run folder: lock it and remove its ``report.json``
    before anything else (validation, imports), so that a rerun that fails or is interrupted
    early never leaves the earlier report looking current. None for a new or foreign folder
    (``run_task`` checks those), and without ``--out`` (the folder is known after validation)."""
    if out is None or not out.is_dir():
        return None
    folder = runfolder.RunFolder(out, task=f"(task file {out.name} not yet validated)", allow_existing=allow_existing)
    try:
        folder.begin()  # only an lfdkit run folder is locked and its report removed
    except KeyboardInterrupt:  # raised as begin's critical section ends: the folder is claimed
        if folder.locked:
            folder.close("interrupted")
        raise
    return folder if folder.locked else None


def _validated_for_run(path: Path, load: Any) -> Any:
    """The validated task; an invalid one whose problems include a component's failure (an
    exception from a plugin's code while validating, :mod:`lfdkit.attribution`) is a
    :class:`ComponentError` with every problem line, so that ``run`` exits with status 3 for it as
    for any other plugin failure (``validate`` reports it as a problem: exit 1)."""
    from lfdkit.attribution import component_failures

    before = component_failures()
    try:
        return load(path)
    except SpecError as exc:
        if component_failures() > before:
            raise ComponentError("\n".join(exc.problems)) from exc
        raise


def _cmd_run(args: argparse.Namespace) -> int:
    from lfdkit.executors import from_args

    if len(args.task) > 1:
        return _run_many(args)
    args.task = args.task[0]
    executor = from_args(args)  # its options checked before the folder is claimed; starts nothing yet
    early = _claim_previous_run(args.out, args.allow_existing)
    try:
        _set_threads(args.threads)
        from lfdkit.pipeline import run_task
        from lfdkit.spec.validate import load_task_file

        task = _validated_for_run(args.task, load_task_file)
    except BaseException as exc:
        if early is not None:
            interrupted = isinstance(exc, KeyboardInterrupt) or runfolder.interrupt_requested()
            early.close("interrupted" if interrupted else "failed",
                        None if interrupted else (str(exc).strip().splitlines() or [type(exc).__name__])[0])
        raise
    for line in task._warning_lines:
        print(line, file=sys.stderr)
    out = args.out if args.out is not None else Path("runs") / task.name
    try:  # run_task takes the claimed folder over (and closes it with the outcome)
        try:
            report = run_task(task, out=out, seed=args.seed, progress=not args.quiet,
                              allow_existing=args.allow_existing, folder=early, executor=executor)
        finally:
            executor.close()
    except LfdkitError as exc:  # a run-time error about a setting points at it in the task file
        from lfdkit.spec.validate import locate_message

        own = exc.message if exc.attribution is not None else str(exc)  # without the component prefix
        located = locate_message(args.task, own)
        if located == own or args.debug:
            raise
        if exc.attribution is not None:
            located = f"{exc.attribution.prefix}: {located}"
        if isinstance(exc, SpecError):
            raise SpecError([located]) from None
        raise (ComponentError if isinstance(exc, ComponentError) else LfdkitError)(located) from None
    from lfdkit.report.console import print_summary

    print_summary(report, out)
    return 0


def _run_many(args: argparse.Namespace) -> int:
    """``lfdkit run A.yaml B.yaml ... [--jobs N]``: every task file validated first (all problems
    at once), then each whole task is one job of the executor (:func:`lfdkit.batch.run_task_job`),
    into ``OUT/<task name>``; one line per task; exit 0 when all succeeded, else the highest status
    of the failures (2 user error, 3 plugin failure)."""
    from lfdkit.batch import TaskJob, run_task_job
    from lfdkit.executors import from_args
    from lfdkit.spec.validate import load_task_file

    executor = from_args(args)
    _set_threads(args.threads)
    tasks, problems = [], []
    for path in args.task:
        try:
            tasks.append(_validated_for_run(path, load_task_file))
        except ComponentError as exc:
            problems.append(str(exc))
        except SpecError as exc:
            problems += exc.problems
    if problems:
        raise SpecError(problems)
    names = [t.name for t in tasks]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SpecError([f"lfdkit run: several task files have the name {', '.join(twice)}: each needs its own "
                         "run folder OUT/<task name>; rename one (its 'name:')"])
    parent = args.out if args.out is not None else Path("runs")
    jobs = [TaskJob(str(path), task, str(parent / task.name), args.seed, args.allow_existing)
            for path, task in zip(args.task, tasks)]
    for task in tasks:
        for line in task._warning_lines:
            print(line, file=sys.stderr)
    executor.start()
    try:
        results = list(executor.map(run_task_job, jobs))
    finally:
        executor.close()
    status = 0
    for job, result in zip(jobs, results):
        if result["error"] is None:
            print(f"{job.path}: ok -> {job.out}/report.json")
        else:
            status = max(status, result["status"])
            print(f"{job.path}: failed: {result['error']}", file=sys.stderr)
    return status


def _position(line: str) -> tuple[int, int]:
    """(line, column) of a ``FILE:LINE:COL: ...`` problem line ((0, 0) without one)."""
    import re

    m = re.match(r"^.*?:(\d+):(\d+): ", line)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


def _cmd_validate(args: argparse.Namespace) -> int:
    from lfdkit.spec.validate import load_task_file

    bad = 0
    for path in args.tasks:
        try:
            task = load_task_file(path)
        except SpecError as exc:
            bad += 1
            lines = list(exc.problems)
            if args.data and getattr(exc, "task", None) is not None:
                # the data checks that do not depend on the invalid values, in the same pass
                from lfdkit.spec.datacheck import data_problems

                lines = sorted(lines + data_problems(exc.task, exc.source, exc.aside), key=_position)
            for line in lines[:MAX_PROBLEM_LINES]:
                print(line)
            if len(lines) > MAX_PROBLEM_LINES:
                print(f"{path}: {len(lines) - MAX_PROBLEM_LINES} more problem(s) not shown "
                      f"(the first {MAX_PROBLEM_LINES} are above)")
        else:
            for line in task._warning_lines:  # valid; these do not change the exit status
                print(line)
            if args.data:
                from lfdkit.spec.datacheck import data_problems

                problems = data_problems(task, task._source)
                if problems:
                    bad += 1
                    print("\n".join(problems))
                    continue
            print(f"{path}: ok")
    return 1 if bad else 0


def _cmd_init(args: argparse.Namespace) -> int:
    from lfdkit.scaffold import init_project

    for path in init_project(args.folder):
        print(f"wrote {path}")
    print(f"next: cd {args.folder} && lfdkit run task.yaml")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    _set_threads(args.threads)
    from lfdkit.report.policy_plot import parse_at, plot_saved_policy

    outputs = [o.strip() for o in args.outputs.split(",")] if args.outputs else None
    path = plot_saved_policy(args.policy, parse_at(args.at), args.out, outputs=outputs, overwrite=args.overwrite)
    print(f"wrote {path}")
    return 0


def _cmd_plugins(args: argparse.Namespace) -> int:
    """Every registered component and plugin command, then the conflicts (a type or command name
    that two packages claim, left out until one is uninstalled or disabled) and the disabled
    plugins."""
    from lfdkit.registry import get_registry

    registry = get_registry()
    rows = [(e.kind, e.name, e.package, e.version, e.plugin) for e in registry.all()]
    rows += [("command", " ".join(words), e.package, e.version, "")
             for words, e in sorted(registry.commands.items())]
    for kind, claimed in registry.conflicts.items():
        for name in sorted(claimed):
            rows += [(kind, name, e.package, e.version, f"{e.plugin} (CONFLICT)") for e in claimed[name]]
    headers = ("kind", "type", "package", "version", "module")
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    print("  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip())
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    conflicts = registry.conflict_lines() + list(registry.command_conflicts)
    if conflicts:
        print(f"\nconflicts ({len(conflicts)}):")
        for line in conflicts:
            print(f"  {line}")
    if registry.disabled:
        print(f"\ndisabled: {', '.join(registry.disabled)}")
    return 0


def _cmd_schema(args: argparse.Namespace) -> int:
    from lfdkit.spec.task import TaskSpec

    print(json.dumps(TaskSpec.model_json_schema(), indent=2))
    return 0


def _set_threads(n: int | None) -> None:
    if n is None:
        text = os.environ.get("LFDKIT_THREADS", "").strip() or "1"
        try:
            n = int(text)
        except ValueError:
            n = -1
        if n < 0:
            raise LfdkitError(f"LFDKIT_THREADS: expected a whole number of threads >= 0 (0: torch's default), "
                              f"got {text!r}")
    if n > 0:
        from lfdkit.gp.threads import limit_threads

        limit_threads(n)  # torch and the BLAS pools of numpy and scipy


COMMANDS = {"run": _cmd_run, "validate": _cmd_validate, "init": _cmd_init, "plot": _cmd_plot,
            "plugins": _cmd_plugins, "schema": _cmd_schema}


def _interrupted_now() -> None:
    """End the process at once with the interrupted line and status 130 (nothing is being
    written: no run folder is open)."""
    try:
        os.write(2, b"lfdkit: interrupted\n")
    finally:
        os._exit(EXIT_INTERRUPTED)


def _on_signal(signum: int, frame: object) -> None:
    """SIGINT/SIGTERM handler: with no run folder open, exit at once (an interrupt during the
    imports would otherwise leave half-imported modules and odd follow-up errors); with one open,
    raise KeyboardInterrupt so that the run unwinds and leaves the folder in a clear state (not
    while the marker or a rename is being written: then at the end of that)."""
    runfolder.request_interrupt()
    if not runfolder.writing():
        _interrupted_now()
    if not runfolder.in_critical_section():
        raise KeyboardInterrupt


def _install_signal_handlers() -> dict[int, object]:
    """Install :func:`_on_signal` for SIGINT and SIGTERM; returns the previous handlers."""
    previous: dict[int, object] = {}
    for name in ("SIGINT", "SIGTERM"):
        sig = getattr(signal, name, None)
        if sig is not None:
            try:
                previous[sig] = signal.signal(sig, _on_signal)
            except (ValueError, OSError):  # not the main thread (main() called from a thread)
                pass
    return previous


def _os_error_line(exc: OSError) -> str:
    """One line for an OSError: the path(s) and the system's reason."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.filename is not None and exc.filename2 is not None:
        return f"{exc.filename} -> {exc.filename2}: {reason}"
    if exc.filename is not None:
        return f"{exc.filename}: {reason}"
    return f"{reason} ({type(exc).__name__})"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    previous = _install_signal_handlers()
    runfolder.reset_interrupt()
    try:
        status = _main(argv)
    except BaseException as exc:  # an interrupt, or what an interrupt left behind (a half-made import)
        if not (runfolder.interrupt_requested() or isinstance(exc, KeyboardInterrupt)):
            raise
        status = -1
    finally:
        for sig, handler in previous.items():  # main() called in-process (tests) leaves no trace
            signal.signal(sig, handler)  # type: ignore[arg-type]
    if status == -1 or runfolder.interrupt_requested():
        print("lfdkit: interrupted", file=sys.stderr)
        if _started_as_cli():
            # the run folder is closed: exit now. After an interrupt inside the numerics, a
            # normal interpreter exit was seen to end by SIGINT (status -2) instead of 130
            for stream in (sys.stdout, sys.stderr):
                try:
                    stream.flush()
                except (OSError, ValueError):
                    pass
            os._exit(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    return status


def _disable_plugins(words: list[str]) -> str | None:
    """Add the ``--disable-plugin NAME`` (``--disable-plugin=NAME``) names given before the
    sub-command to ``LFDKIT_DISABLE_PLUGINS``, before any plugin is loaded; returns the previous
    value of that variable ("" when unset, None when nothing was given), which :func:`_main`
    puts back when the command ends (``main()`` called in-process leaves no trace)."""
    from lfdkit.plugins import DISABLE_ENV, disabled_plugins

    names: list[str] = []
    for i, word in enumerate(words):
        if word == "--" or (not word.startswith("-") and (i == 0 or words[i - 1] != "--disable-plugin")):
            break  # the sub-command: what follows is its own
        if word == "--disable-plugin" and i + 1 < len(words):
            names.append(words[i + 1])
        elif word.startswith("--disable-plugin="):
            names.append(word.split("=", 1)[1])
    if not names:
        return None
    from lfdkit.registry import reset_registry

    previous = os.environ.get(DISABLE_ENV, "")
    os.environ[DISABLE_ENV] = ",".join(dict.fromkeys([*disabled_plugins(), *names]))
    reset_registry()
    return previous


def _restore_plugins(previous: str | None) -> None:
    """Undo :func:`_disable_plugins`."""
    if previous is None:
        return
    from lfdkit.plugins import DISABLE_ENV
    from lfdkit.registry import reset_registry

    if previous:
        os.environ[DISABLE_ENV] = previous
    else:
        os.environ.pop(DISABLE_ENV, None)
    reset_registry()


def _main(argv: list[str] | None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    if "--trace-hooks" in words:  # before the parser loads plugins
        os.environ["LFDKIT_TRACE_HOOKS"] = "1"
    previous = _disable_plugins(words)  # likewise: the parser adds the plugins' commands
    try:
        return _run_command(argv)
    finally:
        _restore_plugins(previous)


def _run_command(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return EXIT_USER_ERROR
    entry = getattr(args, "_plugin_command", None)
    if entry is None and getattr(args, "_group", None):
        print(f"lfdkit: error: '{args._group}' needs a sub-command; see lfdkit {args._group} --help"
              + ("" if args._group != "record" or _record_sources() else
                 " (no recording source is installed: install a capture plugin such as lfdkit-tablet)"),
              file=sys.stderr)
        return EXIT_USER_ERROR
    try:
        if entry is not None:
            return _run_plugin_command(entry, args)
        return COMMANDS[args.command](args)
    except LfdkitError as exc:
        if args.debug:
            raise
        print(f"lfdkit: error: {exc}", file=sys.stderr)
        return EXIT_PLUGIN_ERROR if isinstance(exc, ComponentError) else EXIT_USER_ERROR
    except BrokenPipeError:  # output piped into e.g. `head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # disk full, permissions, a file where a folder should be, ...
        if args.debug:
            raise
        print(f"lfdkit: error: {_os_error_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
