"""Reading a motion file: YAML in, a validated :class:`LoadedMotion` out, or one line saying why not.

Every problem is a :class:`~h5gym.errors.MotionSpecError` naming the file, the line and the field,
e.g. ``walk.yaml:3: params.steps: must be >= 1, got -3``. Lines come from the composed YAML
document: a field's line is where its value starts (an unknown field: where its key is; a missing
field: where the mapping that lacks it starts).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import yaml
from pydantic import ValidationError

from h5gym.dynamics.robot import Robot
from h5gym.errors import H5GymError, InfeasibleMotionError, InfeasibleMotionFileError, MotionSpecError
from h5gym.motion.exceptions import PluginError
from h5gym.motion.messages import FieldPath, describe_error, field_name, show
from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.motion.registry import describe_exception, get_plugin
from h5gym.motion.spec import GeneratorSettings, MotionFile, plugin_motion_file
from h5gym.robots import BUILTIN, load_robot
from h5gym.scene import Scene


@dataclass(frozen=True)
class LoadedMotion:
    """A validated motion file, ready for :func:`~h5gym.motion.registry.build_motion`.

    Attributes:
        path: the motion file.
        file: its content, validated; ``params`` holds every parameter, defaults included.
        plugin: an instance of the plugin that builds it.
        params: the validated parameters (an instance of the plugin's ``Params``).
        robot: the robot the motion is for.
        scene: the scene objects: the file's, or the plugin's default scene when it names none.
        generator: the equilibration settings.
        sha256: SHA-256 of the file's bytes, hex.
        overrides: parameter values given by :func:`load_motion`'s ``overrides``, by key.
    """

    path: Path
    file: MotionFile
    plugin: MotionPlugin
    params: MotionParams
    robot: Robot
    scene: Scene
    generator: GeneratorSettings
    sha256: str
    overrides: dict[str, Any] = field(default_factory=dict)

    @contextmanager
    def locating_infeasibility(self) -> Iterator[None]:
        """Re-raise an :class:`~h5gym.errors.InfeasibleMotionError` of the block located in this file.

        The error becomes an :class:`~h5gym.errors.InfeasibleMotionFileError` that adds the file,
        the plugin, the parameters that differ from the plugin's defaults (with their values) and
        the names of those that set the limbs' poses (the plugin's ``pose_params``, else all).
        """
        try:
            yield
        except InfeasibleMotionFileError:
            raise
        except InfeasibleMotionError as exc:
            fields = type(self.params).model_fields
            values = self.params.model_dump()
            changed = {
                name: show(values[name])
                for name, info in fields.items()
                if info.is_required() or values[name] != info.get_default(call_default_factory=True)
            }
            pose = self.plugin.pose_params
            raise InfeasibleMotionFileError(
                exc,
                file=str(self.path),
                plugin=self.plugin.name,
                changed=changed,
                pose_params=list(fields) if pose is None else pose,
            ) from exc


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """Parameter overrides from ``KEY=VALUE`` strings (the CLI's ``--set``), values read as YAML.

    ``["steps=10", "step_length=0.2", "mirror=true"]`` gives ``{"steps": 10, "step_length": 0.2,
    "mirror": True}``; a later item for the same key wins.

    Raises:
        MotionSpecError: an item is not ``KEY=VALUE`` or its value is not valid YAML.
    """
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise MotionSpecError(f"--set {item!r}: expected KEY=VALUE, e.g. steps=10")
        try:
            overrides[key] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or "not valid YAML"
            raise MotionSpecError(f"--set {item!r}: the value is not valid YAML: {problem}") from None
    return overrides


def _compose(text: str, file: str) -> tuple[yaml.Node | None, Any]:
    """The YAML document's root node and its value (None, None for an empty document)."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        return node, (None if node is None else loader.construct_document(node))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "not valid YAML"
        line = None if mark is None else mark.line + 1
        column = "" if mark is None else f" (column {mark.column + 1})"
        raise MotionSpecError(f"invalid YAML: {problem}{column}", file=file, line=line) from None
    except yaml.YAMLError as exc:
        raise MotionSpecError(f"invalid YAML: {exc}", file=file) from None
    finally:
        loader.dispose()


def _line(node: yaml.Node) -> int:
    return int(node.start_mark.line) + 1


def _check_duplicate_keys(
    node: yaml.Node, file: str, path: FieldPath = (), seen_nodes: set[int] | None = None
) -> None:
    """Raise at the second occurrence of a key in any mapping (YAML would keep the last silently)."""
    seen_nodes = set() if seen_nodes is None else seen_nodes
    if id(node) in seen_nodes:
        return
    seen_nodes.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first: dict[str, int] = {}
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in first:
                    raise MotionSpecError(
                        f"duplicate key (first given on line {first[key.value]})",
                        file=file,
                        line=_line(key),
                        field=field_name((*path, key.value)),
                    )
                first[key.value] = _line(key)
            _check_duplicate_keys(value, file, (*path, str(key.value)), seen_nodes)
    elif isinstance(node, yaml.SequenceNode):
        for k, item in enumerate(node.value):
            _check_duplicate_keys(item, file, (*path, k), seen_nodes)


def _locate(root: yaml.Node, path: FieldPath) -> tuple[yaml.Node, yaml.Node | None]:
    """The value node at ``path`` and its key node (None for a list item or the root).

    Stops at the deepest node that exists: for a missing key, that is the mapping lacking it.
    """
    key_node: yaml.Node | None = None
    node = root
    for item in path:
        if isinstance(node, yaml.MappingNode):
            pairs = [(k, v) for k, v in node.value if isinstance(k, yaml.ScalarNode) and k.value == str(item)]
            if not pairs:
                break
            key_node, node = pairs[-1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(item, int) and item < len(node.value):
            key_node, node = None, node.value[item]
        else:
            break
    return node, key_node


def _spec_error(
    model: type[MotionFile],
    exc: ValidationError,
    data: dict[str, Any],
    root: yaml.Node,
    file: str,
    overrides: dict[str, Any],
) -> MotionSpecError:
    """The validation error that comes first in the file (overrides first of all), as one line."""
    located: list[tuple[int, MotionSpecError]] = []
    for error in exc.errors():
        problem = describe_error(model, error, data)
        name = field_name(problem.path)
        if problem.path[:1] == ("params",) and len(problem.path) > 1 and problem.path[1] in overrides:
            located.append(
                (0, MotionSpecError(f"{problem.message} (from an override)", file=file, field=name))
            )
            continue
        node, key_node = _locate(root, problem.path[:-1] if problem.at == "parent" else problem.path)
        line = _line(key_node if problem.at == "key" and key_node is not None else node)
        located.append((line, MotionSpecError(problem.message, file=file, line=line, field=name)))
    return min(located, key=lambda item: item[0])[1]


def _read(path: Path, file: str) -> tuple[bytes, yaml.Node, dict[str, Any]]:
    """The file's bytes, its YAML root node and its top-level mapping."""
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except OSError as exc:
        raise MotionSpecError(f"cannot read the motion file: {exc.strerror}", file=file) from None
    except UnicodeDecodeError:
        raise MotionSpecError("not a UTF-8 text file", file=file) from None
    root, data = _compose(text, file)
    if root is None or data is None:
        raise MotionSpecError("empty motion file; it needs at least 'plugin: NAME'", file=file)
    if not isinstance(data, dict):
        raise MotionSpecError(
            f"a motion file is a mapping (plugin: ..., params: ...), got a {type(data).__name__}",
            file=file,
            line=_line(root),
        )
    _check_duplicate_keys(root, file)
    return raw, root, data


def _plugin_class(data: dict[str, Any], root: yaml.Node, file: str) -> type[MotionPlugin]:
    """The plugin the file names."""
    if "plugin" not in data:
        raise MotionSpecError(
            "required field missing; which plugin builds the motion (see `h5gym plugins`)",
            file=file,
            line=_line(root),
            field="plugin",
        )
    line = _line(_locate(root, ("plugin",))[0])
    if not isinstance(data["plugin"], str):
        raise MotionSpecError(
            f"must be a plugin name, got {show(data['plugin'])}", file=file, line=line, field="plugin"
        )
    try:
        return get_plugin(data["plugin"])
    except MotionSpecError as exc:
        raise MotionSpecError(exc.reason, file=file, line=line, field="plugin") from None


def _robot(name: str, path: Path, root: yaml.Node, file: str) -> Robot:
    """The robot the file names: a built-in robot, or a robot file relative to the motion file."""
    line = _line(_locate(root, ("robot",))[0])
    robot_file = path.parent / name
    if name not in BUILTIN and not robot_file.is_file():
        raise MotionSpecError(
            f"unknown robot {name!r}: not a built-in robot ({', '.join(BUILTIN)}) nor a robot file "
            f"(looked for {robot_file})",
            file=file,
            line=line,
            field="robot",
        )
    try:
        return load_robot(name if name in BUILTIN else robot_file)
    except H5GymError as exc:
        raise MotionSpecError(str(exc), file=file, line=line, field="robot") from None


def _scene(plugin: MotionPlugin, params: MotionParams, given: Scene | None) -> Scene:
    """The file's scene, or the plugin's default scene when the file names none."""
    if given is not None:
        return list(given)
    try:
        return list(plugin.default_scene(params))
    except H5GymError:
        raise
    except Exception as exc:  # a plugin is third-party code: report whatever it raises
        raise PluginError(plugin.name, f"failed in default_scene: {describe_exception(exc)}") from exc


def load_motion(path: str | Path, overrides: dict[str, Any] | None = None) -> LoadedMotion:
    """Read, validate and resolve a motion file.

    Args:
        path: the motion file (YAML).
        overrides: parameter values that replace or add to the file's ``params`` before
            validation (see :func:`parse_overrides`); an unknown key is an error as in the file.

    Raises:
        MotionSpecError: the file is unreadable, not YAML, empty, names an unknown plugin or robot,
            or has a field that is unknown, missing or invalid; one line naming file, line, field.
        PluginError: the plugin failed to load, to instantiate or to make its default scene.
    """
    path = Path(path)
    file = str(path)
    overrides = dict(overrides or {})
    raw, root, data = _read(path, file)
    plugin_cls = _plugin_class(data, root, file)
    for key in ("params", "generator"):  # an empty `params:` means none given
        if key in data and data[key] is None:
            data[key] = {}
    params_given = data.setdefault("params", {})
    if overrides:
        if not isinstance(params_given, dict):
            raise MotionSpecError(
                f"must be a mapping, got {show(params_given)}",
                file=file,
                line=_line(_locate(root, ("params",))[0]),
                field="params",
            )
        data["params"] = {**params_given, **overrides}
    model = plugin_motion_file(plugin_cls)
    try:
        spec = model.model_validate(data)
    except ValidationError as exc:
        raise _spec_error(model, exc, data, root, file, overrides) from None
    params = cast(MotionParams, spec.params)  # the specialised model validated it with Params
    robot = _robot(spec.robot, path, root, file)
    try:
        plugin = plugin_cls()
    except Exception as exc:  # a plugin is third-party code: report whatever it raises
        raise PluginError(plugin_cls.name, f"failed to instantiate: {describe_exception(exc)}") from exc
    scene = _scene(plugin, params, spec.scene)
    resolved = MotionFile(
        plugin=plugin_cls.name,
        robot=spec.robot,
        params=params.model_dump(mode="json"),
        generator=spec.generator,
        scene=spec.scene,
        controller=spec.controller,
    )
    return LoadedMotion(
        path=path,
        file=resolved,
        plugin=plugin,
        params=params,
        robot=robot,
        scene=scene,
        generator=spec.generator,
        sha256=hashlib.sha256(raw).hexdigest(),
        overrides=overrides,
    )
