"""Motions as users author them: a YAML motion file, turned by a plugin into a whole-body trajectory.

The path of the data: :func:`load_motion` reads and validates the file (:mod:`.spec`,
:mod:`.loader`), the registry finds the plugin it names (:mod:`.registry`), and
:func:`build_motion` has the plugin build the statically stable
:class:`~h5gym.dynamics.wbt.WholeBodyTrajectory` with its desired ZMP (:mod:`.plugin`).
The built-in motion files are found by name with :func:`motion_file_path` (:mod:`.builtin_files`).
"""

from h5gym.motion.builtin_files import builtin_motion_files, motion_file_path
from h5gym.motion.exceptions import PluginError
from h5gym.motion.loader import LoadedMotion, load_motion, parse_overrides
from h5gym.motion.plugin import Foothold, MotionParams, MotionPlugin
from h5gym.motion.registry import available_plugins, build_motion, get_plugin
from h5gym.motion.spec import GeneratorSettings, MotionFile

__all__ = [
    "Foothold",
    "GeneratorSettings",
    "LoadedMotion",
    "MotionFile",
    "MotionParams",
    "MotionPlugin",
    "PluginError",
    "available_plugins",
    "build_motion",
    "builtin_motion_files",
    "get_plugin",
    "load_motion",
    "motion_file_path",
    "parse_overrides",
]
