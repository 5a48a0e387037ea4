"""The homoscedastic uncertainty model: one noise variance per output (the plain GP, 6.1)."""

from __future__ import annotations

from typing import Any


class Homoscedastic:
    """Constant task uncertainty: the policy is the base GP policy itself.

    The noise variance is the base policy's ``noise`` (learnt when it optimises). ``make_policy``
    returns the base policy unchanged.
    """

    def make_policy(self, base: Any) -> Any:
        return base

    def to_spec(self) -> dict:
        return {"type": "homoscedastic"}
