"""Validated scalar types for spec fields: finite, strict (no strings for numbers)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

#: A finite float (no NaN/inf, no strings or booleans).
FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
#: A finite float > 0.
PositiveFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
#: A finite float >= 0.
NonNegativeFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
#: A finite float in [0, 1].
UnitFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]
#: An integer > 0.
PositiveInt = Annotated[int, Field(strict=True, gt=0)]
#: An integer >= 0.
NonNegativeInt = Annotated[int, Field(strict=True, ge=0)]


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
