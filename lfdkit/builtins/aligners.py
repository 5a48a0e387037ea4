"""Built-in aligner specs (kind ``aligner``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from lfdkit import hookimpl
from lfdkit.spec.base import ComponentSpec
from lfdkit.builtins.interfaces import MAX_RESAMPLE
from lfdkit.spec.types import NonNegativeInt, PositiveInt


class DTWSpec(ComponentSpec):
    """Dynamic time warping onto a reference demonstration, then a common phase (thesis 6.2.2).

    Fields:
        distance: ``euclidean`` — local distance ||y1_i - y2_j|| on the channels (6.61);
            ``tci`` — |zeta1_i - zeta2_j| on the task completion index (6.63, 6.65), for tasks
            whose demonstrations follow different paths.
        reference: how the reference is chosen: ``medoid`` (least summed DTW distance to the
            others), ``median_duration``, or a demonstration index.
        channels: channels the distance uses; they take precedence over those the pipeline passes
            (default: the channels passed to ``align``, i.e. the task's outputs).
        window: Sakoe-Chiba band in samples (0: none).
        n_samples: resample onto this many evenly spaced phases (default: the reference's samples).

    The aligned demonstrations share their time stamps, so their ``phase`` input is the common
    phase; a channel ``source_time`` keeps the original time of each sample.
    """

    kind: ClassVar[str] = "aligner"
    type: Literal["dtw"] = "dtw"
    distance: Literal["euclidean", "tci"] = Field("euclidean", description="local distance: channels or task completion index")
    reference: Literal["medoid", "median_duration"] | NonNegativeInt = Field(
        "medoid", description="reference demonstration: medoid, median_duration or an index")
    channels: list[str] | None = Field(None, description="channels for the distance (default: the outputs)")
    window: NonNegativeInt = Field(0, description="Sakoe-Chiba band in samples; 0 means no band")
    n_samples: PositiveInt | None = Field(None, le=MAX_RESAMPLE, description="evenly spaced phases to resample onto")

    @field_validator("n_samples")
    @classmethod
    def _two_phases(cls, v: int | None) -> int | None:
        if v is not None and v < 2:
            raise ValueError(f"n_samples must be at least 2 (a phase needs a start and an end), got {v}")
        return v

    def build(self) -> Any:
        from lfdkit.alignment.align import DTWAligner

        return DTWAligner(distance=self.distance, reference=self.reference, window=self.window or None,
                          n_samples=self.n_samples, channels=self.channels)


@hookimpl
def lfdkit_register_aligners() -> list[type]:
    return [DTWSpec]
