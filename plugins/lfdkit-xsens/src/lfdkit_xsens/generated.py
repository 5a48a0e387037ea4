"""The ``xsens_generated`` interface: generated human motion (:mod:`lfdkit_xsens.motion`) as
demonstrations, one per motion and body height; for tests, examples and ``tasks/teleop.yaml``.

Task file::

    demonstrations:
      type: xsens_generated
      motions: [spiral]
      heights_m: [1.6, 1.75, 1.9]
      segments: [right_hand]

Names ``<motion>-<height in cm>``; attrs ``motion`` (str), ``height_m``; channels as
:mod:`lfdkit_xsens.segments`.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from lfdkit.plugin import ComponentSpec, Demonstration, PositiveFloat

from lfdkit_xsens.segments import KEYS, position_channels, quaternion_channels, segment_index


class XsensGeneratedSpec(ComponentSpec):
    """Generated Xsens motion (kinematic human model, docs/xsens.md).

    Fields:
        motions: ``spiral`` and/or ``walk``.
        heights_m: body heights, one demonstration each (0.5-2.5 m).
        duration_s: length of each motion (default: spiral 10 s, walk 20 s).
        rate_hz: frames per second (default 60).
        segments: segment keys to keep (default all 23).
    """

    kind: ClassVar[str] = "interface"
    type: Literal["xsens_generated"] = "xsens_generated"
    motions: list[Literal["spiral", "walk"]] = Field(["spiral"], min_length=1, description="spiral and/or walk")
    heights_m: list[PositiveFloat] = Field([1.75], min_length=1, description="body heights (m), one demonstration each")
    duration_s: PositiveFloat | None = Field(None, description="s per motion (default spiral 10, walk 20)")
    rate_hz: PositiveFloat = Field(60.0, description="frames per second (at most 1000)")
    segments: list[str] | None = Field(None, description="segment keys to keep; default all 23")

    @field_validator("heights_m")
    @classmethod
    def _heights(cls, h: list[float]) -> list[float]:
        if any(not 0.5 <= x <= 2.5 for x in h):
            raise ValueError("body heights must lie in 0.5-2.5 m")
        if len({round(x * 100) for x in h}) != len(h):
            raise ValueError("two heights round to the same cm")
        return h

    @field_validator("rate_hz")
    @classmethod
    def _rate(cls, r: float) -> float:
        if r > 1000:
            raise ValueError("rate_hz is at most 1000 (MVNX times are whole ms)")
        return r

    @field_validator("segments")
    @classmethod
    def _segments(cls, s: list[str] | None) -> list[str] | None:
        if s is not None:
            bad = [x for x in s if x not in KEYS]
            if bad or not s:
                raise ValueError(f"unknown segment(s) {bad}; known: {', '.join(KEYS)}")
        return s

    def build(self) -> GeneratedSource:
        return GeneratedSource(self)


class GeneratedSource:
    def __init__(self, spec: XsensGeneratedSpec) -> None:
        self.spec = spec

    def load(self, rng: Any = None, base_dir: Any = None) -> list[Demonstration]:
        from lfdkit_xsens import motion as gen
        from lfdkit_xsens.recording import to_demonstration

        s = self.spec
        keep = range(len(KEYS)) if s.segments is None else [segment_index(x) for x in s.segments]
        names = [c for i in keep for c in position_channels(i) + quaternion_channels(i)]
        out = []
        for kind in s.motions:
            for h in s.heights_m:
                model = gen.HumanModel(float(h))
                if kind == "spiral":
                    m = gen.spiral(model, duration=s.duration_s or 10.0, rate=s.rate_hz)
                else:
                    m = gen.walk(model, duration=s.duration_s or 20.0, rate=s.rate_hz)
                d = to_demonstration(m, f"{kind}-{round(h * 100)}", {"motion": kind, "height_m": float(h)})
                out.append(Demonstration(name=d.name, t=d.t, channels={c: d.channels[c] for c in names},
                                         attrs=d.attrs, units={k: v for k, v in d.units.items()
                                                               if k in names or k == "t"}))
        return out
