"""Robot files: a URDF plus a small YAML robot file (frames, limbs, contacts, standing posture).

H5 ships as the built-in robot ``h5``; any other robot is named by the path of its robot file,
whose ``urdf`` field is relative to that file.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import yaml

from h5gym.dynamics.robot import Robot, build_robot
from h5gym.errors import RobotDescriptionError

ROBOTS_DIR = Path(__file__).resolve().parent
BUILTIN = {"h5": ROBOTS_DIR / "h5" / "h5.yaml"}


def robot_file(name_or_path: str | Path) -> Path:
    """The robot file of a built-in robot name or a robot file path."""
    if str(name_or_path) in BUILTIN:
        return BUILTIN[str(name_or_path)]
    path = Path(name_or_path)
    if not path.is_file():
        raise RobotDescriptionError(
            f"unknown robot {str(name_or_path)!r}: not a built-in robot ({', '.join(BUILTIN)}) "
            "nor a robot file"
        )
    return path.resolve()


def urdf_path(name_or_path: str | Path) -> Path:
    """Absolute path of the URDF of a robot."""
    path = robot_file(name_or_path)
    return (path.parent / _read(path)["urdf"]).resolve()


def _read(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RobotDescriptionError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict) or "urdf" not in data:
        raise RobotDescriptionError(f"{path}: a robot file is a mapping with a 'urdf' field")
    return data


@cache
def _load(path: Path) -> Robot:
    data = _read(path)
    urdf = (path.parent / data["urdf"]).read_text()
    try:
        return build_robot(urdf, data)
    except RobotDescriptionError as exc:
        raise RobotDescriptionError(f"{path}: {exc}") from exc


def load_robot(name_or_path: str | Path = "h5") -> Robot:
    """Load a robot by built-in name (``"h5"``) or robot file path (cached per file)."""
    return _load(robot_file(name_or_path))
