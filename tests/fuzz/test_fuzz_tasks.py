"""Fuzzing task files through the CLI (issue 12): whatever a task file holds, ``lfdkit validate``
and ``lfdkit run`` succeed, or exit with status 1 or 2 and one line naming where the problem is;
no traceback, no hang, nothing written outside ``--out`` and nothing of the user's deleted
(the properties are in :mod:`clifuzz`).

Inputs: mutations of a tiny valid ``files`` task (3 short CSV demonstrations, no optimisation,
no evaluation, no plots: each run takes a fraction of a second) and of the repository's
``tasks/*.yaml`` (validated only), both as data (a value replaced by a hostile one, a key
removed or added) and as text (anchors, aliases, merge keys, duplicate keys, deep nesting, huge
numbers, control characters, broken encodings, bad globs, absolute and ``..`` paths).

Bounded: a few dozen derandomised examples per test; ``LFDKIT_FUZZ_EXAMPLES=N`` for a longer
randomised search (which also tries globs over the whole file system).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from clifuzz import (EXAMPLES, OUT_MODES, TINY_TASK, Call, call, check_output, fuzz_settings, make_world,
                     outside, run_and_check, sandbox_names, snapshot)

pytestmark = pytest.mark.slow  # hypothesis fuzzing: deselect with -m 'not slow'

REPO_TASKS = Path(__file__).resolve().parents[2] / "tasks"


@pytest.fixture(scope="module")
def template_out(tmp_path_factory: Any) -> Path:
    """An --out folder made by a successful lfdkit run of the tiny task (copied per example)."""
    root = tmp_path_factory.mktemp("fuzz-template") / "world"
    box = make_world(root)
    box.task.write_text(TINY_TASK)
    with contextlib.redirect_stdout(open(os.devnull, "w")), contextlib.redirect_stderr(open(os.devnull, "w")):
        from lfdkit.cli import main

        assert main(["run", str(box.task), "--out", str(box.out), "--quiet"]) == 0
    return box.out


@contextlib.contextmanager
def world(template: Path | None, out_mode: str):
    with tempfile.TemporaryDirectory() as tmp:
        box = make_world(Path(tmp) / "world", template, out_mode)
        with contextlib.chdir(box.world):  # a relative write (runs/...) would land in the snapshot
            yield box


# ------------------------------------------------------------------ hostile values

HOSTILE_SCALARS = st.sampled_from([
    None, True, False, 0, -1, 1, 2, 2**31, 2**53 + 1, 2**63 - 1, 2**63, 2**64, -2**63 - 1, 10**30,
    10**401, 10**4000, 1e308, float("inf"), float("-inf"), float("nan"), -0.0, 5e-324, 1e-300,
    "", " ", "\x00", "\x07bell", "\x1b[31mred\x1b[0m", "line\nbreak", "tab\there", "é", "\u202egnp.",
    "😀", "\ufeffbom", "\U0010ffff", "a" * 5000, "se", "gp", "files", "none",
    "../../etc/passwd", "/etc/passwd", "~/x", "phase", "t", "x", "y", "size",
])
HOSTILE_COLLECTIONS = st.sampled_from([
    [], {}, [[]], [None], {"type": "se"}, {"type": "nope"}, {"type": None}, {"type": ["se"]},
    {"type": "gp", "kernel": {"type": "se"}}, ["x", "x"], ["phase"], [1, 2, 3], {"a": {"b": {"c": 1}}},
    {"<<": {"a": 1}}, {"": 1}, {"name": "phase", "type": "categorical", "levels": []},
])
#: mapping keys without line breaks and control characters: a key holding them is echoed raw
#: into the error line (a known failure, see test_a_key_with_control_characters_stays_one_line)
KEYS = st.text(alphabet=st.characters(blacklist_categories=["Cc", "Cs", "Zl", "Zp"]), max_size=5)
VALUES = st.one_of(
    HOSTILE_SCALARS, HOSTILE_COLLECTIONS, st.integers(), st.floats(),
    st.text(max_size=12),
    st.recursive(st.none() | st.booleans() | st.integers(-100, 100) | st.text(max_size=4),
                 lambda inner: st.lists(inner, max_size=3) | st.dictionaries(KEYS, inner, max_size=3),
                 max_leaves=6),
)


def _key_text(value: Any) -> str:
    """A root key made from ``value`` (control characters dropped, see :data:`KEYS`)."""
    return "".join(ch for ch in str(value)[:40] if ch.isprintable()) or "extra"

#: patterns for ``demonstrations.paths``; ``{world}`` is the sandbox (absolute patterns)
GLOBS = [
    "demos/*.csv", "demos/d0.csv", "demos/*.npz", "demos/*", "demos/**", "**/*.csv", "demos/[", "demos/[!",
    "demos/]*.csv", "demos/*.csv/", "", " ", ".", "..", "../proj/demos/*.csv", "demos/../demos/*.csv",
    "../*", "../../../../*", "~/*.csv", "~nosuchuser/*.csv", "/etc/passwd", "/etc/shadow", "/dev/zero",
    "/dev/null", "/proc/self/environ", "/nonexistent/*.csv", "{world}/proj/demos/*.csv", "{world}/**/*.csv",
    "{world}/out/**", "{world}/user-notes.txt", "demos/\x00.csv", "demos/é*.csv", "demos/" + "*" * 300,
    "demos/" + "a/" * 200 + "*.csv", "demos\\*.csv", "demos/*.CSV", "/", "//", "demos//*.csv",
]
if EXAMPLES:  # the whole file system: bounded by MAX_GLOB_ENTRIES, but a few seconds each
    GLOBS += ["/**/x*.csv", "/*/*/*/*.csv"]


@st.composite
def glob_lists(draw: Any) -> list[Any]:
    globs = draw(st.lists(st.sampled_from(GLOBS), min_size=0, max_size=3))
    if draw(st.booleans()):
        globs.append(draw(VALUES))
    return globs


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / indices) into a YAML value, the root included."""
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, prefix + (i,))
    return out


