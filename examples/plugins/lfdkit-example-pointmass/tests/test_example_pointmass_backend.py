"""The point_mass backend passes lfdkit's backend contract."""

from lfdkit.testing import PointMassPolicy, check_backend
from lfdkit_example_pointmass.plugin import PointMassSpec


def test_point_mass_contract(tmp_path):
    metrics = check_backend(PointMassSpec(), tmp_path, outputs=["x", "y"])
    assert (tmp_path / "point_mass.csv").is_file()
    assert metrics["point_mass_final_error"] < 0.05


def test_point_mass_follows_a_line(tmp_path):
    policy = PointMassPolicy(start=[0.0], goal=[1.0])
    metrics = check_backend({"type": "point_mass", "steps": 2000}, tmp_path, policy=policy)
    assert metrics["point_mass_rmse"] < 0.1
