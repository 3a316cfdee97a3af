"""Discovery of motion plugins, and building a motion with one without trusting it.

Plugins come from two places:

- the entry-point group ``h5gym.motions`` of installed distributions (h5gym's own plugins, in the
  top-level ``plugins/`` directory installed as ``h5gym_plugins``, and third-party packages)::

      [project.entry-points."h5gym.motions"]
      walk = "h5gym_plugins.walk:Walk"

- the directories named by the environment variable ``H5GYM_PLUGIN_PATH`` (separated by
  ``os.pathsep``): every ``*.py`` file there not starting with ``_`` is imported and each concrete
  :class:`~h5gym.motion.plugin.MotionPlugin` subclass defined in it registered by its ``name``.
  A directory earlier in the path shadows a later one. A file that defines a plugin of the same
  name as an installed (entry-point) plugin is an error naming both files: it never replaces the
  installed plugin silently.

A plugin that does not import, or whose class is not a usable plugin, is kept as a
:class:`PluginSource` with its ``error``; naming it raises :class:`PluginError` with that error, so
one broken plugin never hides the others. Discovery is done once per value of the variable.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
import traceback
from dataclasses import dataclass
from difflib import get_close_matches
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING

from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.errors import H5GymError, MotionSpecError
from h5gym.motion.exceptions import PluginError
from h5gym.motion.plugin import MotionParams, MotionPlugin

if TYPE_CHECKING:
    from h5gym.motion.loader import LoadedMotion

#: Entry-point group under which distributions register motion plugins.
ENTRY_POINT_GROUP = "h5gym.motions"
#: Environment variable naming directories of plugin files, separated by ``os.pathsep``.
PLUGIN_PATH_ENV = "H5GYM_PLUGIN_PATH"

_IMPORTLIB_DIR = os.path.dirname(importlib.util.__file__)


@dataclass(frozen=True)
class PluginSource:
    """Where a plugin came from and whether it loaded.

    Attributes:
        name: the plugin's name (for a file that did not import: the file's stem).
        origin: the entry point (``h5gym_plugins.walk:Walk``) or the file it was loaded from.
        plugin: the plugin class, or None when it failed to load.
        error: what went wrong when it failed to load, else None.
    """

    name: str
    origin: str
    plugin: type[MotionPlugin] | None = None
    error: str | None = None

    def failure(self) -> PluginError:
        """The error to raise for this plugin when it did not load: its name, origin and error."""
        return PluginError(self.name, f"({self.origin}) {self.error}")


def describe_exception(exc: BaseException) -> str:
    """``Type: message at file:line``: the innermost line of the traceback outside the import system."""
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg} at {exc.filename}:{exc.lineno}"
    frames = [
        f
        for f in traceback.extract_tb(exc.__traceback__)
        if not (f.filename.startswith(("<", _IMPORTLIB_DIR)) or f.filename == __file__)
    ]
    where = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def _class_problem(cls: object) -> str | None:
    """Why ``cls`` is not a usable plugin class (``is not usable: ...``), or None."""
    if not (inspect.isclass(cls) and issubclass(cls, MotionPlugin)):
        return f"is not usable: {cls!r} is not a MotionPlugin subclass"
    if inspect.isabstract(cls):
        return f"is not usable: class {cls.__name__} does not implement build"
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        return f"is not usable: class {cls.__name__} has no name (set the class attribute name = '...')"
    params = getattr(cls, "Params", None)
    if not (inspect.isclass(params) and issubclass(params, MotionParams)):
        return f"is not usable: class {cls.__name__}: Params must be a MotionParams subclass, got {params!r}"
    unknown = [p for p in cls.pose_params or () if p not in params.model_fields]
    if unknown:
        return f"is not usable: class {cls.__name__}: pose_params names no parameter {', '.join(unknown)}"
    return None


@cache
def _entry_point_plugins() -> dict[str, PluginSource]:
    """Plugins registered under :data:`ENTRY_POINT_GROUP`, by name."""
    found: dict[str, PluginSource] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in found:
            continue
        try:
            cls = ep.load()
        except Exception as exc:  # a plugin module may raise anything while importing
            found[ep.name] = PluginSource(
                ep.name, ep.value, error=f"failed to import: {describe_exception(exc)}"
            )
            continue
        problem = _class_problem(cls)
        if problem is None and cls.name != ep.name:
            problem = f"is not usable: the entry point names class {cls.__name__}, whose name is {cls.name!r}"
        found[ep.name] = PluginSource(ep.name, ep.value, plugin=None if problem else cls, error=problem)
    return found


def _import_file(path: Path) -> list[PluginSource]:
    """Import one plugin file; its plugins (or why it has none usable)."""
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    module_name = f"_h5gym_plugin_{digest}_{path.stem}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        return [PluginSource(path.stem, str(path), error="failed to import: not a Python module")]
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # pydantic resolves the annotations of Params through it
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # a plugin file may raise anything while importing
        del sys.modules[module_name]
        return [PluginSource(path.stem, str(path), error=f"failed to import: {describe_exception(exc)}")]
    # Plugin classes defined here; an abstract class that sets no name is a base of others.
    classes = [
        obj
        for obj in vars(module).values()
        if inspect.isclass(obj)
        and issubclass(obj, MotionPlugin)
        and obj.__module__ == module_name
        and not (inspect.isabstract(obj) and "name" not in vars(obj))
    ]
    if not classes:
        return [
            PluginSource(
                path.stem, str(path), error="is not usable: the file defines no MotionPlugin subclass"
            )
        ]
    sources = []
    for cls in classes:
        problem = _class_problem(cls)
        name = cls.name if problem is None else getattr(cls, "name", None) or cls.__name__
        sources.append(PluginSource(str(name), str(path), plugin=None if problem else cls, error=problem))
    return sources


@cache
def _path_plugins(plugin_path: str) -> dict[str, PluginSource]:
    """Plugins of the files in the directories of ``plugin_path`` (os.pathsep-separated), by name."""
    found: dict[str, PluginSource] = {}
    for entry in plugin_path.split(os.pathsep):
        if not entry:
            continue
        directory = Path(entry).expanduser()
        if not directory.is_dir():
            raise H5GymError(f"{PLUGIN_PATH_ENV}: {entry!r} is not a directory")
        for path in sorted(directory.resolve().glob("*.py")):
            if path.name.startswith("_"):
                continue
            for source in _import_file(path):
                found.setdefault(source.name, source)
    return found


def _entry_point_file(source: PluginSource) -> str:
    """The file of an entry-point plugin (its class's module), or the entry point when unknown."""
    module = sys.modules.get(source.plugin.__module__) if source.plugin is not None else None
    path = getattr(module, "__file__", None)
    return f"{source.origin} in {path}" if path else source.origin


def _conflict(path_source: PluginSource, installed: PluginSource) -> PluginSource:
    """The broken source of a name that both a plugin-path file and an installed plugin define."""
    return PluginSource(
        path_source.name,
        path_source.origin,
        error=(
            f"is defined twice: by the plugin file {path_source.origin} ({PLUGIN_PATH_ENV}) and by the "
            f"installed plugin {_entry_point_file(installed)}; rename the plugin of the file (its class "
            "attribute name), a plugin file cannot replace an installed plugin"
        ),
    )


def plugin_sources() -> dict[str, PluginSource]:
    """Every plugin found, loaded or not, by name (sorted).

    A name that a plugin-path file and an installed plugin (entry point) both define is a broken
    source naming both files: a file never silently replaces an installed plugin.
    """
    found = dict(_path_plugins(os.environ.get(PLUGIN_PATH_ENV, "")))
    for name, source in _entry_point_plugins().items():
        found[name] = _conflict(found[name], source) if name in found else source
    return dict(sorted(found.items()))


def available_plugins() -> dict[str, type[MotionPlugin]]:
    """The plugins that loaded, by name (sorted)."""
    return {name: s.plugin for name, s in plugin_sources().items() if s.plugin is not None}


def get_plugin(name: str) -> type[MotionPlugin]:
    """The plugin class named ``name``.

    Raises:
        MotionSpecError: no plugin has that name (field ``plugin``; lists the installed ones).
        PluginError: the plugin is installed but failed to load.
    """
    sources = plugin_sources()
    source = sources.get(name)
    if source is None:
        close = get_close_matches(name, list(sources), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        installed = ", ".join(sources) or "none"
        raise MotionSpecError(f"unknown plugin {name!r}; {hint}installed: {installed}", field="plugin")
    if source.plugin is None:
        raise source.failure()
    return source.plugin


def build_motion(loaded: LoadedMotion, dt: float | None = None) -> WholeBodyTrajectory:
    """The whole-body trajectory of a loaded motion file, built by its plugin and checked.

    Args:
        loaded: the motion file, as :func:`~h5gym.motion.loader.load_motion` returns it.
        dt: sample period Δt, s (default: the file's ``generator.dt``).

    Errors the plugin raises on purpose (:class:`~h5gym.errors.H5GymError`) pass through, a
    :class:`~h5gym.errors.MotionSpecError` with the file added; an
    :class:`~h5gym.errors.InfeasibleMotionError` becomes an
    :class:`~h5gym.errors.InfeasibleMotionFileError` naming the file and the parameters.

    Raises:
        PluginError: the plugin raised any other exception, returned something other than a
            :class:`WholeBodyTrajectory`, or one that fails
            :meth:`WholeBodyTrajectory.validate` or is not sampled every ``dt`` s.
    """
    step = loaded.generator.dt if dt is None else dt
    name = loaded.plugin.name
    try:
        with loaded.locating_infeasibility():
            wbt = loaded.plugin.build(loaded.params, loaded.robot, loaded.scene, step)
    except MotionSpecError as exc:  # a parameter the build found wrong: name the file too
        if exc.file is not None:
            raise
        raise MotionSpecError(exc.reason, file=str(loaded.path), field=exc.field) from exc
    except H5GymError:
        raise
    except Exception as exc:  # a plugin is third-party code: report whatever it raises
        raise PluginError(name, f"failed in build: {describe_exception(exc)}") from exc
    if not isinstance(wbt, WholeBodyTrajectory):
        raise PluginError(name, f"returned {type(wbt).__name__}, not a WholeBodyTrajectory")
    try:
        wbt.validate()
    except H5GymError as exc:
        raise PluginError(name, f"returned a malformed trajectory: {exc}") from exc
    if abs(wbt.dt - step) > 1e-9:
        raise PluginError(
            name, f"returned a malformed trajectory: sampled every {wbt.dt:g} s, asked for {step:g} s"
        )
    return wbt