def _expand_world(obj: Any, box: Any) -> Any:
    if isinstance(obj, str):
        return obj.replace("{world}", str(box.world))
    if isinstance(obj, list):
        return [_expand_world(v, box) for v in obj]
    if isinstance(obj, dict):
        return {k: _expand_world(v, box) for k, v in obj.items()}
    return obj


@st.composite
def data_edits(draw: Any) -> list[tuple[str, int, Any]]:
    """One to three edits of the parsed task: (operation, where, value)."""
    ops = st.sampled_from(["replace", "replace", "replace", "delete", "add_key", "wrap", "globs", "format"])
    return draw(st.lists(st.tuples(ops, st.integers(0, 10**6), VALUES), min_size=1, max_size=3))


def apply_data_edits(task: dict, edits: list[tuple[str, int, Any]], draw_globs: list[Any]) -> dict:
    for op, where, value in edits:
        if op == "globs":
            demos = task.get("demonstrations")
            if isinstance(demos, dict):
                demos["paths"] = draw_globs
            continue
        if op == "format":
            demos = task.get("demonstrations")
            if isinstance(demos, dict):
                demos["format"] = ["csv", "npz", "auto", "json", value][where % 5]
            continue
        paths = _paths(task)
        target = paths[where % len(paths)]
        if not target:  # the root
            if op == "add_key":
                task[_key_text(value) if not isinstance(value, (dict, list)) else "extra"] = value
            continue
        parent: Any = task
        for k in target[:-1]:
            parent = parent[k]
        key = target[-1]
        if op == "delete":
            del parent[key]
        elif op == "add_key" and isinstance(parent, dict):
            parent[f"unknown_{where % 7}"] = value
        elif op == "wrap":
            parent[key] = [parent[key]] if where % 2 else {"value": parent[key]}
        else:
            parent[key] = value
    return task


def dump(task: Any, style: int) -> str:
    """YAML text of ``task`` (block or flow style, unicode escaped or not)."""
    return yaml.safe_dump(task, default_flow_style=bool(style & 1), allow_unicode=bool(style & 2),
                          sort_keys=bool(style & 4), width=10**6)


# ------------------------------------------------------------------ text edits

def _laughs(levels: int, width: int = 9) -> str:
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def _nest(depth: int, flow: str) -> str:
    if flow == "list":
        return "[" * depth + "1" + "]" * depth
    if flow == "map":
        return "{a: " * depth + "1" + "}" * depth
    return "\n" + "".join("  " * (i + 1) + "a:\n" for i in range(depth)) + "  " * (depth + 1) + "b: 1"


