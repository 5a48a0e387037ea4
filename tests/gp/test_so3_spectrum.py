"""Spectra of rotation kernels (lfdkit.gp.kernels.so3_spectrum): the integration-by-parts tail,
closed forms, a 40-digit reference, and which metric / profile pairs are positive definite."""

import math

import numpy as np
import pytest

from lfdkit.gp.kernels.se3 import PD_LENGTHSCALE_LIMIT, POSITIVE_DEFINITE
from lfdkit.gp.kernels.so3_spectrum import so3_spectrum, spectrum_bounds

PROFILES = [("se", 2.5), ("matern", 0.5), ("matern", 1.5), ("matern", 2.5)]


def _matern12_I(ell: float, l: np.ndarray) -> np.ndarray:
    """Exact I_l of exp(-theta / ell) on the SO(3) geodesic: C_k = a (1 - (-1)^k e^{-a pi}) / (a^2 + k^2)."""
    a = 1.0 / ell
    C = lambda k: a * (1 - (-1.0) ** k * math.exp(-a * math.pi)) / (a * a + k * k)  # noqa: E731
    return 0.5 * (C(l) - C(l + 1))


def test_quadrature_matches_the_closed_form_matern12():
    """so3_spectrum against the exact coefficients, well past the 80 the old table used."""
    l = np.arange(300)
    for ell in (0.3, 0.7, 1.5):
        I = _matern12_I(ell, l)
        exact = I / (2 * l + 1) / I[0]
        np.testing.assert_allclose(so3_spectrum("matern", ell, 0.5, "so3", 300), exact, rtol=1e-9, atol=1e-16)


def test_integration_by_parts_tail_is_the_closed_form_asymptotics():
    """(2l+1)^2 I_l -> 4 f'(pi) (-1)^l - 8 f'(0) / (2l+1), the derivation of issue 9 (f = exp(-theta/ell))."""
    ell = 0.7
    fp0, fpi = -1 / ell, -math.exp(-math.pi / ell) / ell
    l = np.array([10**3, 10**3 + 1, 10**4, 10**4 + 1, 10**5, 10**5 + 1])
    n = 2.0 * l + 1
    got = _matern12_I(ell, l) * n**2
    pred = 4 * fpi * (-1.0) ** l - 8 * fp0 / n
    err = np.abs(got - pred) / np.abs(pred)
    assert err[-1] < err[0] / 50 and err[-1] < 1e-4  # relative error falls like 1/l


@pytest.mark.parametrize("ell", [0.15, 0.3, 0.5, 0.7, 1.0, 2.0, 5.0])
def test_matern12_on_the_geodesic_is_indefinite_at_every_lengthscale(ell):
    """Closed form: every even l with (2l+1)(1 - E) < 2E(a^2 + l^2), E = e^{-pi/ell}, is negative;
    the bound's witness is the first such l (predicted 2l+1 ~ 2 e^{pi/ell})."""
    b = spectrum_bounds("matern", ell, 0.5, "so3")
    assert b.witness is not None and b.witness_upper < 0
    assert _matern12_I(ell, np.array([b.witness]))[0] < 0
    a, E = 1 / ell, math.exp(-math.pi / ell)
    # the larger root of 2E l^2 - 2(1 - E) l + 2E a^2 - (1 - E) = 0, then the next even l
    root = ((1 - E) + math.sqrt((1 - E) ** 2 - 2 * E * (2 * E * a * a - (1 - E)))) / (2 * E)
    first = 2 * math.ceil(root / 2)
    assert (2 * first + 1) * (1 - E) < 2 * E * (a * a + first**2) and _matern12_I(ell, np.array([first]))[0] < 0
    # the certified witness: dense to l = n + 4000, then a geometric grid (1 % steps), and only
    # where the bound's remainder is below the expansion: at or a little after the exact first
    assert first - 2 <= b.witness <= 1.05 * first + 2
    if ell <= 0.7:  # the issue's 2l+1 ~ 2 e^{pi/ell}, for small E
        assert 0.9 < (2 * first + 1) / (2 * math.exp(math.pi / ell)) < 1.1


