"""Categorical kernels (6.69)-(6.71): closed forms, PSD for every parameter value."""

import numpy as np
import pytest
import torch

import lfdkit
from lfdkit.gp.kernels.categorical import (CompoundSymmetry, GroupCompoundSymmetry, angles_from_correlation,
                                           correlation_from_angles)

CODES4 = np.arange(4, dtype=float)[:, None]


def test_compound_symmetry_is_v_c_matrix():
    k = CompoundSymmetry.from_variance_covariance(2.0, -0.5, levels=4)
    K = k(CODES4)
    np.testing.assert_allclose(K, np.where(np.eye(4) > 0, 2.0, -0.5), atol=1e-12)
    assert k.variance_covariance() == pytest.approx((2.0, -0.5))
    k2 = CompoundSymmetry.from_variance_covariance(1.0, 0.3)
    np.testing.assert_allclose(k2(CODES4), np.where(np.eye(4) > 0, 1.0, 0.3), atol=1e-12)
    x = np.array([[0.0], [2.0], [0.0], [1.0]])
    np.testing.assert_allclose(k(x), K[np.ix_([0, 2, 0, 1], [0, 2, 0, 1])], atol=1e-12)
    with pytest.raises(ValueError, match="not a positive definite"):
        CompoundSymmetry.from_variance_covariance(1.0, -0.5, levels=4)  # below -v/(m-1)


def test_compound_symmetry_psd_everywhere_and_covers_the_psd_range():
    rng = np.random.default_rng(0)
    for _ in range(200):
        m = int(rng.integers(2, 8))
        s, w = np.exp(rng.uniform(-8, 4, 2))
        K = CompoundSymmetry(m, s, w)(np.arange(m, dtype=float)[:, None])
        ev = np.linalg.eigvalsh(K)
        assert ev.min() >= -1e-12 * ev.max()
        np.testing.assert_allclose(sorted([m * s, w]), [ev.min(), ev.max()], rtol=1e-9)
    # the extreme PSD CS matrix c = -v/(m-1) is the limit shared -> 0
    k = CompoundSymmetry(5, 1e-5, 1.0)
    v, c = k.variance_covariance()
    assert c / v == pytest.approx(-1 / 4, abs=1e-4)


def test_codes_are_checked():
    with pytest.raises(ValueError, match="codes"):
        CompoundSymmetry(3)(np.array([[0.0], [3.0]]))
    with pytest.raises(ValueError, match="one column"):
        CompoundSymmetry(3)(np.zeros((2, 2)))


def _brute_group(groups, C, w):
    m = len(groups)
    n = np.bincount(groups)
    K = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            ga, gb = groups[a], groups[b]
            if ga != gb:
                K[a, b] = C[ga, gb]
            else:
                K[a, b] = C[ga, ga] + w[ga] * ((a == b) - 1 / n[ga])
    return K


def test_group_compound_symmetry_structure():
    groups = [0, 1, 0, 2, 2, 2]
    k = GroupCompoundSymmetry(groups, group_variance=[1.0, 2.0, 0.5], within_variance=[0.3, 1.0, 0.7],
                              angles=[0.4, 2.0, 1.1])
    with torch.no_grad():
        C = k.group_covariance().numpy()
    assert np.allclose(np.diag(C), [1.0, 2.0, 0.5])
    K = k(np.arange(6, dtype=float)[:, None])
    np.testing.assert_allclose(K, _brute_group(groups, C, [0.3, 1.0, 0.7]), atol=1e-12)
    # block form (6.71): constant off-diagonal blocks, CS diagonal blocks
    assert K[0, 1] == pytest.approx(K[2, 1]) and K[3, 4] == pytest.approx(K[4, 5])
    # angles pi/2: uncorrelated groups
    k0 = GroupCompoundSymmetry(groups)
    K0 = k0(np.arange(6, dtype=float)[:, None])
    assert K0[0, 1] == pytest.approx(0.0, abs=1e-12) and K0[0, 2] == pytest.approx(1.0 - 0.5)


def test_group_compound_symmetry_psd_for_random_parameters():
    rng = np.random.default_rng(1)
    for _ in range(100):
        G = int(rng.integers(1, 5))
        groups = list(range(G)) + list(rng.integers(0, G, size=int(rng.integers(0, 5))))
        k = GroupCompoundSymmetry(groups, group_variance=np.exp(rng.uniform(-3, 3, G)),
                                  within_variance=np.exp(rng.uniform(-3, 3, G)),
                                  angles=rng.uniform(1e-3, np.pi - 1e-3, G * (G - 1) // 2) if G > 1 else None)
        K = k(np.arange(len(groups), dtype=float)[:, None])
        ev = np.linalg.eigvalsh(K)
        assert ev.min() >= -1e-10 * ev.max()


def test_spherical_angles_give_every_correlation_matrix():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((4, 6))
    S = A @ A.T
    R = S / np.sqrt(np.outer(np.diag(S), np.diag(S)))
    t = angles_from_correlation(R)
    assert np.all((t > 0) & (t < np.pi))
    np.testing.assert_allclose(correlation_from_angles(torch.as_tensor(t), 4).numpy(), R, atol=1e-9)


def test_specs():
    k = lfdkit.build("kernel", {"type": "compound_symmetry", "levels": ["A", "B", "C"], "shared_variance": 0.2})
    assert k.levels == 3
    assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()
    g = lfdkit.build("kernel", {"type": "group_compound_symmetry", "groups": [0, 0, 1], "angles": [0.5],
                                "within_variance": [1.0, 2.0], "fixed": ["angles"]})
    assert g.angles.fixed and lfdkit.build("kernel", g.to_spec()).to_spec() == g.to_spec()
    with pytest.raises(lfdkit.errors.SpecError, match="every group"):
        lfdkit.build("kernel", {"type": "group_compound_symmetry", "groups": [0, 2]})
    with pytest.raises(lfdkit.errors.SpecError, match="angles"):
        lfdkit.build("kernel", {"type": "group_compound_symmetry", "groups": [0, 1], "angles": [0.5, 0.5]})