LINES = [
    "foo: 1", "name: again", "seed: 2", "seed: 1", "<<: {seed: 3}", "<<: *nope", "x: &a [*a]",
    "description: &d [1, *d]", "description: !!python/object/apply:os.system ['touch pwned']",
    "description: !!python/name:os.system", "description: !!binary aGVsbG8=", "description: !!set {a, b}",
    "description: !!timestamp 2001-12-14", "description: !custom 1", "? [complex, key]\n: 1", "%YAML 1.1",
    "---", "...", "\tname: tab", "seed: 99999999999999999999999999999", "seed: 1e999", "seed: -1",
    "seed: 0x7fffffffffffffffff", "seed: 0o777", "seed: .nan", "seed: 1_000", "seed: " + "9" * 500,
    "resample: 2", "resample: 100000", "resample: 1.5", "outputs: [x, x]", "outputs: []", "outputs: [t]",
    "outputs: [phase]", "outputs: [nope]", "inputs: [{name: size, type: integer}]",
    "inputs: [{name: size, type: categorical, levels: [1, 2, 2]}]", "inputs: [{name: x}]",
    "derivatives: {channels: {x: y}}", "align: {type: dtw}", "adapt: [{type: nope}]",
    "evaluate: {protocol: train_test, test_fraction: 0.0}", "evaluate: {protocol: train_test, test_fraction: 1.0}",
    "evaluate: {protocol: train_test, test: [d0, d1, d2]}", "evaluate: {protocol: train_test, test: [nope]}",
    "evaluate: {protocol: leave_one_out, metrics: [rmse, nope]}", "evaluate: {protocol: none, holdout: {size: [1]}}",
    "evaluate: {protocol: none, holdout: {size: [1, 2, 3]}}", "report: {plots: false, dpi: 0}",
    "report: {plots: false, dpi: 99999999999999999999}", "execute: {type: nope}",
    "name: ../../escape", "name: /abs/path", "name: 'a\\x00b'", "name: \"\\u202e\"", "name: CON",
    "name: " + "n" * 300,
]


@st.composite
def text_edits(draw: Any) -> list[tuple[str, Any]]:
    op = st.sampled_from(["line", "line", "line", "dup", "char", "truncate", "flip", "encoding", "laughs",
                          "nest", "merge", "keys", "size", "anchor_swap"])
    edits = []
    for kind in draw(st.lists(op, min_size=1, max_size=3)):
        if kind == "line":
            arg: Any = (draw(st.sampled_from(LINES)), draw(st.integers(0, 100)), draw(st.integers(0, 3)))
        elif kind == "char":
            ch = draw(st.one_of(st.sampled_from(["\x00", "\x01", "\x1b", "\x7f", "\x85", "\u2028", "\ufeff",
                                                 "\t", "\r", ":", "#", "&", "*", "!", "%", "@", "`", "|",
                                                 ">", "{", "[", "'", '"', "\\", "é", "😀"]),
                                st.characters(blacklist_categories=["Cs"])))
            arg = (ch, draw(st.floats(0, 1)))
        elif kind in ("truncate", "flip"):
            arg = draw(st.floats(0, 1))
        elif kind == "encoding":
            arg = draw(st.sampled_from(["latin-1", "utf-16", "utf-8-sig", "utf-32", "cp1252"]))
        elif kind == "laughs":
            arg = draw(st.integers(1, 9))
        elif kind == "nest":
            arg = (draw(st.sampled_from([2, 50, 99, 100, 101, 150, 1000, 20000])),
                   draw(st.sampled_from(["list", "map", "block"])), draw(st.booleans()))
        elif kind == "keys":
            # 50000 keys take ~8 s to validate on an idle core (bounded, but slow: long runs only)
            arg = draw(st.sampled_from([1, 100, 5000] + ([50000] if EXAMPLES else [])))
        elif kind == "size":
            arg = draw(st.sampled_from([2 * 1024 * 1024 - 200, 2 * 1024 * 1024 + 1, 3 * 1024 * 1024]))
        else:
            arg = draw(st.integers(0, 100))
        edits.append((kind, arg))
    return edits