@pytest.mark.parametrize("form, nu", PROFILES)
@pytest.mark.parametrize("ell", [0.3, 0.45, 0.7, 1.5])
def test_no_profile_of_the_geodesic_is_positive_definite(form, nu, ell):
    b = spectrum_bounds(form, ell, nu, "so3")
    assert b.witness is not None and b.witness_upper < 0, (form, nu, ell)


def test_issue_9_numbers_with_200_coefficients():
    """The old limits (Matérn 1/2 0.70, 3/2 0.45, 5/2 0.40) have negative coefficients past l = 80."""
    for nu, ell, expected in [(0.5, 0.70, -1.11e-8), (1.5, 0.45, -1.17e-9), (2.5, 0.40, -2.37e-10)]:
        s = so3_spectrum("matern", ell, nu, "so3", 200)
        assert s[:80].min() > 0 and s.min() == pytest.approx(expected, rel=0.01)


def test_se_on_the_geodesic_is_indefinite_at_0_40_to_40_digits():
    """The SE 'limit' 0.40: lambda_22 / lambda_0 = -1.03e-15 (mpmath at 40 digits agrees), so the
    thesis kernel (6.33) on the geodesic is not positive definite there either; only tiny."""
    import mpmath as mp

    mp.mp.dps = 40
    ell = mp.mpf("0.4")
    I = lambda l: mp.quad(lambda x: mp.exp(-x**2 / (2 * ell**2)) * mp.sin((2 * l + 1) * x / 2) * mp.sin(x / 2),  # noqa: E731
                          mp.linspace(0, mp.pi, 24))
    ref = float(I(22) / 45 / I(0))
    assert ref == pytest.approx(-1.028e-15, rel=1e-3)
    b = spectrum_bounds("se", 0.4, 2.5, "so3")
    assert b.coefficients[22] == pytest.approx(ref, rel=0.01) and b.witness is not None
    assert b.lower >= -1e-12  # ... within the -1e-12 the table promises, over every l


@pytest.mark.parametrize("key", sorted(PD_LENGTHSCALE_LIMIT, key=str))
def test_pd_limit_table_is_the_bounded_spectrum(key):
    """Indefinite pairs: the whole spectrum (quadrature + tail bound) is above -1e-12 at the limit
    and not 0.05 above it; positive definite pairs: no coefficient is certainly negative."""
    metric, prof = key
    form, nu = ("se", 2.5) if prof == "se" else ("matern", prof)
    limit = PD_LENGTHSCALE_LIMIT[key]
    if key in POSITIVE_DEFINITE:
        assert math.isinf(limit)
        for ell in (0.3, 3.0):
            b = spectrum_bounds(form, ell, nu, metric)
            assert b.witness is None and np.all(b.coefficients >= -b.errors), (key, ell)
            if metric == "quaternion" or nu == 0.5:  # -h'(0) > |h'(pi)|: the tail bound proves it
                assert b.lower >= 0
        return
    assert key[0] in ("so3", "quaternion")
    at, above = spectrum_bounds(form, limit, nu, metric), spectrum_bounds(form, limit + 0.05, nu, metric)
    assert at.lower >= -1e-12 and at.witness is not None  # within the range, but still indefinite
    assert above.lower < -1e-12


def test_positive_definite_set():
    """Chordal for every profile; (6.30) only with Matérn 1/2."""
    assert POSITIVE_DEFINITE == {("chordal", p) for p in ("se", 0.5, 1.5, 2.5)} | {("quaternion", 0.5)}
    for form, nu in [("se", 2.5), ("matern", 1.5), ("matern", 2.5)]:
        assert spectrum_bounds(form, 1.5, nu, "quaternion").witness is not None
