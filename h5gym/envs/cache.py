"""The on-disk cache of the environments' motions, and what registering them needs (no simulator).

The directory named by the environment variable ``H5GYM_CACHE`` (default ``~/.cache/h5gym``) holds one
trajectory file per motion file and generator settings (written by :func:`h5gym.envs.plan.load_plan`)
and one small JSON file per motion file with its duration (:func:`motion_duration_s`), named by the
SHA-256 of the motion file's bytes, the plugin's source, the robot, the settings and h5gym's version
(:func:`motion_key`). Files are written atomically, so concurrent processes at worst compute twice.
This module imports no simulator, so that ``import h5gym`` (which registers the environments) stays
light.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from h5gym.motion.builtin_files import motion_file_path
from h5gym.motion.loader import LoadedMotion, load_motion
from h5gym.motion.registry import build_motion

#: Environment variable naming the on-disk cache directory of equilibrated motions.
CACHE_ENV = "H5GYM_CACHE"
#: Bumped when the cached content or its key changes meaning.
_CACHE_FORMAT = 1


def cache_dir() -> Path:
    """The on-disk cache directory: ``$H5GYM_CACHE``, else ``~/.cache/h5gym``."""
    value = os.environ.get(CACHE_ENV)
    return Path(value).expanduser() if value else Path.home() / ".cache" / "h5gym"


def sha256(data: bytes) -> str:
    """SHA-256 of ``data``, hex."""
    return hashlib.sha256(data).hexdigest()


def motion_key(loaded: LoadedMotion, settings: dict[str, Any]) -> str:
    """SHA-256 naming a motion file's result: file bytes, plugin source, robot, ``settings``, version."""
    from h5gym import __version__

    try:
        plugin_source = Path(inspect.getsourcefile(type(loaded.plugin)) or "").read_bytes()
    except (OSError, TypeError):
        plugin_source = b""
    robot = loaded.robot.urdf + json.dumps(loaded.robot.description, sort_keys=True, default=str)
    return sha256(
        json.dumps(
            {
                "format": _CACHE_FORMAT,
                "h5gym": __version__,
                "motion_sha256": loaded.sha256,
                "plugin_sha256": sha256(plugin_source),
                "robot_sha256": sha256(robot.encode()),
                "settings": settings,
            },
            sort_keys=True,
        ).encode()
    )


def motion_duration_s(motion: str | Path) -> float:
    """Duration of a built-in motion or motion file, s, without equilibrating it.

    The equilibration keeps the plugin's time grid, so this is the input motion's duration; it is
    remembered on disk next to the cached trajectories (a few bytes per motion file), so that
    registering the environments on ``import h5gym`` builds no motion once it has been done.

    Raises:
        MotionSpecError, PluginError, InfeasibleMotionError: the motion cannot be built.
    """
    loaded = load_motion(motion_file_path(motion))
    key = motion_key(loaded, {"dt": loaded.generator.dt, "what": "duration"})
    file = cache_dir() / f"{loaded.path.stem}-{key[:32]}.duration.json"
    try:
        return float(json.loads(file.read_text())["duration_s"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    duration = build_motion(loaded).duration
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".json", dir=file.parent)
        with os.fdopen(fd, "w") as fh:
            json.dump({"duration_s": duration}, fh)
        os.replace(tmp, file)
    except OSError:
        pass  # an unwritable cache only costs the build next time
    return duration