def apply_text_edits(text: str, edits: list[tuple[str, Any]]) -> bytes:
    """``text`` with ``edits``; bytes, since some edits break the encoding."""
    raw: bytes | None = None
    for kind, arg in edits:
        if raw is not None:  # a byte-level edit came first: later ones work on its bytes' text
            text = raw.decode("utf-8", errors="surrogateescape")
            raw = None
        lines = text.splitlines()
        if kind == "line":
            line, at, indent = arg
            lines.insert(at % (len(lines) + 1), "  " * indent + line)
            text = "\n".join(lines) + "\n"
        elif kind == "dup" and lines:
            lines.insert(arg % len(lines), lines[arg % len(lines)])
            text = "\n".join(lines) + "\n"
        elif kind == "char":
            ch, where = arg
            i = int(where * len(text))
            text = text[:i] + ch + text[i:]
        elif kind == "laughs":
            text = _laughs(arg) + text
        elif kind == "nest":
            depth, style, top = arg
            text += (f"description: {_nest(depth, style)}\n" if top
                     else f"report:\n  plots: false\n  extra: {_nest(depth, style)}\n")
        elif kind == "merge":
            # an anchor on the kernel, merged into another mapping (errors must point at the merge)
            text = text.replace("kernel: {", "kernel: &k {", 1)
            targets = ["report:\n  <<: *k\n", "evaluate:\n  <<: *k\n  protocol: none\n",
                       "demonstrations:\n  <<: [*k, {type: files}]\n", "report:\n  <<: [*k, *k]\n"]
            text += targets[arg % len(targets)]
        elif kind == "anchor_swap":
            text = text.replace("[x, y]", "&o [x, y]", 1) + ["inputs: *o\n", "description: *o\n",
                                                            "report: *o\n", "outputs: *o\n"][arg % 4]
        elif kind == "keys":
            text += "policy_extra:\n" + "".join(f"  k{i}: {i}\n" for i in range(arg))
        elif kind == "size":
            text += "# " + "x" * arg + "\n"
        elif kind == "encoding":
            raw = text.replace("tiny", "tinyé").encode(arg, errors="replace")
        elif kind in ("truncate", "flip"):
            data = bytearray(text.encode("utf-8", errors="surrogateescape"))
            i = min(int(arg * len(data)), max(len(data) - 1, 0))
            if kind == "truncate":
                raw = bytes(data[:i])
            elif data:
                data[i] ^= 0xFF
                raw = bytes(data)
    return raw if raw is not None else text.encode("utf-8", errors="surrogateescape")


# ------------------------------------------------------------------ tests

@pytest.mark.parametrize("argv, rc, out, err", [
    (["run"], 2, "", "Traceback (most recent call last):\n  ...\nValueError: x\n"),
    (["run"], 3, "", "lfdkit: error: task.yaml:1:1: x\n"),
    (["run"], 2, "", ""),
    (["run"], 2, "", "lfdkit: error: something went wrong\n"),
    (["run"], 2, "", "lfdkit: error: task.yaml: bad\nand a second line\n"),
    (["run"], 0, "", "lfdkit: error: task.yaml: bad\n"),
    (["validate"], 1, "", "task.yaml:1:1: x\n"),
    (["validate"], 1, "a problem without a place\n", ""),
    (["validate"], 0, "task.yaml:1:1: warning: x\n", ""),
])
def test_the_properties_catch_violations(argv, rc, out, err):
    """The checks of :mod:`clifuzz` fail on outputs that break the properties."""
    with pytest.raises(AssertionError):
        check_output(Call(argv, rc, out, err), ("task.yaml",))


def test_the_properties_accept_good_outputs():
    check_output(Call(["run"], 2, "", "lfdkit: error: demos/d1.csv:7:9: column 'x': cannot read\n"), ())
    check_output(Call(["run"], 2, "", "lfdkit: error: a.yaml:2:1: foo: unknown key\na.yaml:3:1: bar: unknown key\n"), ())
    check_output(Call(["validate"], 0, "a.yaml:2:1: x: warning: y\na.yaml: ok\n", ""), ())


