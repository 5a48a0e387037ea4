"""Built-in demonstration interfaces (kind ``interface``).

Each spec builds a source object with ``load(rng, base_dir=None) -> list[Demonstration]``
(:mod:`lfdkit.data.sources`); the pipeline calls ``load(rng, base_dir=task.base_dir)`` so that
relative file paths are taken from the task file's folder.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from lfdkit import hookimpl
from lfdkit.spec.base import ComponentSpec
from lfdkit.spec.types import NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt, UnitFloat


#: Upper bound of ``resample`` (samples per demonstration): a typo must not exhaust the memory.
MAX_RESAMPLE = 100_000


def _check_resample(n: int | None) -> int | None:
    if n is not None and n < 2:
        raise ValueError("resample needs at least 2 samples")
    if n is not None and n > MAX_RESAMPLE:
        raise ValueError(f"resample allows at most {MAX_RESAMPLE} samples per demonstration, got {n}")
    return n


class _InterfaceSpec(ComponentSpec):
    kind: ClassVar[str] = "interface"


class LasaSpec(_InterfaceSpec):
    """The LASA handwriting dataset: 30 shapes x 7 human demonstrations x 1000 samples.

    Channels ``x``, ``y`` (mm), ``dx``, ``dy`` (mm/s) (and ``ddx``, ``ddy`` in mm/s^2 with
    ``accelerations``); attrs ``shape`` (str) and ``demo`` (int 0-6); names ``<shape>-<demo>``.

    Fields:
        shapes: LASA shape names, e.g. ``[GShape]`` (default ``[GShape]``).
        demos: ``all`` (default) or a list of demonstration indices 0-6.
        subsample: keep every k-th sample (``[::k]``; 10 gives 100 of 1000); default 1.
        resample: instead of ``subsample``, this many evenly spaced samples in time (default none).
        accelerations: also load ``ddx``, ``ddy`` (default false).
    """

    type: Literal["lasa"] = "lasa"
    shapes: list[str] = Field(["GShape"], min_length=1, description="LASA shape names, e.g. [GShape, Angle]")
    demos: Literal["all"] | list[NonNegativeInt] = Field(
        "all", description="'all' or the demonstration indices 0-6 of each shape")
    subsample: PositiveInt = Field(1, description="keep every k-th of the 1000 samples")
    resample: PositiveInt | None = Field(
        None, description="instead of subsample: this many evenly spaced samples in time (2 to 100000)")
    accelerations: bool = Field(False, description="also load the channels ddx, ddy (mm/s^2)")

    @field_validator("shapes")
    @classmethod
    def _known_shapes(cls, shapes: list[str]) -> list[str]:
        from lfdkit.data.lasa import check_shape
        from lfdkit.errors import DataError

        for shape in shapes:
            try:
                check_shape(shape)
            except DataError as exc:
                raise ValueError(str(exc)) from None
        if len(set(shapes)) != len(shapes):
            raise ValueError("a shape is listed twice")
        return shapes

    @field_validator("demos")
    @classmethod
    def _demo_range(cls, demos: Any) -> Any:
        if demos != "all":
            if not demos:
                raise ValueError("give at least one demonstration index, or 'all'")
            if any(i > 6 for i in demos):
                raise ValueError("LASA demonstration indices are 0-6")
            if len(set(demos)) != len(demos):
                raise ValueError("a demonstration index is listed twice")
        return demos

    @field_validator("resample")
    @classmethod
    def _two_samples(cls, n: int | None) -> int | None:
        return _check_resample(n)

    def build(self) -> Any:
        from lfdkit.data.sources import LasaSource

        return LasaSource(shapes=tuple(self.shapes),
                          demos=None if self.demos == "all" else tuple(self.demos),
                          subsample=self.subsample, resample=self.resample,
                          accelerations=self.accelerations)


class FilesSpec(_InterfaceSpec):
    """Recorded demonstrations from lfdkit ``.npz`` / ``.csv`` files (see docs/data-format.md).

    One file per demonstration; its name is the ``name`` metadata or the file name.

    Fields:
        paths: glob patterns (``**`` allowed), relative to the task file's folder and staying
            inside it (no ``..``; absolute patterns may point anywhere); each must match at least
            one file and may look at no more than 100000 files and folders; files are read
            pattern by pattern in sorted order.
        format: ``auto`` (by suffix, default), ``npz`` or ``csv``.
        subsample: keep every k-th sample (default 1).
        resample: instead of ``subsample``, this many evenly spaced samples in time (default none).
    """

    type: Literal["files"] = "files"
    paths: list[str] = Field(min_length=1, description="glob patterns relative to the task file's folder "
                             "(no '..'; absolute patterns may point anywhere; at most 100000 files and "
                             "folders looked at per pattern)")
    format: Literal["auto", "npz", "csv"] = Field("auto", description="file format; auto chooses by suffix")
    subsample: PositiveInt = Field(1, description="keep every k-th sample")
    resample: PositiveInt | None = Field(
        None, description="instead of subsample: this many evenly spaced samples in time (2 to 100000)")

    @field_validator("paths")
    @classmethod
    def _non_empty(cls, paths: list[str]) -> list[str]:
        from lfdkit.data.globs import pattern_problem

        if any(not p.strip() for p in paths):
            raise ValueError("empty path pattern")
        for p in paths:
            problem = pattern_problem(p)
            if problem is not None:
                raise ValueError(f"{p!r}: {problem}")
        return paths

    @field_validator("resample")
    @classmethod
    def _two_samples(cls, n: int | None) -> int | None:
        return _check_resample(n)

    def build(self) -> Any:
        from lfdkit.data.sources import FileSource

        return FileSource(paths=tuple(self.paths), format=self.format,
                          subsample=self.subsample, resample=self.resample)


class SyntheticDoorSpec(_InterfaceSpec):
    """Simulated door-opening demonstrations (model: :mod:`lfdkit.data.synthetic_door`).

    A teacher pulls doors of the given radii open; the right hand's planar pose relative to the
    grasp on the closed door is recorded: channels ``x``, ``z`` (m), ``theta`` (rad, rotation
    about the vertical axis) and the true door angle ``door_angle`` (rad); attrs ``radius`` (m),
    ``demo``, ``target_angle`` (rad); names ``door-r<radius>-<k>``.

    Fields:
        radii: nominal handle-to-hinge radii in m (default ``[0.35, 0.55, 0.75]``).
        demos_per_radius: demonstrations per door (default 2).
        target_angle_deg: final door angle in degrees, below 180 (default 80).
        angle_jitter_deg: standard deviation of the final angle between demos, degrees (default 3).
        radius_jitter: standard deviation of the hand's effective radius, m (default 0.005).
        samples: samples per demonstration, evenly spaced in time, >= 2 (default 200).
        duration: nominal motion duration in s, before pauses (default 4.0).
        duration_jitter: standard deviation of the log duration (default 0.15).
        warp: strength of the random smooth time warp (std. dev. of the log speed; default 0.4).
        pause_probability: probability of one pause per demonstration (default 0.5).
        pause_duration: length of a pause in s (default 0.5).
        tremor: standard deviation of the hand tremor on x and z, m (default 0.001).
        tremor_angle: standard deviation of the tremor on theta, rad (default 0.004).
        tremor_hz: tremor frequency in Hz (default 9).
        noise: white sensor noise on x and z, m (default 0.0005).
        noise_angle: white sensor noise on theta, rad (default 0.002).
        seed: fixes the demonstrations independently of the task seed (default: use the task's
            random generator).
    """

    type: Literal["synthetic_door"] = "synthetic_door"
    radii: list[PositiveFloat] = Field([0.35, 0.55, 0.75], min_length=1, description="door radii in m")
    demos_per_radius: PositiveInt = Field(2, description="demonstrations per door")
    target_angle_deg: PositiveFloat = Field(80.0, lt=180, description="final door angle, degrees")
    angle_jitter_deg: NonNegativeFloat = Field(3.0, description="std. dev. of the final angle, degrees")
    radius_jitter: NonNegativeFloat = Field(0.005, description="std. dev. of the effective radius, m")
    samples: PositiveInt = Field(200, ge=2, le=MAX_RESAMPLE, description="samples per demonstration")
    duration: PositiveFloat = Field(4.0, description="nominal motion duration, s")
    duration_jitter: NonNegativeFloat = Field(0.15, description="std. dev. of the log duration")
    warp: NonNegativeFloat = Field(0.4, description="std. dev. of the log speed of the time warp")
    pause_probability: UnitFloat = Field(0.5, description="probability of a pause")
    pause_duration: NonNegativeFloat = Field(0.5, description="pause length, s")
    tremor: NonNegativeFloat = Field(0.001, description="tremor std. dev. on x, z, m")
    tremor_angle: NonNegativeFloat = Field(0.004, description="tremor std. dev. on theta, rad")
    tremor_hz: PositiveFloat = Field(9.0, description="tremor frequency, Hz")
    noise: NonNegativeFloat = Field(0.0005, description="sensor noise std. dev. on x, z, m")
    noise_angle: NonNegativeFloat = Field(0.002, description="sensor noise std. dev. on theta, rad")
    seed: NonNegativeInt | None = Field(None, description="fixed seed (default: the task's generator)")

    def build(self) -> Any:
        import math

        from lfdkit.data.synthetic_door import DoorTeacher

        params = self.model_dump(exclude={"type", "radii", "target_angle_deg", "angle_jitter_deg"})
        return DoorTeacher(radii=tuple(self.radii), target_angle=math.radians(self.target_angle_deg),
                           angle_jitter=math.radians(self.angle_jitter_deg), **params)


def _distinct(values: list[Any], what: str) -> list[Any]:
    if len(set(values)) != len(values):
        raise ValueError(f"a {what} is listed twice")
    return values


class LettersSpec(_InterfaceSpec):
    """The letters dataset of thesis 6.6.2 (Table 6.1), built from LASA letter shapes.

    For every letter, size and demo: LASA demonstration ``demo`` of the letter's shape, scaled
    uniformly so that its height is ``size × unit_height`` mm (this is how the sizes arise; see
    :mod:`lfdkit.data.letters`). Channels ``x``, ``y`` (mm), ``dx``, ``dy`` (mm/s); attrs
    ``letter`` (categorical), ``size`` (integer), ``demo``, ``shape``; names
    ``<letter>-<size>-<demo>``. The defaults give 4 × 5 × 5 = 100 demonstrations.

    Fields:
        letters: LASA letters among C, G, J, L, N, P, R, S, W, Z (default ``[C, G, N, S]``).
        sizes: integer sizes iota (default ``[2, 3, 4, 5, 6]``).
        demos: LASA demonstration indices 0-6 used as the replicates (default ``[0, 1, 2, 3, 4]``).
        unit_height: height of one size unit in mm (default 8.0).
        subsample: keep every k-th of the 1000 samples (default 1).
        resample: instead of ``subsample``, this many evenly spaced samples in time (default none).
    """

    type: Literal["letters"] = "letters"
    letters: list[str] = Field(["C", "G", "N", "S"], min_length=1, description="LASA letters")
    sizes: list[PositiveInt] = Field([2, 3, 4, 5, 6], min_length=1, description="sizes iota; height = iota * unit_height")
    demos: list[NonNegativeInt] = Field([0, 1, 2, 3, 4], min_length=1, description="LASA demo indices 0-6")
    unit_height: PositiveFloat = Field(8.0, description="height of one size unit, mm")
    subsample: PositiveInt = Field(1, description="keep every k-th of the 1000 samples")
    resample: PositiveInt | None = Field(
        None, description="instead of subsample: this many evenly spaced samples in time (2 to 100000)")

    @field_validator("letters")
    @classmethod
    def _known_letters(cls, letters: list[str]) -> list[str]:
        from lfdkit.data.letters import LETTER_SHAPES

        bad = [c for c in letters if c not in LETTER_SHAPES]
        if bad:
            raise ValueError(f"{bad} are not LASA letters; choose from {', '.join(LETTER_SHAPES)}")
        return _distinct(letters, "letter")

    @field_validator("sizes")
    @classmethod
    def _sizes(cls, sizes: list[int]) -> list[int]:
        return _distinct(sizes, "size")

    @field_validator("demos")
    @classmethod
    def _demos(cls, demos: list[int]) -> list[int]:
        if any(i > 6 for i in demos):
            raise ValueError("LASA demonstration indices are 0-6")
        return _distinct(demos, "demonstration index")

    @field_validator("resample")
    @classmethod
    def _two_samples(cls, n: int | None) -> int | None:
        return _check_resample(n)

    def build(self) -> Any:
        from lfdkit.data.sources import LettersSource

        return LettersSource(letters=tuple(self.letters), sizes=tuple(self.sizes),
                             demos=tuple(self.demos), unit_height=self.unit_height,
                             subsample=self.subsample, resample=self.resample)


@hookimpl
def lfdkit_register_interfaces() -> list[type]:
    return [LasaSpec, FilesSpec, SyntheticDoorSpec, LettersSpec]
