"""The run summary on the terminal: fit warnings (hyperparameters at a bound) are printed."""

from __future__ import annotations

from pathlib import Path

from lfdkit.report.console import fit_warning_lines, print_summary


def test_fit_warnings_are_printed(capsys, tmp_path: Path) -> None:
    line = "outputs[0]: kernel.0(se3).lengthscale = 0.2828 is at its upper bound 0.2828: set by the bound"
    report = {"task": "t", "metrics": {"rmse": 0.1}, "details": {"fit": {"warnings": [line]}}}
    assert fit_warning_lines(report) == [line]
    print_summary(report, tmp_path)
    out = capsys.readouterr().out
    assert f"warning: fit: {line}" in out.replace("\n", "")
    assert fit_warning_lines({"task": "t", "metrics": {}}) == []
