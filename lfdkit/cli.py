"""The ``lfdkit`` command line.

    lfdkit run TASK [--out DIR] [--seed N]
    lfdkit validate TASK...
    lfdkit plugins
    lfdkit schema
    lfdkit --version

A user error (bad task file, bad data, unknown plugin) prints one clear
message and exits with status 2 (1 for ``validate`` with invalid files);
``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from lfdkit import __version__
from lfdkit.errors import LfdkitError, SpecError

EXIT_USER_ERROR = 2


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
    p.add_argument("--threads", type=_non_negative_int, default=None, metavar="N",
                   help="torch threads for the numerics (default: $LFDKIT_THREADS or 1; small dense GP "
                        "problems are fastest on one thread, and much slower on several when cores are busy)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    r = sub.add_parser("run", help="run a task: acquire, align, learn, adapt, execute, evaluate, report")
    r.add_argument("task", type=Path, help="task file (YAML)")
    r.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<task name>)")
    r.add_argument("--seed", type=_non_negative_int, default=None, help="override the task's seed (>= 0)")
    r.add_argument("--quiet", action="store_true", help="no progress bars")

    v = sub.add_parser("validate", help="check task files; one line per problem")
    v.add_argument("tasks", type=Path, nargs="+", help="task files")

    sub.add_parser("plugins", help="list every registered component: kind, type, package, version")
    sub.add_parser("schema", help="print the JSON Schema of task files")
    return p


def _cmd_run(args: argparse.Namespace) -> int:
    _set_threads(args.threads)
    from lfdkit.pipeline import run_task
    from lfdkit.spec.validate import load_task_file

    task = load_task_file(args.task)
    out = args.out if args.out is not None else Path("runs") / task.name
    report = run_task(task, out=out, seed=args.seed, progress=not args.quiet)
    from lfdkit.report.console import print_summary

    print_summary(report, out)
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from lfdkit.spec.validate import load_task_file

    bad = 0
    for path in args.tasks:
        try:
            load_task_file(path)
        except SpecError as exc:
            bad += 1
            for line in exc.problems:
                print(line)
        else:
            print(f"{path}: ok")
    return 1 if bad else 0


def _cmd_plugins(args: argparse.Namespace) -> int:
    from lfdkit.registry import get_registry

    entries = get_registry().all()
    rows = [(e.kind, e.name, e.package, e.version, e.plugin) for e in entries]
    headers = ("kind", "type", "package", "version", "module")
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    print("  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip())
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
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
        import torch

        torch.set_num_threads(n)


COMMANDS = {"run": _cmd_run, "validate": _cmd_validate, "plugins": _cmd_plugins, "schema": _cmd_schema}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = _parser().parse_args(argv)
    if args.trace_hooks:
        os.environ["LFDKIT_TRACE_HOOKS"] = "1"
    if args.command is None:
        _parser().print_help()
        return EXIT_USER_ERROR
    try:
        return COMMANDS[args.command](args)
    except LfdkitError as exc:
        if args.debug:
            raise
        print(f"lfdkit: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("lfdkit: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