def test_the_snapshot_sees_every_change(tmp_path):
    (tmp_path / "a").write_text("1")
    (tmp_path / "out").mkdir()
    before = snapshot(tmp_path)
    (tmp_path / "out" / "x").write_text("in --out")
    assert outside(snapshot(tmp_path)) == outside(before)
    (tmp_path / "a").write_text("2")
    assert outside(snapshot(tmp_path)) != outside(before)
    (tmp_path / "a").unlink()
    (tmp_path / "a").symlink_to("/etc/passwd")
    assert outside(snapshot(tmp_path)) != outside(before)


def test_the_tiny_task_runs(template_out, capsys):
    """The unmutated task passes every property, into each kind of --out folder (the baseline
    that makes the fuzz tests able to fail)."""
    for mode in OUT_MODES:
        with world(template_out, mode) as box:
            box.task.write_text(TINY_TASK)
            v, r = run_and_check(capsys, box, mode)
            assert v.rc == 0
            assert r is not None
            if mode in ("absent", "lfdkit"):
                assert r.rc == 0, r.err
            elif mode == "foreign":
                assert r.rc == 2, "a non-empty folder lfdkit did not make was written into"


@fuzz_settings(30)
@given(edits=data_edits(), globs=glob_lists(), style=st.integers(0, 7), out_mode=st.sampled_from(OUT_MODES))
def test_edited_tiny_task(template_out, capsys, edits, globs, style, out_mode):
    task = yaml.safe_load(TINY_TASK)
    with world(template_out, out_mode) as box:
        task = apply_data_edits(task, edits, _expand_world(globs, box))
        try:
            text = dump(task, style)
        except (yaml.YAMLError, RecursionError):
            return  # not representable as YAML
        box.task.write_text(text, encoding="utf-8", errors="surrogateescape")
        run_and_check(capsys, box, out_mode)


@fuzz_settings(35)
@given(edits=text_edits(), out_mode=st.sampled_from(OUT_MODES))
def test_edited_tiny_task_text(template_out, capsys, edits, out_mode):
    with world(template_out, out_mode) as box:
        box.task.write_bytes(apply_text_edits(TINY_TASK, edits))
        run_and_check(capsys, box, out_mode)


@pytest.fixture(scope="module")
def repo_task_texts() -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(REPO_TASKS.glob("*.yaml"))}


@fuzz_settings(25)
@given(name=st.sampled_from(sorted(p.name for p in REPO_TASKS.glob("*.yaml"))), as_text=st.booleans(),
       edits=data_edits(), tedits=text_edits(), globs=glob_lists(), style=st.integers(0, 7))
def test_edited_repo_tasks_validate(repo_task_texts, capsys, name, as_text, edits, tedits, globs, style):
    """The repository's task files, mutated, through ``lfdkit validate`` (not run: they learn from
    hundreds of samples)."""
    with tempfile.TemporaryDirectory() as tmp:
        box = make_world(Path(tmp) / "world")
        shutil.copytree(REPO_TASKS / "data", box.proj / "data")
        if as_text:
            raw = apply_text_edits(repo_task_texts[name], tedits)
        else:
            task = apply_data_edits(yaml.safe_load(repo_task_texts[name]), edits, _expand_world(globs, box))
            try:
                raw = dump(task, style).encode("utf-8", errors="surrogateescape")
            except (yaml.YAMLError, RecursionError):
                return
        box.task.write_bytes(raw)
        with contextlib.chdir(box.world):
            run_and_check(capsys, box, "absent", run=False)


def test_validate_many_files_at_once(template_out, capsys):
    """Several broken files in one ``lfdkit validate``: one status, every line located."""
    with world(None, "absent") as box:
        files = []
        for i, edits in enumerate([[("laughs", 9)], [("nest", (20000, "list", True))], [("line", ("x: &a [*a]", 0, 0))],
                                   [("encoding", "latin-1")], [("keys", 20000)], [("line", ("seed: 1e999", 1, 0))]]):
            p = box.proj / f"t{i}.yaml"
            p.write_bytes(apply_text_edits(TINY_TASK, edits))
            files.append(str(p))
        c = call(capsys, ["validate", *files])
        check_output(c, sandbox_names(box) + tuple(Path(f).name for f in files))
        assert c.rc == 1


