"""SE(3) kernels (6.29)-(6.33): closed forms against scipy Rotation, positive definiteness, the
default (chordal) metric and the refusal of indefinite metrics."""

import math
import warnings

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

import lfdkit
from lfdkit.errors import SpecError
from lfdkit.gp.kernels.se3 import (DEFAULT_METRIC, PD_LENGTHSCALE_LIMIT, POSITIVE_DEFINITE, NotPositiveDefiniteWarning,
                                   SE3Dot, SE3Stationary, pd_hints, rotation_distance)
from lfdkit.lie.so3 import random_rotations
from lfdkit.testing.kernels import check_kernel


def _poses(n, seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(n, random_state=rng)
    v = rng.standard_normal((n, 3))
    return R, v, np.concatenate([R.as_rotvec(), v], 1)


#: the geodesic kernels are indefinite: every use of them opts in
SO3 = {"metric": "so3", "allow_indefinite": True}


def test_se_form_is_6_33():
    R1, v1, s1 = _poses(15, 0)
    R2, v2, s2 = _poses(11, 1)
    k = SE3Stationary(lengthscale=0.2, variance=1.7, rho=(0.3, 0.7), **SO3)  # bound 0.45 sqrt(0.3) = 0.246
    dg = np.array([[(a.inv() * b).magnitude() for b in R2] for a in R1])
    dv2 = ((v1[:, None] - v2[None]) ** 2).sum(-1)
    ref = 1.7 * np.exp(-0.3 * dg**2 / (2 * 0.2**2)) * np.exp(-0.7 * dv2 / (2 * 0.2**2))
    np.testing.assert_allclose(k(s1, s2), ref, rtol=1e-9, atol=1e-12)


def test_default_is_the_chordal_metric_of_rotation_matrices():
    """The default kernel: SE of sqrt(rho1 |R - R'|_F^2 / 2 + rho2 |v - v'|^2), a Euclidean distance."""
    R1, v1, s1 = _poses(15, 0)
    R2, v2, s2 = _poses(11, 1)
    k = SE3Stationary(lengthscale=0.7, variance=1.7, rho=(0.3, 0.7))
    assert k.metric == DEFAULT_METRIC == "chordal" and k.is_positive_definite
    dR2 = ((R1.as_matrix()[:, None] - R2.as_matrix()[None]) ** 2).sum((-1, -2))
    dv2 = ((v1[:, None] - v2[None]) ** 2).sum(-1)
    ref = 1.7 * np.exp(-(0.3 * dR2 / 2 + 0.7 * dv2) / (2 * 0.7**2))
    np.testing.assert_allclose(k(s1, s2), ref, rtol=1e-9, atol=1e-12)
    dg = np.array([[(a.inv() * b).magnitude() for b in R2] for a in R1])
    np.testing.assert_allclose(rotation_distance(torch.as_tensor(s1[:, :3]), torch.as_tensor(s2[:, :3])).numpy(),
                               2 * np.sin(dg / 2), atol=1e-12)


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
def test_matern_form_on_pose_distance(nu):
    from lfdkit.gp.kernels.stationary import Matern
    from lfdkit.lie.se3 import pose_distance

    _, _, s1 = _poses(9, 2)
    _, _, s2 = _poses(7, 3)
    k = SE3Stationary(form="matern", nu=nu, lengthscale=0.2, variance=0.8)
    d = pose_distance(s1[:, None], s2[None], (0.5, 0.5), metric="chordal")
    # the Matérn profile of sklearn-convention Matern on a 1-D input at distance d
    ref = Matern(nu, 0.2, 0.8)(d.reshape(-1, 1), np.zeros((1, 1))).reshape(d.shape)
    np.testing.assert_allclose(k(s1, s2), ref, rtol=1e-9, atol=1e-12)


def test_rotation_only_and_quaternion_metric():
    R1, _, s1 = _poses(10, 4)
    k = SE3Stationary(lengthscale=0.3, rho=(1.0, 0.0), **SO3)
    dg = np.array([[(a.inv() * b).magnitude() for b in R1] for a in R1])
    np.testing.assert_allclose(k(s1[:, :3]), np.exp(-dg**2 / (2 * 0.09)), atol=1e-12)
    # the representative does not matter for so3; r and -(2 pi - |r|) r/|r| are the same rotation
    r = s1[:, :3]
    th = np.linalg.norm(r, axis=1, keepdims=True)
    alt = -r / th * (2 * np.pi - th)
    np.testing.assert_allclose(k(alt, r), k(r), atol=1e-10)
    kq = SE3Stationary(lengthscale=0.3, metric="quaternion", rho=(1.0, 0.0), allow_indefinite=True)
    from lfdkit.lie.so3 import quaternion_arc_distance

    dq = quaternion_arc_distance(r[:, None], r[None])
    np.testing.assert_allclose(kq(r), np.exp(-dq**2 / (2 * 0.09)), atol=1e-12)


def test_dot_form_6_29():
    from lfdkit.lie.se3 import canonical_pose

    _, _, s1 = _poses(8, 5)
    s1[0, :3] = [0, 0, -np.pi]
    k = SE3Dot(variance=2.0, bias=0.5, rho=(0.25, 0.75))
    c = canonical_pose(s1)
    ref = 0.5 + 2.0 * (0.25 * c[:, :3] @ c[:, :3].T + 0.75 * c[:, 3:] @ c[:, 3:].T)
    np.testing.assert_allclose(k(s1), ref, atol=1e-12)
    np.testing.assert_allclose(k.diag(s1), np.diag(ref), atol=1e-12)


def _min_eig_ratio(k, X):
    ev = np.linalg.eigvalsh(k(X))
    return ev.min() / ev.max()


FORMS = [("se", 2.5), ("matern", 0.5), ("matern", 1.5), ("matern", 2.5)]


@pytest.mark.parametrize("form, nu", FORMS)
def test_default_kernel_is_psd_at_every_lengthscale(form, nu):
    """The chordal metric is a Euclidean distance (Schoenberg): Gram matrices on 300 Haar rotations
    are PSD at lengthscales where the geodesic kernel is clearly indefinite."""
    X = random_rotations(300, np.random.default_rng(6))
    for ell in (1.5, 5.0):
        k = SE3Stationary(form=form, nu=nu, lengthscale=ell, rho=(1.0, 0.0))
        assert k.pd_hint is None and k.lengthscale.bounds[1] == 1e5
        assert _min_eig_ratio(k, X) >= -1e-12, (form, nu, ell)
    with pytest.warns(NotPositiveDefiniteWarning):
        geo = SE3Stationary(form=form, nu=nu, lengthscale=5.0, rho=(1.0, 0.0), bounds={"lengthscale": (1e-5, 10.0)},
                            **SO3)
        assert _min_eig_ratio(geo, X) < -1e-6


@pytest.mark.parametrize("form, nu, ell", [("se", 2.5, 3.0), ("matern", 1.5, 2.0), ("matern", 2.5, 2.0),
                                         ("matern", 0.5, 2.0)])
def test_quaternion_metric_on_rotations_near_pi(form, nu, ell):
    """(6.30) on SO(3) is the S^3 kernel restricted to the w >= 0 hemisphere, which keeps nearly
    antipodal pairs (angle ~pi about u and about -u): there SE and Matérn 3/2, 5/2 have negative
    Gram eigenvalues; Matérn 1/2 (positive definite on S^3) stays PSD."""
    rng = np.random.default_rng(12)
    axes = np.concatenate([[0, 0, 1] + 0.3 * rng.standard_normal((150, 3)), [0, 0, -1] + 0.3 * rng.standard_normal((150, 3))])
    X = axes / np.linalg.norm(axes, axis=1, keepdims=True) * (np.pi - 0.3 * rng.random(300))[:, None]
    k = SE3Stationary(form=form, nu=nu, lengthscale=ell, rho=(1.0, 0.0), metric="quaternion", allow_indefinite=True,
                      bounds={"lengthscale": (1e-5, 10.0)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotPositiveDefiniteWarning)
        ratio = _min_eig_ratio(k, X)
    if nu == 0.5 and form == "matern":
        assert k.is_positive_definite and ratio >= -1e-12
    else:
        assert not k.is_positive_definite and ratio < -1e-7


def test_psd_on_random_rotations_at_the_limit_and_not_above():
    """Opted-in geodesic kernels at their limit: smallest/largest eigenvalue >= -1e-10."""
    rng = np.random.default_rng(6)
    X = random_rotations(400, rng)
    for form, nu in FORMS:
        prof = "se" if form == "se" else nu
        limit = PD_LENGTHSCALE_LIMIT[("so3", prof)]
        k = SE3Stationary(form=form, nu=nu, lengthscale=limit, rho=(1.0, 0.0), **SO3)
        assert not k.is_positive_definite and k.within_pd_limit and k.pd_hint is None
        assert _min_eig_ratio(k, X) >= -1e-10, (form, nu)
    # SE on the SO(3) geodesic at lengthscale 1.5: clearly indefinite
    with pytest.warns(NotPositiveDefiniteWarning):
        big = SE3Stationary(lengthscale=1.5, rho=(1.0, 0.0), bounds={"lengthscale": (1e-5, 10.0)}, **SO3)
        assert _min_eig_ratio(big, X) < -1e-4


def test_pose_psd_with_translations_at_default_bound():
    rng = np.random.default_rng(7)
    X = np.concatenate([random_rotations(300, rng), rng.standard_normal((300, 3))], 1)
    for form, nu in [("se", 2.5), ("matern", 1.5), ("matern", 2.5)]:
        k = SE3Stationary(form=form, nu=nu, **SO3)
        k.lengthscale.set_value(k.default_upper_bound())
        assert k.within_pd_limit and k.pd_hint is None
        assert _min_eig_ratio(k, X) >= -1e-10
        k = SE3Stationary(form=form, nu=nu, lengthscale=2.0)  # chordal: no bound needed
        assert _min_eig_ratio(k, X) >= -1e-12


def test_indefinite_metrics_are_refused_without_opt_in():
    for metric, form, nu in [("so3", "se", 2.5), ("so3", "matern", 0.5), ("quaternion", "se", 2.5),
                             ("quaternion", "matern", 2.5)]:
        with pytest.raises(ValueError, match="not positive definite at any lengthscale.*allow_indefinite"):
            SE3Stationary(form=form, nu=nu, metric=metric)
        with pytest.raises(SpecError, match="not positive definite at any lengthscale"):
            lfdkit.build("kernel", {"type": "se3", "form": form, "nu": nu, "metric": metric})
        k = lfdkit.build("kernel", {"type": "se3", "form": form, "nu": nu, "metric": metric, "allow_indefinite": True})
        assert not k.is_positive_definite and k.to_spec()["allow_indefinite"] is True
    # positive definite pairs, and rho1 = 0 (the rotation is not used), need no opt-in
    assert SE3Stationary(form="matern", nu=0.5, metric="quaternion").is_positive_definite
    assert SE3Stationary(metric="so3", rho=(0.0, 1.0)).is_positive_definite
    from lfdkit.builtins.structured_kernels import SE3Spec

    assert SE3Spec.positive_definite == POSITIVE_DEFINITE  # the spec's copy of the table


def test_validate_points_at_the_metric_line(tmp_path):
    from lfdkit.spec.validate import load_task_file

    path = tmp_path / "task.yaml"
    path.write_text("name: t\ninputs: [{name: pose, type: se3}]\noutputs: [y]\ndemonstrations: {type: files, "
                    "paths: [d.npz]}\npolicy:\n  type: gp\n  kernel:\n    type: se3\n    form: matern\n"
                    "    metric: so3\n    active_dims: [pose]\n")
    with pytest.raises(SpecError) as info:
        load_task_file(path)
    (line,) = [p for p in info.value.problems if "metric" in p]
    assert line.startswith(f"{path}:10:13: policy.kernel.metric:") and "allow_indefinite" in line
    assert "\n" not in line


def test_default_metrics():
    """Kernels default to the chordal metric (positive definite); distances to the SO(3) geodesic;
    (6.30) is never a default."""
    import inspect

    from lfdkit.builtins.structured_kernels import SE3Spec
    from lfdkit.lie.se3 import pose_distance
    from lfdkit.lie.so3 import geodesic_distance

    assert SE3Stationary().metric == SE3Spec().metric == "chordal"
    assert lfdkit.build("kernel", {"type": "se3"}).metric == "chordal"
    assert inspect.signature(rotation_distance).parameters["metric"].default == "chordal"
    assert inspect.signature(pose_distance).parameters["metric"].default == "so3"
    _, _, s1 = _poses(20, 11)
    _, _, s2 = _poses(20, 12)
    np.testing.assert_allclose(pose_distance(s1, s2, (1.0, 0.0)), geodesic_distance(s1[:, :3], s2[:, :3]), atol=1e-12)


def test_default_bound_keeps_the_optimiser_in_the_pd_range():
    assert SE3Stationary(rho=(0.5, 0.5)).lengthscale.bounds[1] == 1e5  # chordal: PD everywhere
    k = SE3Stationary(rho=(0.5, 0.5), **SO3)
    assert k.lengthscale.bounds[1] == pytest.approx(0.45 * math.sqrt(0.5))
    assert SE3Stationary(rho=(0.0, 1.0), **SO3).lengthscale.bounds[1] == 1e5
    assert SE3Stationary(metric="quaternion", form="matern", nu=0.5).lengthscale.bounds[1] == 1e5


def test_outside_the_range_warns_and_hints():
    k = SE3Stationary(lengthscale=1.0, rho=(1.0, 0.0), bounds={"lengthscale": (1e-5, 10.0)}, **SO3)
    assert not k.is_positive_definite and not k.within_pd_limit
    assert "metric: chordal" in k.pd_hint and "lengthscale <= 0.45" in k.pd_hint
    from lfdkit.gp.kernels import SE

    assert pd_hints(SE(1.0) * k) == [k.pd_hint]
    X = random_rotations(50, np.random.default_rng(8))
    with pytest.warns(NotPositiveDefiniteWarning, match="is not positive definite"):
        k(X)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        k(X)  # warns once per kernel


def test_gp_cholesky_fails_outside_the_range_inside_it_works():
    from lfdkit.errors import NotPositiveDefiniteError
    from lfdkit.policies.gp import GPPolicy

    rng = np.random.default_rng(9)
    X = random_rotations(300, rng)
    y = np.sin(X[:, 0])
    bad = SE3Stationary(lengthscale=3.0, rho=(1.0, 0.0), bounds={"lengthscale": (1e-5, 10.0)}, **SO3)
    pol = GPPolicy(bad, noise=1e-9, optimize=False, noise_fixed=True, noise_bounds=(1e-12, 1.0), normalize_y=False)
    with pytest.warns(NotPositiveDefiniteWarning), pytest.raises(NotPositiveDefiniteError):
        pol.fit(X, y)
    good = GPPolicy(SE3Stationary(rho=(1.0, 0.0), **SO3), noise=1e-3, restarts=0, maxiter=30)
    good.fit(X, y)
    assert good.gps[0].kernel.lengthscale.numpy() <= 0.45 + 1e-12
    # the default kernel at the same lengthscale and noise: positive definite, the Cholesky works
    chordal = SE3Stationary(lengthscale=3.0, rho=(1.0, 0.0))
    GPPolicy(chordal, noise=1e-9, optimize=False, noise_fixed=True, noise_bounds=(1e-12, 1.0),
             normalize_y=False).fit(X, y)


def test_spec_build_and_round_trip():
    k = lfdkit.build("kernel", {"type": "se3", "form": "matern", "nu": 1.5, "lengthscale": 0.3,
                                "rho": [0.8, 0.2], "metric": "quaternion", "allow_indefinite": True})
    assert isinstance(k, SE3Stationary) and k.rho == (0.8, 0.2)
    again = lfdkit.build("kernel", k.to_spec())
    assert again.to_spec() == k.to_spec()
    default = lfdkit.build("kernel", {"type": "se3", "lengthscale": 3.0})
    assert "allow_indefinite" not in default.to_spec() and default.to_spec()["metric"] == "chordal"
    assert lfdkit.build("kernel", default.to_spec()).to_spec() == default.to_spec()
    with pytest.raises(SpecError, match="sum to 1"):
        lfdkit.build("kernel", {"type": "se3", "rho": [0.5, 0.6]})
    with pytest.raises(ValueError, match="6 columns"):
        k(np.zeros((3, 4)))


def test_failing_cholesky_names_the_pd_range() -> None:
    """A GP on an SE(3) kernel outside its PD lengthscale range fails with the kernel's hint."""
    import warnings

    import lfdkit
    from lfdkit.errors import NotPositiveDefiniteError

    k = lfdkit.build("kernel", {"type": "se3", "lengthscale": 2.0, "bounds": {"lengthscale": [1e-3, 10]}, **SO3})
    rng = np.random.default_rng(0)
    X = k.example_inputs(300, rng)
    gp = lfdkit.build("policy", {"type": "gp", "kernel": k.to_spec(), "noise": 1e-9, "optimize": False,
                                 "noise_bounds": [1e-12, 1.0], "normalize_y": False})
    with warnings.catch_warnings(), pytest.raises(NotPositiveDefiniteError, match="use metric: chordal"):
        warnings.simplefilter("ignore")
        gp.fit(X, rng.standard_normal((300, 1)))


@pytest.mark.parametrize("form, nu", [("se", 2.5), ("matern", 1.5), ("matern", 2.5)])
def test_default_lengthscale_starts_inside_the_pd_bound(form, nu):
    """With a small rho1 the bound limit * sqrt(rho1) is below 0.2: the default start is clipped."""
    from lfdkit.policies.gp import GPPolicy

    k = SE3Stationary(form=form, nu=nu, rho=(0.1, 0.9), **SO3)
    lo, hi = k.lengthscale.bounds
    assert hi < 0.2 and k.lengthscale.tolist() == pytest.approx(hi / 1.01, rel=1e-12)
    assert k.within_pd_limit and k.pd_hint is None
    with warnings.catch_warnings():
        warnings.simplefilter("error", NotPositiveDefiniteWarning)
        check_kernel(k)
    assert SE3Stationary(rho=(0.9, 0.1), **SO3).lengthscale.tolist() == pytest.approx(0.2)  # inside: unchanged
    assert SE3Stationary(rho=(0.1, 0.9)).lengthscale.tolist() == pytest.approx(0.2)  # chordal: not clipped
    rng = np.random.default_rng(10)
    X = k.example_inputs(200, rng)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NotPositiveDefiniteWarning)
        assert _min_eig_ratio(k, X) >= -1e-10
        pol = GPPolicy(k, noise=1e-6, optimize=False, noise_bounds=(1e-8, 1.0), normalize_y=False)
        pol.fit(X, np.sin(X[:, :1]))  # positive definite without optimising
    assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()


def test_given_lengthscale_above_the_pd_bound_is_rejected():
    with pytest.raises(ValueError, match=r"'lengthscale': initial value 0.2 .*\[1e-05, 0.142302\].*metric: chordal"):
        SE3Stationary(lengthscale=0.2, rho=(0.1, 0.9), **SO3)
    with pytest.raises(ValueError, match="se3 kernel: hyperparameter 'lengthscale'"):
        lfdkit.build("kernel", {"type": "se3", "lengthscale": 0.5, **SO3})
    # above the range on purpose: widen the bounds
    k = SE3Stationary(lengthscale=0.5, bounds={"lengthscale": (1e-5, 1.0)}, **SO3)
    assert k.lengthscale.tolist() == pytest.approx(0.5)
