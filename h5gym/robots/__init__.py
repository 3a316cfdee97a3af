"""Robot files: a URDF plus a small YAML robot file (frames, limbs, contacts, standing posture).

H5 ships as the built-in robot ``h5`` and, with a seat patch under each thigh for the seated
motions, ``h5_seated`` (the same URDF; its extra contacts add to an environment's observation, so
``h5``'s stay as they were); Unitree G1 (``g1``) and Romeo (``romeo``) ship as robot files
whose URDF and meshes come from the optional ``example-robot-data`` package (``make setup-robots``).
Any other robot is named by the path of its robot file, whose ``urdf`` field is relative to that
file or a ``package://`` URL resolved through its ``package_dirs:`` (:mod:`h5gym.robots.urdf`).
The format, field by field: ``docs/robots.md``.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import yaml

from h5gym.dynamics.robot import Robot, build_robot
from h5gym.errors import RobotDescriptionError
from h5gym.robots.urdf import package_dirs, prepared_urdf, resolve

ROBOTS_DIR = Path(__file__).resolve().parent
BUILTIN = {
    "h5": ROBOTS_DIR / "h5" / "h5.yaml",
    "h5_seated": ROBOTS_DIR / "h5" / "h5_seated.yaml",
    "g1": ROBOTS_DIR / "g1" / "g1.yaml",
    "romeo": ROBOTS_DIR / "romeo" / "romeo.yaml",
}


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
    """Absolute path of the URDF of a robot (``package://`` resolved).

    Raises:
        RobotDescriptionError: the URDF file cannot be found; the message names the robot file.
    """
    path = robot_file(name_or_path)
    data = _read(path)
    return _urdf_file(path, data, package_dirs(path, data.get("package_dirs")))


def _urdf_file(path: Path, data: dict, dirs: list[Path]) -> Path:
    if not isinstance(data["urdf"], str):
        raise RobotDescriptionError(
            f"{path}: urdf: expected a file name or package:// URL, got {data['urdf']!r}"
        )
    return resolve(data["urdf"], path.parent, dirs, f"{path}: urdf")


def _read(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RobotDescriptionError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from exc
    if not isinstance(data, dict) or "urdf" not in data:
        raise RobotDescriptionError(f"{path}: a robot file is a mapping with a 'urdf' field")
    return data


@cache
def _load(path: Path) -> Robot:
    data = _read(path)
    dirs = package_dirs(path, data.get("package_dirs"))
    urdf_file = _urdf_file(path, data, dirs)
    try:
        urdf = prepared_urdf(urdf_file, dirs, data.get("frames"))
        return build_robot(urdf, data, source=str(path))
    except RobotDescriptionError as exc:
        message = str(exc)
        raise RobotDescriptionError(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from exc


def load_robot(name_or_path: str | Path = "h5") -> Robot:
    """Load a robot by built-in name (``"h5"``, ``"g1"``, ``"romeo"``) or robot file path (cached
    per file).

    Raises:
        RobotDescriptionError: the robot file, its URDF or a mesh is missing or malformed: one line
            naming the file and the missing piece.
    """
    return _load(robot_file(name_or_path))
