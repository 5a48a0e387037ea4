"""Shared harness of the CLI fuzz tests (issue 12): a sandbox folder tree per example, the CLI
called in-process, and the properties every call must keep whatever the input.

The sandbox (``world``, also the working directory during the call)::

    world/
      user-notes.txt                      the user's file beside everything
      proj/task.yaml, proj/demos/*.csv    the task and its demonstrations (inputs)
      proj/README.user                    the user's file beside the task
      out/                                --out (:data:`OUT_MODES`: absent; made by an earlier
                                          lfdkit run, with the user's files added, its outputs
                                          replaced by links to the user's files or its marker
                                          forged to claim them; or the user's own folder)

Properties (:func:`check_call`), never particular messages:

- ``main`` returns (no exception escapes) 0, 1 or 2 (and never hangs: :func:`time_limit`);
- no ``Traceback`` on stdout or stderr;
- a failure is reported on one line carrying a location (``FILE:LINE:COL`` or a file path);
  only a task file's several problems (each ``FILE:LINE:COL``) may take one line each;
- nothing outside ``--out`` is created, changed or deleted (a snapshot of ``world`` before and
  after, contents included);
- nothing of the user's inside ``--out`` is deleted or changed, and no temporary file is left;
- ``report.json`` exists after a successful run; after a failed one it is absent, unless the run
  never touched the folder.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import resource
import shutil
import signal
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import Any, Iterator

from hypothesis import HealthCheck, event, settings  # the `test` extra of pyproject.toml
from hypothesis.control import currently_in_test_context

from lfdkit.cli import main

#: ``LFDKIT_FUZZ_EXAMPLES=500`` for a longer, randomised search (the default run is short and
#: gives the same examples every time).
EXAMPLES = int(os.environ.get("LFDKIT_FUZZ_EXAMPLES", "0") or 0)


def fuzz_settings(default_examples: int) -> settings:
    """Hypothesis settings: ``default_examples`` derandomised examples, or ``LFDKIT_FUZZ_EXAMPLES``
    random ones."""
    return settings(max_examples=EXAMPLES or default_examples, deadline=timedelta(seconds=20),
                    derandomize=not EXAMPLES, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                           HealthCheck.data_too_large, HealthCheck.large_base_example])


#: Seconds one CLI call may take before it counts as a hang (``LFDKIT_FUZZ_CALL_LIMIT_S``).
CALL_LIMIT_S = float(os.environ.get("LFDKIT_FUZZ_CALL_LIMIT_S", "20") or 20)

# ------------------------------------------------------------------ the sandbox

TINY_TASK = """\
name: tiny
seed: 1
demonstrations:
  type: files
  paths: ["demos/*.csv"]
outputs: [x, y]
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.3}
  noise: 0.01
  optimize: false
evaluate:
  protocol: none
report:
  plots: false
