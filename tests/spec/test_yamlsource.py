"""Hostile task files are refused while loading, fast, with FILE:LINE:COL (lfdkit.spec.yamlsource)."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any, Callable

import pytest

from lfdkit.errors import SpecError
from lfdkit.spec import yamlsource
from lfdkit.spec.validate import load_task_file
from lfdkit.spec.yamlsource import load_yaml, parse_yaml
from tests.conftest import VALID_TASK


def within(seconds: float, fn: Callable[[], Any]) -> Any:
    """``fn()``'s result or exception, failing when it takes longer than ``seconds`` (the old
    code hung for minutes on some of these inputs; a daemon thread does not keep pytest up)."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            box["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    start = time.perf_counter()
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still running after {seconds} s"
    box["elapsed"] = time.perf_counter() - start
    return box


def one_problem(box: dict[str, Any]) -> str:
    exc = box.get("error")
    assert isinstance(exc, SpecError), f"expected a SpecError, got {exc!r}"
    (line,) = exc.problems
    assert "\n" not in line
    return line


def laughs(levels: int = 9) -> str:
    """Nine lines, each an anchor holding nine aliases of the line before (~300 bytes)."""
    names = "abcdefghijklmnopqrstuvwxyz"
    lines = ["a: &a [x,x,x,x,x,x,x,x,x]"]
    lines += [f"{names[i]}: &{names[i]} [" + ",".join([f"*{names[i - 1]}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def test_billion_laughs_refused_fast_at_the_alias(tmp_path: Path) -> None:
    text = laughs()
    assert len(text.encode()) < 330 and text.count("\n") == 9
    path = tmp_path / "laughs.yaml"
    path.write_text(text)
    box = within(20, lambda: load_task_file(path))
    line = one_problem(box)
    assert box["elapsed"] < 1.0, box["elapsed"]
    # refused at the first alias that crosses the limit: line 6 holds 9 x 66430 values
    assert line.startswith(f"{path}:6:11: (yaml): more than {yamlsource.MAX_NODES} values"), line


def test_self_referencing_alias_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "self.yaml"
    path.write_text("name: &a [*a]\n")
    line = one_problem(within(10, lambda: load_task_file(path)))
    assert line == (f"{path}:1:11: (yaml): alias *a is inside the collection it names, which would make "
                    "recursive data; a task file cannot hold that")


def test_self_merge_is_refused() -> None:
    line = one_problem(within(10, lambda: parse_yaml("m: &m {a: 1, <<: *m}\n", "t.yaml")))
    assert line.startswith("t.yaml:1:18: (yaml): alias *m is inside the collection it names"), line


@pytest.mark.parametrize("levels", [yamlsource.MAX_DEPTH + 1, 600, 1500])
def test_deep_block_nesting_is_one_line(levels: int) -> None:
    text = "name: x\nd:\n" + "".join(" " * (i + 1) + f"k{i}:\n" for i in range(levels))
    line = one_problem(within(20, lambda: parse_yaml(text, "deep.yaml")))
    assert f"(yaml): nested deeper than {yamlsource.MAX_DEPTH} levels" in line, line
    # the top level is 1, d: 2, ...: the first mapping past the limit opens on line MAX_DEPTH + 2
    assert line.startswith(f"deep.yaml:{yamlsource.MAX_DEPTH + 2}:"), line


@pytest.mark.parametrize("levels", [yamlsource.MAX_DEPTH + 1, 900, 3000])
def test_deep_flow_nesting_is_one_line(levels: int) -> None:
    text = "name: x\nd: " + "[" * levels + "]" * levels + "\n"
    line = one_problem(within(20, lambda: parse_yaml(text, "deep.yaml")))
    assert line.startswith("deep.yaml:2:"), line
    assert "nest" in line and "(yaml)" in line, line


def test_depth_counted_through_aliases_and_merges() -> None:
    # 60 levels in the anchor, then aliased 60 levels deep: 120 levels of data
    inner = "[" * 60 + "]" * 60
    outer = "[" * 60 + "*a" + "]" * 60
    line = one_problem(within(10, lambda: parse_yaml(f"a: &a {inner}\nb: {outer}\n", "t.yaml")))
    assert line.startswith("t.yaml:2:64: (yaml): alias *a nests values deeper than"), line
    chain = "m0: &m0 {x: 1}\n" + "".join(f"m{i}: &m{i} {{<<: *m{i - 1}, y{i}: 1}}\n" for i in range(1, 150))
    line = one_problem(within(10, lambda: parse_yaml(chain, "t.yaml")))
    assert "nests values deeper than" in line, line


def test_many_values_without_aliases(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(yamlsource, "MAX_NODES", 1000)
    line = one_problem(within(10, lambda: parse_yaml("a: [" + ",".join(["1"] * 1000) + "]\n", "t.yaml")))
    assert line.startswith("t.yaml:1:") and "more than 1000 values" in line, line
    assert parse_yaml("a: [" + ",".join(["1"] * 990) + "]\n").data["a"] == [1] * 990


def test_aliases_below_the_limit_still_load() -> None:
    data = parse_yaml(laughs(4)).data
    assert len(data["d"]) == 9 and data["d"][0][0][0] == ["x"] * 9


def test_too_large_file(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_bytes(b"name: x\n" + b"# padding\n" * (yamlsource.MAX_BYTES // 10 + 1))
    line = one_problem(within(10, lambda: load_yaml(path)))
    assert line.startswith(f"{path}: ") and "too large for a task file" in line, line


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifo_task_file_does_not_hang(tmp_path: Path) -> None:
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    line = one_problem(within(10, lambda: load_yaml(path)))
    assert line == f"{path}: is a FIFO (named pipe); expected a task file (YAML) (a regular file)"


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_dev_zero_task_file() -> None:
    line = one_problem(within(10, lambda: load_yaml("/dev/zero")))
    assert line == "/dev/zero: is a device; expected a task file (YAML) (a regular file)"


def test_huge_integer_is_located() -> None:
    line = one_problem(within(10, lambda: parse_yaml("name: x\nseed: " + "9" * 5000 + "\n", "t.yaml")))
    assert line == "t.yaml:2:7: (yaml): an integer of more than 400 digits"


def test_latin1_task_file_has_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(VALID_TASK.replace("seed: 1", "seed: 1\ndescription: café €").encode("utf-8")
                     .replace(b"caf\xc3\xa9", b"caf\xe9"))
    line = one_problem(within(10, lambda: load_task_file(path)))
    assert line == (f"{path}:3:17: (yaml): byte 0xe9 is not UTF-8; a task file is UTF-8 text "
                    "(save it as UTF-8)")


def test_error_in_a_merged_value_points_at_the_merging_mapping(tmp_path: Path) -> None:
    text = VALID_TASK.replace("policy:\n  type: gp\n", "policy:\n  <<: *base\n").replace(
        "  noise: 0.01\n", "") + "base: &base\n  type: gp\n  noise: -1\n"
    # the anchor must come first: move 'base' to the top
    text = "base: &base\n  type: gp\n  noise: -1\n" + text.replace("base: &base\n  type: gp\n  noise: -1\n", "")
    path = tmp_path / "merge.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_task_file(path)
    lines = info.value.problems
    merge_line = text.splitlines().index("  <<: *base") + 1
    assert f"{path}:{merge_line}:3: policy.noise: Input should be greater than 0, got -1" in lines, lines
    assert f"{path}:1:1: base: unknown key" in lines, lines


def test_own_keys_beside_a_merge_keep_their_lines() -> None:
    text = "b: &b {x: 1}\nm:\n  <<: *b\n  y: 2\n"
    src = parse_yaml(text)
    assert src.data["m"] == {"x": 1, "y": 2}
    assert src.position(("m", "y")) == (4, 6, "m.y")
    assert src.position(("m", "x")) == (3, 3, "m.x")


def test_many_unknown_keys_validate_in_linear_time(tmp_path: Path) -> None:
    n = 50_000
    path = tmp_path / "many.yaml"
    path.write_text(VALID_TASK + "".join(f"unknown{i}: 1\n" for i in range(n)))
    box = within(60, lambda: load_task_file(path))
    exc = box["error"]
    assert isinstance(exc, SpecError) and len(exc.problems) == n
    assert exc.problems[-1] == f"{path}:{VALID_TASK.count(chr(10)) + n}:1: unknown{n - 1}: unknown key"
    assert box["elapsed"] < 30, box["elapsed"]  # was > 60 s (quadratic key lookup); ~6 s shared 2 cores


def test_pure_python_parser_has_the_same_bounds() -> None:
    """Without libyaml the pure-Python reader/scanner/parser feed the same bounded composer."""
    import subprocess
    import sys

    code = ("import sys; sys.modules['yaml._yaml'] = None\n"
            "from lfdkit.spec import yamlsource as y\n"
            "from lfdkit.errors import SpecError\n"
            "assert y._EVENTS[0].__name__ == 'Reader', y._EVENTS\n"
            "for text in (sys.argv[1], 'name: &a [*a]\\n', 'd: ' + '[' * 150 + ']' * 150):\n"
            "    try:\n"
            "        y.parse_yaml(text, 't.yaml')\n"
            "    except SpecError as e:\n"
            "        print(e.problems[0])\n"
            "print(y.parse_yaml('b: &b {x: 1}\\nm: {<<: *b, y: 1e-3}\\n').data)\n")
    out = subprocess.run([sys.executable, "-c", code, laughs()], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("t.yaml:6:11: (yaml): more than"), lines
    assert lines[1].startswith("t.yaml:1:11: (yaml): alias *a is inside"), lines
    assert lines[2].startswith("t.yaml:1:103: (yaml): nested deeper than 100 levels"), lines
    assert lines[3] == "{'b': {'x': 1}, 'm': {'x': 1, 'y': 0.001}}"
