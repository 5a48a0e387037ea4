"""Base class of component specs and the ``Component(kind)`` field type.

A *component* is anything a task file names by a short ``type:`` string: a
kernel, a policy, a demonstration interface, a robot backend, ... Each is
described by a spec class::

    class SESpec(ComponentSpec):
        kind: ClassVar[str] = "kernel"
        type: Literal["se"] = "se"
        lengthscale: PositiveFloat | list[PositiveFloat] = 1.0

        def build(self):
            from lfdkit.gp.kernels.stationary import SE   # lazy: specs stay cheap to import
            return SE(self.lengthscale)

and registered through the hook of its kind (see :mod:`lfdkit.hookspecs`).
A field that holds another component is annotated ``Component("kernel")``;
its schema is the discriminated union (on ``type``) of every registered spec
of that kind, assembled when the schema is first needed, i.e. after plugins
have loaded.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar

from pydantic import BaseModel, ConfigDict, GetCoreSchemaHandler
from pydantic_core import PydanticCustomError, core_schema


class ComponentSpec(BaseModel):
    """Validated description of one component; ``build()`` makes the runtime object."""

    model_config = ConfigDict(extra="forbid", defer_build=True, validate_default=True)

    #: The component kind (``kernel``, ``policy``, ...); set by each subclass.
    kind: ClassVar[str] = ""
    #: The registered type name; subclasses narrow it to ``Literal["name"]``.
    type: str

    def build(self) -> Any:
        """Return the runtime object this spec describes (imports lazily)."""
        raise NotImplementedError(f"{type(self).__name__}.build")

    def task_problems(self, task: Any) -> list[tuple[tuple[Any, ...], str]]:
        """What is wrong with this component in ``task`` (the validated task: e.g. a backend that
        needs certain outputs), as (location relative to this component's section, message)
        pairs; ``lfdkit validate`` reports them at their lines. Default: none."""
        return []

    def task_warnings(self, task: Any, position: int) -> list[tuple[tuple[Any, ...], str]]:
        """What is valid but probably not meant (an adaptation at ``task.adapt[position]``), as
        (location relative to it, message) pairs; printed as warnings. Default: none."""
        return []

    def size_problems(self, columns: list[str], outputs: list[str]) -> list[tuple[tuple[Any, ...], str]]:
        """Sizes this spec ties to the task's design ``columns`` and ``outputs`` (names) that do not
        match them, as (location, message) pairs (e.g. one noise per output). Default: none."""
        return []

    def to_mapping(self) -> dict[str, Any]:
        """The task-file mapping of this spec (JSON-compatible); ``build`` accepts it back."""
        return self.model_dump(mode="json")

    @classmethod
    def type_name(cls) -> str:
        """The literal ``type`` name of this spec class."""
        field = cls.model_fields["type"]
        return str(field.default)


class _ComponentMarker:
    """Pydantic metadata: validate a field as any registered component of ``kind``."""

    def __init__(self, kind: str):
        self.kind = kind

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        from lfdkit.registry import get_registry

        classes = get_registry().spec_classes(self.kind)
        choices = {cls.type_name(): handler.generate_schema(cls) for cls in classes}
        if not choices:  # no component of this kind installed: every value is an error
            kind = self.kind

            def _none_installed(value: Any) -> Any:
                raise PydanticCustomError(f"lfdkit_component_{kind}", "no {kind} types are installed", {"kind": kind})

            def _js(_schema: Any, _handler: Any) -> dict[str, Any]:
                return {"description": f"no {kind} types are installed", "not": {}}

            return core_schema.no_info_plain_validator_function(
                _none_installed, metadata={"pydantic_js_functions": [_js]}
            )
        return core_schema.tagged_union_schema(
            choices=choices,
            discriminator="type",
            custom_error_type=f"lfdkit_component_{self.kind}",
            custom_error_message=f"not a valid {self.kind}",
            custom_error_context={"kind": self.kind},
        )

    def __repr__(self) -> str:
        return f"Component({self.kind!r})"


def Component(kind: str) -> Any:  # noqa: N802  (reads like a type in annotations)
    """Annotation for a field holding any registered component of ``kind``."""
    return Annotated[Any, _ComponentMarker(kind)]
