"""Validated scalar types for spec fields: finite, strict (no strings for numbers)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, Field

#: A finite float (no NaN/inf, no strings or booleans).
FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
#: A finite float > 0.
PositiveFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
#: A finite float >= 0.
NonNegativeFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
#: A finite float in [0, 1].
UnitFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]
#: A finite float strictly between 0 and 1 (a fraction that must leave something on both sides).
OpenUnitFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, lt=1)]

#: Largest integer any count, index or seed may be: what a signed 64-bit integer holds, so a
#: 29-digit typo is refused by validate instead of overflowing (or running) later.
MAX_INT = 2**63 - 1
#: Most random restarts of an optimiser (each one is a full fit).
MAX_RESTARTS = 1000
#: Most iterations of a gradient optimiser per start (L-BFGS-B ``max_iter``).
MAX_ITER = 100_000
#: Most outer iterations of an iterative fit that refits a GP each time (Algorithm 4).
MAX_REFITS = 1000



def _at_most_max_int(value: int) -> int:
    # a validator, not ``le=``: a field's own ``Field(le=...)`` must stay the bound that applies
    if value > MAX_INT:
        raise ValueError(f"too large ({len(str(value))} digits): counts, indices and seeds are at most "
                         "2**63 - 1")
    return value


#: An integer > 0 (at most :data:`MAX_INT`).
PositiveInt = Annotated[int, Field(strict=True, gt=0), AfterValidator(_at_most_max_int)]
#: An integer >= 0 (at most :data:`MAX_INT`).
NonNegativeInt = Annotated[int, Field(strict=True, ge=0), AfterValidator(_at_most_max_int)]


def level_text(value: Any) -> Any:
    """A categorical level as written in a task file, as text: ``1 -> "1"``, ``2.0 -> "2"``.

    Other values (strings, booleans, mappings) are returned unchanged for validation to judge.
    """
    if isinstance(value, bool):
        return value
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    if isinstance(value, (int, float)):
        return str(value)
    return value
