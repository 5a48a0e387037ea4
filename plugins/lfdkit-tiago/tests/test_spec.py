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
