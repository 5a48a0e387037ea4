import numpy as np
import pytest
import torch
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as skk

from lfdkit.gp.exact import ExactGP, log_marginal_likelihood
from lfdkit.gp.kernels import SE, Matern

rng = np.random.default_rng(0)
X = rng.uniform(0, 5, (50, 2))
y = np.sin(X[:, 0]) * np.cos(0.5 * X[:, 1]) + 0.1 * rng.normal(size=50)
Xs = rng.uniform(-1, 6, (25, 2))

KERNELS = [
    (lambda: SE([0.7, 1.3], 2.0), skk.ConstantKernel(2.0) * skk.RBF([0.7, 1.3])),
    (lambda: Matern(0.5, 0.9, 1.0), skk.ConstantKernel(1.0) * skk.Matern(0.9, nu=0.5)),
    (lambda: Matern(1.5, [0.8, 2.0], 1.5), skk.ConstantKernel(1.5) * skk.Matern([0.8, 2.0], nu=1.5)),
    (lambda: Matern(2.5, 1.1, 0.8), skk.ConstantKernel(0.8) * skk.Matern(1.1, nu=2.5)),
]


@pytest.mark.parametrize("make,sk", KERNELS)
@pytest.mark.parametrize("replication", ["auto", "off"])
def test_prediction_and_lml_equal_sklearn(make, sk, replication):
    noise = 0.03
    gp = ExactGP(make(), noise, replication=replication)
    gp.set_data(X, y)
    ref = GaussianProcessRegressor(sk, alpha=noise, optimizer=None).fit(X, y)
    mean, std = ref.predict(Xs, return_std=True)
    p = gp.predict(Xs)
    np.testing.assert_allclose(p.mean, mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.sqrt(p.var), std, rtol=0, atol=1e-10)
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(ref.log_marginal_likelihood_value_, rel=1e-12)
    # full covariance, and the white-noise formulation (noise included in the variance)
    pf = gp.predict(Xs, full_cov=True)
    _, cov = ref.predict(Xs, return_cov=True)
    np.testing.assert_allclose(pf.cov, cov, atol=1e-10)
    ref_w = GaussianProcessRegressor(sk + skk.WhiteKernel(noise), alpha=0.0, optimizer=None).fit(X, y)
    _, std_w = ref_w.predict(Xs, return_std=True)
    np.testing.assert_allclose(np.sqrt(p.var + noise), std_w, atol=1e-10)


@pytest.mark.parametrize("make,sk", KERNELS)
def test_lml_gradient_matches_finite_differences_and_sklearn(make, sk):
    gp = ExactGP(make(), 0.05)
    gp.set_data(X, y)
    params = gp.parameters()
    val = gp.log_marginal_likelihood()
    grad = torch.cat([g.reshape(-1) for g in torch.autograd.grad(val, [p.raw for p in params])]).numpy()
    theta = np.concatenate([p.get_raw() for p in params])
    eps = 1e-6
    fd = np.empty_like(theta)
    for i in range(theta.size):
        for s, sign in ((eps, 1), (-eps, -1)):
            t = theta.copy()
            t[i] += s
            off = 0
            for p in params:
                p.set_raw(t[off:off + p.size])
                off += p.size
            with torch.no_grad():
                v = float(gp.log_marginal_likelihood().detach())
            fd[i] = v if sign == 1 else (fd[i] - v) / (2 * eps)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6)
    # sklearn's analytic gradient (3.62), theta = log of [variance, lengthscale(s), noise]: same order
    ref = GaussianProcessRegressor(sk + skk.WhiteKernel(0.05), alpha=0.0, optimizer=None).fit(X, y)
    off = 0
    for p in params:
        p.set_raw(theta[off:off + p.size])
        off += p.size
    lml_ref, g_ref = ref.log_marginal_likelihood(ref.kernel_.theta, eval_gradient=True)
    ours = dict(zip([n for n, _ in gp.kernel.named_parameters()] + ["noise"], np.split(grad, np.cumsum([p.size for p in params])[:-1])))
    np.testing.assert_allclose(np.concatenate([ours["variance"], ours["lengthscale"], ours["noise"]]), g_ref, rtol=1e-8, atol=1e-9)


def _replicated_data(N_unique=30, reps=(1, 5), d=1, seed=3):
    r = np.random.default_rng(seed)
    Xu = r.uniform(0, 10, (N_unique, d))
    counts = r.integers(reps[0], reps[1] + 1, N_unique)
    Xr = np.repeat(Xu, counts, axis=0)
    perm = r.permutation(Xr.shape[0])
    Xr = Xr[perm]
    yr = np.sin(Xr).sum(1) + 0.3 * r.normal(size=Xr.shape[0])
    return Xr, yr


