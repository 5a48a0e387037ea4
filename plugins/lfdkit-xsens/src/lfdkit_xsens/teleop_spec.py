"""The ``teleop`` backend: a recorded (or generated) human motion drives TIAGo in real time.

Task file (``execute:``)::

    execute:
      type: teleop
      realtime: true
      motions:
        - {generate: spiral, duration_s: 12, push: {start_s: 2.0, duration_s: 1.5, force_n: [0, 20, 0]}}
        - {generate: walk, duration_s: 20}

The robot runs from the motion through the correspondence map, not from the learnt policy:
the pipeline's policy (learnt from the same kind of motion, e.g. the hand trajectory) is not
used by this backend. Each run writes the figures ``teleop_<tag>_{ee,phi,base,admittance,
ticks}.png``, ``teleop_<tag>.gif``, the human motion ``teleop_<tag>_human.mvnx`` and the robot
recording ``teleop_<tag>_robot.npz`` (a demonstration: TCP and base pose), and returns the
metrics of :func:`lfdkit_xsens.teleop_report.teleop_metrics` prefixed ``<tag>_``.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from lfdkit.plugin import ComponentSpec, FiniteFloat, PositiveFloat


class PushSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    start_s: PositiveFloat = Field(description="when the push starts, s")
    duration_s: PositiveFloat = Field(description="how long it lasts, s")
    force_n: list[FiniteFloat] = Field([0.0, 20.0, 0.0], min_length=3, max_length=3,
                                       description="force on the end-effector, N, world axes")


class TeleopMotionSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    generate: Literal["spiral", "walk"] | None = Field(None, description="a generated motion")
    recording: str | None = Field(None, description="or a .mvnx / .npz Xsens recording (a relative path is "
                                     "taken from the task file's folder)")
    duration_s: PositiveFloat | None = Field(None, description="of a generated motion (spiral 10, walk 20)")
    height_m: PositiveFloat = Field(1.75, description="body height of a generated motion, m")
    push: PushSpec | None = Field(None, description="a scripted push on the end-effector")
    tag: str | None = Field(None, description="name of the run in file names and metrics (default: the motion)")

    @field_validator("tag")
    @classmethod
    def _tag(cls, tag: str | None) -> str | None:
        if tag is not None and not (tag.replace("_", "").isalnum() and tag.isascii()):
            raise ValueError("tag must be letters, digits and '_'")
        return tag

    def model_post_init(self, _ctx: Any) -> None:
        if (self.generate is None) == (self.recording is None):
            raise ValueError("give exactly one of generate and recording")

    @property
    def name(self) -> str:
        if self.tag:
            return self.tag
        if self.generate:
            return self.generate
        from pathlib import Path

        return "".join(c if c.isalnum() else "_" for c in Path(self.recording or "rec").stem)


class TeleopSpec(ComponentSpec):
    """Human-to-TIAGo motion transfer in PyBullet at 100 Hz (docs/xsens.md)."""

    kind: ClassVar[str] = "backend"
    type: Literal["teleop"] = "teleop"
    motions: list[TeleopMotionSpec] = Field(min_length=1, description="the runs, one after the other")
    realtime: bool = Field(True, description="pace the ticks at 100 Hz (false: as fast as possible)")
    side: Literal["right", "left"] = Field("right", description="the arm mapped")
    animation: bool = Field(True, description="write a GIF per run")

    @field_validator("motions")
    @classmethod
    def _unique(cls, motions: list[TeleopMotionSpec]) -> list[TeleopMotionSpec]:
        names = [m.name for m in motions]
        if len(set(names)) != len(names):
            raise ValueError(f"two runs have the same name ({names}); give them a tag")
        return motions

    def build(self) -> Any:
        from lfdkit_xsens.teleop_backend import TeleopBackend

        return TeleopBackend(self)
