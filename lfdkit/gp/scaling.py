"""Scale-aware output standardisation (numerics only: arrays in, arrays out).

The exact GP policies fit each output standardised, ``(y - mean) / std`` (scikit-learn's
``normalize_y``), and return predictions in data units: mean ``mu * std + mean`` and variances
``v * std**2``. Two things go wrong when the outputs are far from unit scale:

* ``numpy.std`` squares the values: below about ``1e-154`` the squares underflow to 0 and above
  about ``1e154`` they overflow, so the spread read is 0 or inf;
* the predictive variances in data units are ``std**2`` times the standardised ones, which are
  bounded below by the noise (``>= 1e-5`` with the default bounds) and above by the kernel
  variance (``<= 1e5``): they are representable in float64 only for ``std`` in about
  ``[1e-150, 1e151]``.

:func:`standardise_outputs` therefore reads the mean and spread of each output after dividing it
by a power of two near its magnitude (exact, so the result equals ``Y.mean(0)``, ``Y.std(0)``
bit for bit where those do not under- or overflow), and applies a *relative* rule instead of an
absolute epsilon:

* an output whose spread is at most :data:`REL_SPREAD` times its magnitude ``max |y|`` is
  constant to within rounding: its scale is its magnitude (1 for an output that is all zeros),
  so the GP sees values of at most ~1e-14 and predicts the constant;
* every other output is divided by its spread, whatever its magnitude;
* a scale outside ``[STD_MIN, STD_MAX]`` (2**-490 ~ 3.1e-148 to 2**500 ~ 3.3e150) is refused
  with a :class:`~lfdkit.errors.DataError` naming the output: variances in its units are not
  representable in float64, so a fit would predict zero or infinite variances (and metrics
  computed from them would be meaningless). Rescale the output, e.g. use another unit.

The range applies with and without ``normalize``: without it the GP works in data units, whose
variances are just as unrepresentable. Saved policies are held to the same range when loaded
(:func:`lfdkit.persist.check_saved_state`).
"""

from __future__ import annotations

import warnings

import numpy as np

from lfdkit.errors import DataError

#: Smallest output scale (std, data units): ``STD_MIN**2`` ~ 1e-295 leaves standardised variances
#: down to ~1e-13 normal float64 numbers in data units (the noise is >= 1e-5 by default).
STD_MIN = 2.0**-490
#: Largest output scale (std, data units): ``STD_MAX**2`` ~ 1e301 leaves standardised variances up
#: to ~1e7 finite in data units (the kernel variance is <= 1e5 by default). Demonstration values
#: are at most ``lfdkit.data.demonstration.MAX_ABS_VALUE`` = 1e150, below it.
STD_MAX = 2.0**500
#: An output whose std is at most this times its magnitude ``max |y|`` is constant up to rounding.
REL_SPREAD = 64 * float(np.finfo(np.float64).eps)


def pow2_at_least(top: np.ndarray) -> np.ndarray:
    """The power of two >= ``top`` elementwise (1 where ``top`` is not > 0, e.g. 0 or NaN):
    dividing by it is exact, so squares of the quotient neither underflow nor overflow."""
    top = np.asarray(top, dtype=np.float64)
    return np.ldexp(1.0, np.frexp(np.where(top > 0, top, 1.0))[1])


def standardise_outputs(Y: np.ndarray, normalize: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per-output mean and scale of ``Y`` for standardisation (module docstring).

    Args:
        Y: (N, m) outputs, data units; NaN marks a missing value (no inf).
        normalize: ``False`` gives mean 0 and scale 1 (the range is still checked).

    Returns:
        ``(mean (m,), std (m,))``, data units: ``nanmean`` / ``nanstd`` of each column, bit for bit
        where those neither under- nor overflow; ``std`` is the magnitude for an output constant up
        to rounding and 1 where an output is all zeros or all missing, or without ``normalize``.

    Raises:
        DataError: an output's scale is outside ``[STD_MIN, STD_MAX]``.
    """
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim != 2:
        raise ValueError(f"Y must have shape (N, m), got {Y.shape}")
    m = Y.shape[1]
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns give NaN, handled below
        magnitude = np.nanmax(np.abs(Y), axis=0) if Y.shape[0] else np.full(m, np.nan)
        p = pow2_at_least(magnitude)  # dividing by a power of two is exact
        Z = Y / p
        mean, spread = np.nanmean(Z, axis=0), np.nanstd(Z, axis=0)
    mu_out, std_out = np.zeros(m), np.ones(m)
    for j in range(m):
        if not magnitude[j] > 0:  # all zeros or nothing observed: nothing to scale by
            continue
        constant = bool(spread[j] <= REL_SPREAD * magnitude[j] / p[j])
        scale = float(magnitude[j]) if constant else float(spread[j] * p[j])
        if not STD_MIN <= scale <= STD_MAX:
            what = (f"magnitude {scale:.3g} (it is constant up to rounding)" if constant
                    else f"standard deviation {scale:.3g}")
            raise DataError(f"output {j} (column {j} of Y): its {what} is outside [{STD_MIN:.3g}, "
                            f"{STD_MAX:.3g}], where the variances of a GP in its units (scale**2) are not "
                            f"representable in float64; rescale the output (e.g. use another unit)")
        if normalize:
            mu_out[j], std_out[j] = float(mean[j] * p[j]), scale
    return mu_out, std_out


__all__ = ["REL_SPREAD", "STD_MAX", "STD_MIN", "standardise_outputs"]