def test_a_key_with_control_characters_stays_one_line(capsys):
    """Reproducer: ``policy: {type: gp, kernel: {type: se}, "c\\nd": 1, "a\\x1b[31m": 2}``."""
    with world(None, "absent") as box:
        box.task.write_text(TINY_TASK.replace("  optimize: false\n", '  optimize: false\n  "c\\nd": 1\n'))
        c = call(capsys, ["validate", str(box.task)])
        assert c.rc == 1
        assert len(c.out.splitlines()) == 1, c.out
        box.task.write_text(TINY_TASK.replace("  optimize: false\n", '  optimize: false\n  "a\\x1b[31m": 1\n'))
        c = call(capsys, ["validate", str(box.task)])
        assert "\x1b" not in c.out, c.out


def test_a_test_fraction_that_leaves_no_test_demonstration_is_located(capsys):
    """Reproducer: the tiny task with ``evaluate: {protocol: train_test, test_fraction: 0.01}``."""
    with world(None, "absent") as box:
        box.task.write_text(TINY_TASK.replace("protocol: none", "protocol: train_test\n  test_fraction: 0.01"))
        run_and_check(capsys, box, "absent")


def test_a_resample_count_too_large_to_learn_is_refused_with_a_location(capsys):
    """Reproducer: the tiny task with ``resample: 100000``."""
    with world(None, "absent") as box:
        box.task.write_text(TINY_TASK.replace("seed: 1\n", "seed: 1\nresample: 100000\n"))
        run_and_check(capsys, box, "absent")


TASK_PATHS = ["missing", "folder", "fifo", "dev_zero", "dev_null", "link_shadow", "link_loop", "empty", "huge_sparse"]


@pytest.mark.parametrize("kind", TASK_PATHS)
def test_the_task_path_is_the_wrong_kind_of_file(capsys, kind):
    """``lfdkit validate`` / ``run`` on a task 'file' that is none: one located line, nothing written."""
    with world(None, "absent") as box:
        task = box.proj / "hostile.yaml"
        if kind == "folder":
            task.mkdir()
        elif kind == "fifo":
            os.mkfifo(task)
        elif kind == "dev_zero":
            task.symlink_to("/dev/zero")
        elif kind == "dev_null":
            task.symlink_to("/dev/null")
        elif kind == "link_shadow":
            task.symlink_to("/etc/shadow")
        elif kind == "link_loop":
            task.symlink_to(task)
        elif kind == "empty":
            task.write_bytes(b"")
        elif kind == "huge_sparse":
            with open(task, "wb") as f:
                f.truncate(1 << 30)
        v, r = run_and_check(capsys, box, "absent", task=task)
        assert v.rc in (1, 2) and r is not None and r.rc == 2
        assert not os.path.lexists(box.out)


OUT_PATHS = ["a_file", "the_task_folder", "link_to_task_folder", "below_a_file", "dev_null", "the_demos"]


@pytest.mark.parametrize("kind", OUT_PATHS)
def test_out_is_a_place_lfdkit_must_not_write(capsys, kind):
    """``--out`` naming the user's file, the task's own folder (directly or through a link), a path
    below a file, a device: refused in one located line, and nothing anywhere changed."""
    with world(None, "absent") as box:
        box.task.write_text(TINY_TASK)
        out = {"a_file": box.world / "user-notes.txt", "the_task_folder": box.proj,
               "link_to_task_folder": box.world / "out", "below_a_file": box.world / "user-notes.txt" / "out",
               "dev_null": Path("/dev/null"), "the_demos": box.proj / "demos"}[kind]
        if kind == "link_to_task_folder":
            out.symlink_to(box.proj)
        before = snapshot(box.world)
        c = call(capsys, ["run", str(box.task), "--out", str(out), "--quiet"])
        check_output(c, sandbox_names(box))
        assert c.rc == 2, f"lfdkit ran into {kind}: {c.err}"
        assert snapshot(box.world) == before


def test_a_task_file_linked_to_a_secret_does_not_echo_it(capsys):
    """Reproducer: ``ln -s /etc/shadow task.yaml; lfdkit validate task.yaml`` prints every line of it."""
    with world(None, "absent") as box:
        secret = box.world / "secret"
        secret.write_text("root:$6$salt$c2VjcmV0aGFzaA:20228:0:99999:7:::\ndaemon:*:20228:0:99999:7:::\n")
        box.task.symlink_to(secret)
        c = call(capsys, ["validate", str(box.task)])
        assert c.rc == 1
        assert "c2VjcmV0aGFzaA" not in c.out + c.err, c.out
