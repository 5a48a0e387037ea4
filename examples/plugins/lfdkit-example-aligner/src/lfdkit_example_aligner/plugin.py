"""The ``uniform_phase`` aligner: every demonstration resampled onto the same time grid.

Demonstration k (times t_k in s) is sampled at ``n_samples`` evenly spaced times between its
start and end, and given the common time stamps ``linspace(0, mean duration, n_samples)``, so
that the same sample index is the same phase in every demonstration (a linear time warp; DTW is
the non-linear one). Imports only ``lfdkit.plugin``.
"""

from __future__ import annotations

from typing import Any, Literal, Sequence

import numpy as np
from pydantic import Field

from lfdkit.plugin import AlignerSpec, DataError, Demonstration, PositiveInt, hookimpl


class UniformPhase:
    def __init__(self, n_samples: int):
        self.n_samples = n_samples

    def align(self, demos: Sequence[Demonstration], channels: Sequence[str] | None = None
              ) -> list[Demonstration]:
        demos = list(demos)
        if not demos:
            raise DataError("align (uniform_phase): no demonstrations given")
        missing = [(d.name, c) for d in demos for c in (channels or []) if c not in d.channels]
        if missing:
            raise DataError(f"align (uniform_phase): demonstration {missing[0][0]!r} has no channel "
                            f"{missing[0][1]!r}")
        t_common = np.linspace(0.0, float(np.mean([d.duration for d in demos])), self.n_samples)
        out = []
        for d in demos:
            resampled = d.resample(self.n_samples)  # evenly spaced in its own time
            channels_out = dict(resampled.channels, source_time=resampled.t)
            out.append(resampled.replace(t=t_common, channels=channels_out))
        return out


class UniformPhaseSpec(AlignerSpec):
    """Resample every demonstration onto ``n_samples`` evenly spaced phases (linear time warp)."""

    type: Literal["uniform_phase"] = "uniform_phase"
    n_samples: PositiveInt = Field(100, ge=2, le=100_000, description="samples per aligned demonstration")

    def build(self) -> Any:
        return UniformPhase(self.n_samples)


@hookimpl
def lfdkit_register_aligners() -> list[type]:
    return [UniformPhaseSpec]
