"""The motion file: which plugin builds the motion, for which robot, with which parameters.

A motion file is YAML::

    plugin: walk            # which plugin builds it
    robot: h5               # built-in robot name or robot file (relative to this file); default h5
    params: {steps: 6, step_length: 0.15}   # the plugin's parameters (its Params model)
    generator: {gain: 0.5, tol_mm: 1.0}     # equilibration settings, all optional (gain: auto)
    scene: []               # scene objects; when absent, the plugin's default scene
    controller:             # gains of balance controllers for this motion, all optional
      torso_compliance: {k_zmp: 0.8}

:class:`MotionFile` is that file with ``params`` as a plain mapping; :func:`plugin_motion_file`
specialises it to one plugin, ``params`` validated by the plugin's ``Params`` model, and
:func:`motion_file_schema` is the JSON schema of every installed plugin's motion file.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, create_model, field_validator

from h5gym.motion.plugin import MotionPlugin
from h5gym.scene import Scene

#: Version of JSON Schema that :func:`motion_file_schema` follows.
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


class GeneratorSettings(BaseModel):
    """Settings of the equilibration (Kagami et al.'s iteration), each with a default."""

    model_config = ConfigDict(extra="forbid")
    gain: float | Literal["auto"] = Field(
        default="auto",
        description="gain K of the torso correction per iteration, 0 < K < 1, or auto (the gain "
        "measured from the iterations, falling back to K = 0.5)",
    )
    tol_mm: float = Field(default=1.0, gt=0, description="stop when the mean ZMP error is below this, mm")
    max_iter: int = Field(default=50, ge=0, description="most iterations (0: no equilibration)")
    method: Literal["kagami", "preview_control", "preview_control2"] = Field(
        default="kagami",
        description="equilibration method: Kagami et al.'s iteration, or Kajita's preview control "
        "in one stage or two (the second fed with the multibody ZMP error of the first)",
    )
    dt: float = Field(default=0.005, gt=0, description="sample period Δt of the trajectory, s")

    @field_validator("gain", mode="before")
    @classmethod
    def _gain_in_range(cls, value: object) -> object:
        """``auto`` or a number strictly between 0 and 1 (the message names both)."""
        if value == "auto":
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"must be auto or a number > 0 and < 1 (the gain K), got {value!r}")
        if not value > 0.0:
            raise ValueError(f"must be > 0, got {value}")
        if not value < 1.0:
            raise ValueError(f"must be < 1, got {value}")
        return float(value)


class MotionFile(BaseModel):
    """A motion file; ``params`` is the mapping given to the plugin's ``Params`` model."""

    model_config = ConfigDict(extra="forbid")
    plugin: str = Field(description="name of the plugin that builds the motion (see `h5gym plugins`)")
    robot: str = Field(
        default="h5", description="built-in robot name or robot file path, relative to the motion file"
    )
    params: dict[str, Any] = Field(default_factory=dict, description="the plugin's parameters")
    generator: GeneratorSettings = Field(
        default_factory=GeneratorSettings, description="equilibration settings"
    )
    scene: Scene | None = Field(
        default=None, description="static scene objects; when absent, the plugin's default scene"
    )
    controller: dict[str, dict[str, Annotated[float, Field(ge=0, allow_inf_nan=False)]]] = Field(
        default_factory=dict,
        description="gains of balance controllers for this motion, by controller name (e.g. "
        "torso_compliance: {k_zmp: 0.8}): gymnasium.make(..., controller=NAME) uses them unless "
        "controller_gains is given; gains not named keep the controller's defaults (each finite, >= 0)",
    )


def _camel(name: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in name.replace("-", "_").split("_"))


def plugin_motion_file(plugin: type[MotionPlugin]) -> type[MotionFile]:
    """:class:`MotionFile` with ``plugin`` fixed to the plugin's name and ``params`` its ``Params``.

    Validating a file with this model checks the parameters too, with errors located at
    ``params.<field>``; the ``params`` of the result is an instance of the plugin's ``Params``
    (not a dict). ``params`` may be left out when every parameter has a default.
    """
    params = plugin.Params
    has_defaults = all(not field.is_required() for field in params.model_fields.values())
    doc = (plugin.__doc__ or "").strip().splitlines()
    default: dict[str, Any] = {"default_factory": params} if has_defaults else {}
    params_field = Field(
        **default,
        title=f"{plugin.name} parameters",
        description=doc[0] if doc else f"parameters of plugin {plugin.name}",
    )
    name_type: Any = Literal[plugin.name]
    model: type[MotionFile] = create_model(
        f"{_camel(plugin.name)}MotionFile",
        __base__=MotionFile,
        __doc__=f"A motion file of plugin {plugin.name!r}.",
        plugin=(name_type, Field(description="name of the plugin that builds the motion")),
        params=(params, params_field),
    )
    return model


def motion_file_schema(plugins: Iterable[type[MotionPlugin]]) -> dict[str, Any]:
    """JSON schema of a motion file of any of ``plugins``, told apart by ``plugin`` (one document)."""
    models = [plugin_motion_file(p) for p in plugins]
    if not models:
        schema = MotionFile.model_json_schema()
    elif len(models) == 1:
        schema = models[0].model_json_schema()
    else:
        union: Any = Annotated[Union[tuple(models)], Field(discriminator="plugin")]  # noqa: UP007
        schema = TypeAdapter(union).json_schema()
    schema.pop("title", None)
    return {"$schema": JSON_SCHEMA_DIALECT, "title": "h5gym motion file", **schema}
