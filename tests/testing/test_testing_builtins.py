"""Every built-in component of every kind passes its contract suite (lfdkit.testing), run over the
registry: a new built-in without an example mapping here fails until it gets one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from lfdkit.registry import get_registry
from lfdkit.testing import (
    check_adaptation,
    check_aligner,
    check_interface,
    check_metric,
    check_policy,
    check_protocol,
    check_uncertainty,
    example_demonstrations,
)


def _builtin(kind: str) -> list[str]:
    return sorted(n for n, e in get_registry().entries[kind].items() if e.package == "lfdkit")


#: small, quick settings of each built-in (kernels: tests/gp/test_kernel_contract.py)
POLICIES: dict[str, dict[str, Any]] = {
    "gp": {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3}, "maxiter": 50, "restarts": 0},
    "lmc": {"type": "lmc", "kernels": [{"type": "se", "lengthscale": 0.3}], "maxiter": 50, "restarts": 0},
    "gp_derivative": {"type": "gp_derivative", "kernel": {"type": "se", "lengthscale": 0.3}, "maxiter": 50,
                      "restarts": 0},
    "sparse_gp": {"type": "sparse_gp", "kernel": {"type": "se", "lengthscale": 0.3}, "inducing": 8,
                  "maxiter": 50},
}
UNCERTAINTIES: dict[str, dict[str, Any]] = {
    "homoscedastic": {"type": "homoscedastic"},
    "heteroscedastic": {"type": "heteroscedastic", "max_iter": 3},
}
ALIGNERS: dict[str, dict[str, Any]] = {"dtw": {"type": "dtw"}}
ADAPTATIONS: dict[str, dict[str, Any]] = {
    "via_points": {"type": "via_points", "points": [{"input": 0.5, "output": [0.1, None]}]},
    "product": {"type": "product"},
}
INTERFACES: dict[str, dict[str, Any]] = {
    "lasa": {"type": "lasa", "resample": 40},
    "files": {"type": "files", "paths": ["demos/*.npz"]},
    "synthetic_door": {"type": "synthetic_door", "samples": 30, "radii": [0.5]},
    "letters": {"type": "letters", "letters": ["C"], "sizes": [2], "demos": [0, 1], "subsample": 25},
}
PROTOCOLS: dict[str, str] = {  # extra evaluate lines
    "leave_one_out": "",
    "train_test": "  test_fraction: 0.25\n",
    "online_adaptation": "  holdout: {demo: [3]}\n",
}


def _example(table: dict[str, Any], kind: str, name: str) -> Any:
    assert name in table, f"built-in {kind} {name!r} has no contract example in {__file__}: add one"
    return table[name]


@pytest.mark.parametrize("name", _builtin("policy"))
def test_builtin_policy_contract(name: str, tmp_path: Path) -> None:
    check_policy(_example(POLICIES, "policy", name), tmp_path / "policy")


@pytest.mark.parametrize("name", _builtin("uncertainty"))
def test_builtin_uncertainty_contract(name: str, tmp_path: Path) -> None:
    check_uncertainty(_example(UNCERTAINTIES, "uncertainty", name), tmp_path / "policy")


@pytest.mark.parametrize("name", _builtin("aligner"))
def test_builtin_aligner_contract(name: str) -> None:
    check_aligner(_example(ALIGNERS, "aligner", name))


@pytest.mark.parametrize("name", _builtin("adaptation"))
def test_builtin_adaptation_contract(name: str, tmp_path: Path) -> None:
    check_adaptation(_example(ADAPTATIONS, "adaptation", name), tmp_path / "adapted")


@pytest.mark.parametrize("name", _builtin("interface"))
def test_builtin_interface_contract(name: str, tmp_path: Path) -> None:
    from lfdkit.data.formats import write_npz

    (tmp_path / "demos").mkdir()
    for d in example_demonstrations():
        write_npz(d, tmp_path / "demos" / f"{d.name}.npz")
    check_interface(_example(INTERFACES, "interface", name), base_dir=tmp_path)


def test_the_files_interface_check_covers_the_missing_file() -> None:
    from lfdkit.testing.interfaces import file_fields
    from lfdkit.testing._common import as_spec

    assert file_fields(as_spec("interface", INTERFACES["files"])) == ["paths"]
    assert file_fields(as_spec("interface", INTERFACES["lasa"])) == []


@pytest.mark.parametrize("name", _builtin("metric"))
def test_builtin_metric_contract(name: str) -> None:
    check_metric(get_registry().component("metric", name))


@pytest.mark.slow
@pytest.mark.parametrize("name", _builtin("protocol"))
def test_builtin_protocol_contract(name: str, tmp_path: Path) -> None:
    check_protocol(name, tmp_path, evaluate=_example(PROTOCOLS, "protocol", name))