@pytest.mark.parametrize("hetero", [False, True])
def test_replicated_equals_full(hetero):
    Xr, yr = _replicated_data()
    r = np.random.default_rng(5)
    noise_var = r.uniform(0.01, 0.5, Xr.shape[0]) if hetero else None
    out = {}
    for mode in ("auto", "off"):
        gp = ExactGP(Matern(2.5, 1.2, 1.5), 0.02, replication=mode)
        gp.set_data(Xr, yr, noise_var=noise_var)
        val = gp.log_marginal_likelihood()
        grad = torch.autograd.grad(val, [p.raw for p in gp.parameters()])
        pred = gp.predict(np.linspace(-1, 11, 40)[:, None], full_cov=True)
        out[mode] = (float(val.detach()), torch.cat([g.reshape(-1) for g in grad]).numpy(), pred)
        assert (gp.replicates is not None) == (mode == "auto")
    (la, ga, pa), (lo, go, po) = out["auto"], out["off"]
    assert abs(la - lo) <= 1e-10 * abs(lo)
    np.testing.assert_allclose(ga, go, rtol=1e-8)
    np.testing.assert_allclose(pa.mean, po.mean, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(pa.var, po.var, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(pa.cov, po.cov, rtol=1e-8, atol=1e-12)


def test_functional_lml_needs_no_homoscedastic_noise():
    Xr, yr = _replicated_data()
    nv = torch.full((Xr.shape[0],), 0.1, dtype=torch.float64)
    gp = ExactGP(SE(1.0), noise=None)
    gp.set_data(Xr, yr, noise_var=nv.numpy())
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(float(log_marginal_likelihood(SE(1.0), Xr, yr, nv).detach()), rel=1e-10)
    with pytest.raises(ValueError):
        ExactGP(SE(1.0), noise=None).set_data(Xr, yr)


@pytest.mark.parametrize("replication", ["auto", "off"])
def test_trace_gradient_equals_autograd_through_cholesky(replication):
    Xr, yr = _replicated_data(seed=8)
    nv = torch.as_tensor(np.random.default_rng(1).uniform(0.01, 0.2, Xr.shape[0]))
    k = SE(0.8, 1.3)
    noise = torch.tensor(0.05, dtype=torch.float64, requires_grad=True)
    from lfdkit.gp.replication import find_replicates

    rep = find_replicates(Xr) if replication == "auto" else None
    out = []
    for mode in ("trace", "autograd"):
        v = log_marginal_likelihood(k, Xr, yr, noise + nv, rep, grad=mode)
        g = torch.autograd.grad(v, [p.raw for p in k.parameters()] + [noise])
        out.append((float(v.detach()), torch.stack([x.reshape(()) for x in g]).numpy()))
    assert out[0][0] == pytest.approx(out[1][0], rel=1e-13)
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-9)


@pytest.mark.parametrize("where", ["replicated", "single", "all_replicated"])
def test_zero_per_sample_noise_replicated_equals_full(where):
    """noise_var >= 0 without a homoscedastic noise: a zero (an exactly observed value) in a group
    of replicates or at a single input gives the full path's LML, gradient and posterior, not NaN."""
    from lfdkit.gp.replication import find_replicates

    Xr, yr = _replicated_data(seed=11)
    rep = find_replicates(Xr)
    counts = rep.counts[rep.inverse]
    nv = np.random.default_rng(2).uniform(0.01, 0.3, Xr.shape[0])
    if where == "replicated":
        nv[np.flatnonzero(counts >= 2)[:2]] = 0.0  # one zero in each of (up to) two groups
    elif where == "single":
        nv[np.flatnonzero(counts == 1)[0]] = 0.0
    else:  # a zero in every group: the replicated path becomes the full one
        nv[np.unique(rep.inverse, return_index=True)[1]] = 0.0
    out = {}
    for mode in ("auto", "off"):
        gp = ExactGP(Matern(2.5, 1.2, 1.5), noise=None, replication=mode)
        gp.set_data(Xr, yr, noise_var=nv)
        val = gp.log_marginal_likelihood()
        grad = torch.autograd.grad(val, [p.raw for p in gp.parameters()])
        pred = gp.predict(np.linspace(-1, 11, 40)[:, None], full_cov=True)
        out[mode] = (float(val.detach()), torch.cat([g.reshape(-1) for g in grad]).numpy(), pred)
        assert (gp.replicates is not None) == (mode == "auto")
    (la, ga, pa), (lo, go, po) = out["auto"], out["off"]
    assert np.isfinite(la) and np.all(np.isfinite(ga)) and np.all(np.isfinite(pa.mean))
    assert abs(la - lo) <= 1e-9 * abs(lo)
    np.testing.assert_allclose(ga, go, rtol=1e-7)
    np.testing.assert_allclose(pa.mean, po.mean, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(pa.cov, po.cov, rtol=1e-6, atol=1e-10)
    # only the groups with a zero are split; the others stay reduced
    from lfdkit.gp.replication import split_zero_noise

    split = split_zero_noise(rep, torch.as_tensor(nv))
    if where == "all_replicated":
        assert split is None
    else:
        n_split = int(rep.counts[np.unique(rep.inverse[nv == 0])].sum()) if where == "replicated" else 0
        assert split is not None and split.n == rep.n - (2 if where == "replicated" else 0) + n_split
        np.testing.assert_array_equal(split.unique[split.inverse], Xr)
