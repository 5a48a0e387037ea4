"""The lfdkit plumbing: spec validation (with the admittance stability check) and the plugin hook."""

from __future__ import annotations

import dataclasses
import warnings

import pytest

pytest.importorskip("lfdkit")

from pydantic import ValidationError  # noqa: E402

from lfdkit_tiago.admittance_stability import check_admittance_stability  # noqa: E402
from lfdkit_tiago.door_task import DOOR_ADMITTANCE  # noqa: E402
from lfdkit_tiago.spec import AdmittanceSpec, TiagoBackendSpec  # noqa: E402


def test_defaults_validate_without_warnings_and_match_the_door_tuning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        spec = TiagoBackendSpec()
    assert spec.type == "pybullet_tiago"
    adm = spec.admittance.model_dump()
    adm.pop("stability_test")
    assert adm == dataclasses.asdict(DOOR_ADMITTANCE)
    assert check_admittance_stability(DOOR_ADMITTANCE) == []


def test_extra_keys_and_bad_values_are_rejected():
    with pytest.raises(ValidationError):
        TiagoBackendSpec(door_radius=0.5)  # typo of door_radii
    with pytest.raises(ValidationError):
        TiagoBackendSpec(door_radii=[1.5])
    with pytest.raises(ValidationError):
        TiagoBackendSpec(door_radii=[0.2])
    with pytest.raises(ValidationError):
        TiagoBackendSpec(admittance={"c2": 2.0})


def test_unstable_admittance_warns_or_fails_when_strict():
    fast = {"c1": 40.0, "c4": 2.0}
    with pytest.warns(UserWarning, match=r"\(5\.40\)"):
        TiagoBackendSpec(admittance=fast)
    with pytest.raises(ValidationError, match=r"5\.40"):
        TiagoBackendSpec(admittance=fast, strict_stability=True)
    # the thesis' robot parameters fail (5.40) but pass the tighter profile test
    thesis = dict(mass=1.0, zeta=1.1, k_min=10.0, k_max=500.0, c1=20.0, c2=0.275, c3=1.5, c4=0.2, inertia=0.05,
                  k_min_rot=10.0, k_max_rot=500.0)
    with pytest.raises(ValidationError):
        TiagoBackendSpec(admittance=thesis, strict_stability=True)
    TiagoBackendSpec(admittance=dict(thesis, stability_test="profile"), strict_stability=True)


def test_plugin_hook_registers_the_backend_and_build_is_lazy():
    from lfdkit_tiago import plugin

    assert plugin.lfdkit_register_backends() == [TiagoBackendSpec]
    backend = TiagoBackendSpec(door_radii=[0.45]).build()
    assert hasattr(backend, "execute")
    cfg = backend.run_configs(80.0)[0]
    assert cfg.door.radius == 0.45 and cfg.admittance == DOOR_ADMITTANCE


def test_admittance_spec_is_a_closed_model():
    with pytest.raises(ValidationError):
        AdmittanceSpec(stiffness=3.0)


@pytest.mark.parametrize("bad, field", [
    ({"duration_s": 1e12}, "duration_s"), ({"settle_s": 1e12}, "settle_s"),
    ({"policy_samples": 10**12}, "policy_samples"), ({"frames": 10**9}, "frames"),
    ({"image_size": (100000, 100000)}, "image_size"), ({"door_mass": 1e12}, "door_mass"),
    ({"hinge_damping": 1e300}, "hinge_damping"), ({"hinge_friction": 1e12}, "hinge_friction"),
    ({"via_variance": 1e300}, "via_variance"), ({"via_variance": 1e-300}, "via_variance"),
    ({"via_points": "yes"}, "via_points"), ({"strict_stability": 1}, "strict_stability"),
    ({"admittance": {"mass": 1e300}}, "mass"), ({"admittance": {"c1": 1e300}}, "c1"),
    ({"adapt_period_s": 1e-12}, "adapt_period_s"), ({"adapt_period_s": 10.0}, "adapt_period_s"),
    ({"admittance": {"k_max": 10.0}}, "k_max"), ({"admittance": {"k_max_rot": 1.0}}, "k_max_rot"),
])
def test_absurd_values_are_errors_naming_the_setting(bad, field):
    """Huge/tiny values used to validate and then run for ages, exhaust memory or be a mere warning."""
    with pytest.raises(ValidationError, match=field):
        TiagoBackendSpec(**bad)


def test_stability_warning_is_located_at_the_setting_not_in_pydantic():
    with pytest.warns(UserWarning) as rec:
        TiagoBackendSpec(admittance={"c1": 40.0, "c4": 2.0})
    assert rec and all(w.filename == "execute.admittance" for w in rec)
    assert "strict_stability" in str(rec[0].message)


def test_validate_refuses_a_task_without_the_door_outputs(tmp_path):
    from pathlib import Path

    from lfdkit.errors import SpecError
    from lfdkit.spec.validate import load_task_file

    door = (Path(__file__).resolve().parents[3] / "tasks" / "door.yaml").read_text()
    assert "outputs: [x, z, theta]" in door
    path = tmp_path / "door.yaml"
    path.write_text(door.replace("outputs: [x, z, theta]", "outputs: [x, y, theta]"))
    with pytest.raises(SpecError) as info:
        load_task_file(path)
    (line,) = info.value.problems
    assert ": execute: the task's outputs ['x', 'y', 'theta'] lack z" in line
    assert TiagoBackendSpec().task_problems(type("T", (), {"outputs": ["theta", "x", "z"]})()) == []