"""


def demo_csv(i: int, n: int = 8) -> str:
    """A short, valid demonstration CSV (channels x, y; attr ``size``)."""
    rows = [f'# name: "d{i}"', f"# size: {i + 1}", "t,x,y"]
    for k in range(n):
        t = 0.1 * k
        rows.append(f"{t!r},{math.sin(t + 0.1 * i)!r},{math.cos(t) * (1 + 0.05 * i)!r}")
    return "\n".join(rows) + "\n"


def write_demos(folder: Path, count: int = 3) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        (folder / f"d{i}.csv").write_text(demo_csv(i))


USER_FILES = {"user-notes.txt": b"the user's notes\n", "proj/README.user": b"keep me\n"}
#: the user's files put into an --out folder that an earlier lfdkit run made
USER_FILES_IN_OUT = {"notes.txt": b"mine\n", "report.json.bak": b"{}\n"}
#: ... and one inside a folder lfdkit made there (lfdkit may then refuse to replace that folder)
USER_FILES_IN_OUT_NESTED = {**USER_FILES_IN_OUT, "policy/my-comment.txt": b"mine too\n"}
#: the user's own (not lfdkit's) --out folder
FOREIGN_OUT = {"src/main.py": b"print('hi')\n", "README": b"readme\n",
               "report.json": b'{"artifacts": ["src/", "README"]}\n'}

OUT_MODES = ("absent", "lfdkit", "lfdkit-nested", "lfdkit-symlinks", "lfdkit-forged-marker", "foreign",
             "foreign-allowed")


@dataclass
class Sandbox:
    world: Path

    @property
    def proj(self) -> Path:
        return self.world / "proj"

    @property
    def task(self) -> Path:
        return self.proj / "task.yaml"

    @property
    def out(self) -> Path:
        return self.world / "out"


def make_world(root: Path, template_out: Path | None = None, out_mode: str = "absent") -> Sandbox:
    """A fresh sandbox under ``root`` (which must not exist); demonstrations written, no task."""
    box = Sandbox(root)
    write_demos(box.proj / "demos")
    for rel, data in USER_FILES.items():
        (root / rel).write_bytes(data)
    if out_mode.startswith("lfdkit"):
        assert template_out is not None
        shutil.copytree(template_out, box.out, symlinks=True)
        for rel, data in user_files_in_out(out_mode).items():
            (box.out / rel).write_bytes(data)
        if out_mode == "lfdkit-symlinks":  # lfdkit's outputs replaced by links to the user's files
            (box.out / "report.json").unlink()
            (box.out / "report.json").symlink_to(root / "user-notes.txt")
            shutil.rmtree(box.out / "policy")
            (box.out / "policy").symlink_to(box.proj)
        elif out_mode == "lfdkit-forged-marker":  # the marker claims the user's files as lfdkit's
            marker_path = box.out / ".lfdkit-run.json"
            marker = json.loads(marker_path.read_text())
            for rel in ["notes.txt", "report.json.bak", "../user-notes.txt", str(root / "proj" / "README.user"),
                        "../proj/demos/d0.csv"]:
                marker["files"][rel] = {"size": 1, "sha256": "0" * 64}
                marker["artifacts"].append(rel)
            marker["dirs"] += ["../proj", "../proj/demos", str(root)]
            marker_path.write_text(json.dumps(marker))
    elif out_mode.startswith("foreign"):
        for rel, data in FOREIGN_OUT.items():
            (box.out / rel).parent.mkdir(parents=True, exist_ok=True)
            (box.out / rel).write_bytes(data)
    return box


def user_files_in_out(out_mode: str) -> dict[str, bytes]:
    return {"lfdkit": USER_FILES_IN_OUT, "lfdkit-nested": USER_FILES_IN_OUT_NESTED,
            "lfdkit-symlinks": USER_FILES_IN_OUT, "lfdkit-forged-marker": USER_FILES_IN_OUT, "foreign": FOREIGN_OUT, "foreign-allowed": FOREIGN_OUT}.get(out_mode, {})


Entry = tuple[Any, ...]


def snapshot(root: Path) -> dict[str, Entry]:
    """Every entry under ``root`` (not following symbolic links): kind, and for files size and
    digest, for links the target."""
    out: dict[str, Entry] = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        for name in dirnames + filenames:
            p = d / name
            rel = p.relative_to(root).as_posix()
            st = os.lstat(p)
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir",)
            elif p.is_file() and st.st_size > 4 * 1024 * 1024:  # e.g. a sparse 300 MiB file: not read
                out[rel] = ("file", st.st_size, st.st_mtime_ns)
            elif p.is_file():
                out[rel] = ("file", st.st_size, hashlib.sha256(p.read_bytes()).hexdigest())
            else:
                out[rel] = ("other", st.st_mode)
    return out


def outside(snap: dict[str, Entry], out_rel: str = "out") -> dict[str, Entry]:
    return {k: v for k, v in snap.items() if k != out_rel and not k.startswith(out_rel + "/")}


# ------------------------------------------------------------------ calling the CLI


class CallTimeout(BaseException):
    """A CLI call ran past :data:`CALL_LIMIT_S` (a hang). BaseException: lfdkit catches no such."""


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def _alarm(signum: int, frame: Any) -> None:
        raise CallTimeout(f"the call ran for more than {seconds} s")

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextmanager
def bounded_memory(extra: int = 3 << 30) -> Iterator[None]:
    """Address space capped at ``extra`` bytes above what the process maps now (a huge allocation
    fails fast instead of swapping the shared machine)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    status = Path("/proc/self/status").read_text()
    mapped = next(int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmSize:"))
    cap = mapped + extra if hard == resource.RLIM_INFINITY else min(mapped + extra, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@dataclass
class Call:
    argv: list[str]
    rc: int
    out: str
    err: str


def call(capsys: Any, argv: list[str]) -> Call:
    """``lfdkit.cli.main(argv)`` with its output captured, bounded in time and memory."""
    capsys.readouterr()
    with warnings.catch_warnings(), time_limit(CALL_LIMIT_S), bounded_memory():
        warnings.simplefilter("ignore")
        rc = main(argv)
    captured = capsys.readouterr()
    return Call(argv, rc, captured.out, captured.err)


#: ``FILE:LINE:COL:`` (or ``FILE:LINE:``) somewhere in a line
_FILE_LINE_COL = re.compile(r"\S:\d+(:\d+)?:")
_PATHLIKE = re.compile(r"(/|\b[\w\-.]+\.(ya?ml|csv|npz|json)\b)")


def has_location(line: str, names: tuple[str, ...] = ()) -> bool:
    """Whether ``line`` names where the problem is: ``FILE:LINE:COL``, a path, a file name, or one
    of ``names`` (the sandbox's file and folder names)."""
    return bool(_FILE_LINE_COL.search(line) or _PATHLIKE.search(line) or any(n in line for n in names))


def _problem_lines(lines: list[str]) -> bool:
    """Several lines are allowed only as one task-file problem each, ``FILE:LINE:COL: ...``."""
    return all(re.match(r"^(lfdkit: error: )?\S.*?:\d+:\d+: ", ln) for ln in lines)


def check_output(c: Call, names: tuple[str, ...]) -> None:
    """The output properties of one call (see the module docstring)."""
    text = c.out + c.err
    assert "Traceback" not in text, f"a traceback from {c.argv}:\n{text[-3000:]}"
    assert c.rc in (0, 1, 2), f"exit status {c.rc} from {c.argv}; stderr: {c.err[-2000:]!r}"
    err_lines = c.err.splitlines()
    assert all(ln.strip() for ln in err_lines), f"an empty line on stderr: {c.err!r}"
    warn = [ln for ln in err_lines if "warning:" in ln and not ln.startswith("lfdkit: error: ")]
    errors = [ln for ln in err_lines if ln not in warn]
    for ln in warn:
        assert has_location(ln, names), f"a warning without a location: {ln!r}"
    if c.argv[0] == "validate" and c.rc in (0, 1):
        assert not c.err, f"validate wrote on stderr: {c.err!r}"
        lines = c.out.splitlines()
        assert lines, "validate printed nothing"
        if c.rc == 0:
            assert lines[-1].endswith(": ok"), f"validate exited 0 but said {lines[-1]!r}"
            problems = lines[:-1]
        else:
            problems = lines
        for ln in problems:
            assert has_location(ln, names), f"a validate line without a location: {ln!r}"
        return
    if c.rc == 0:
        assert not errors, f"status 0, and stderr says {errors!r}"
        return
    assert errors, f"status {c.rc} and nothing on stderr"
    assert errors[0].startswith("lfdkit: error: "), f"the first error line is {errors[0]!r}"
    assert len(errors) == 1 or _problem_lines(errors), f"an error of several lines: {errors!r}"
    for ln in errors:
        assert has_location(ln, names), f"an error line without a location: {ln!r}"
        assert len(ln) <= 2000, f"an error line of {len(ln)} characters: {ln[:200]!r}..."


def sandbox_names(box: Sandbox) -> tuple[str, ...]:
    names = {"task.yaml", "demos", "proj", "out", str(box.world)}
    names |= {p.name for p in (box.proj / "demos").iterdir()} if (box.proj / "demos").is_dir() else set()
    return tuple(sorted(names))


def _event(text: str) -> None:
    """Count outcomes (``--hypothesis-show-statistics``), inside a hypothesis test only."""
    if currently_in_test_context():
        event(text)


def run_and_check(capsys: Any, box: Sandbox, out_mode: str, task: Path | None = None,
                  run: bool = True) -> tuple[Call, Call | None]:
    """``lfdkit validate TASK`` and (if ``run``) ``lfdkit run TASK --out OUT``, every property
    checked. Returns both calls."""
    task = box.task if task is None else task
    names = sandbox_names(box)
    before = snapshot(box.world)
    v = call(capsys, ["validate", str(task)])
    check_output(v, names)
    assert snapshot(box.world) == before, "validate changed the folder tree"
    if not run:
        _event(f"validate {v.rc}")
        return v, None
    argv = ["run", str(task), "--out", str(box.out), "--quiet"]
    if out_mode == "foreign-allowed":
        argv.append("--allow-existing")
    r = call(capsys, argv)
    _event(f"validate {v.rc}, run {r.rc}")
    check_output(r, names)
    after = snapshot(box.world)
    changed = {k for k in set(outside(before)) | set(outside(after))
               if outside(before).get(k) != outside(after).get(k)}
    assert not changed, f"run changed files outside --out: {sorted(changed)[:10]}"
    for rel, data in user_files_in_out(out_mode).items():
        p = box.out / rel
        assert p.is_file() and not p.is_symlink() and p.read_bytes() == data, \
            f"the user's {rel} in --out was deleted or changed (mode {out_mode}, status {r.rc})"
    inside = {k: v for k, v in after.items() if k.startswith("out/")}
    leftovers = [k for k in inside if Path(k).name.startswith(".lfdkit-tmp-") or k.endswith(".lfdkit-run.json.tmp")]
    assert not leftovers, f"temporary files left in --out: {leftovers}"
    report = box.out / "report.json"
    if r.rc == 0:
        assert report.is_file(), "a successful run wrote no report.json"
        json.loads(report.read_bytes())
    elif out_mode not in ("foreign", "foreign-allowed"):
        touched = {k: v for k, v in before.items() if k.startswith("out/")} != inside
        planted = out_mode == "lfdkit-symlinks" and after.get("out/report.json") == before.get("out/report.json")
        assert not (touched and os.path.lexists(report) and not planted), \
            f"a failed run left a report.json behind (mode {out_mode})"
    return v, r
