"""The trajectory file (``.npz``): the exchange format between generator, simulator and users.

Keys (see docs/file_format.md): ``t`` (T,), ``q`` (T, 7+n), ``joint_names`` (n,), ``zmp_ref``
(T, 3), ``zmp`` (T, 3), ``support_normal`` (T, 3), ``contact_names`` (k,), ``contacts`` (T, k)
bool, ``robot_urdf`` () str, ``meta`` () str JSON; plus ``robot_description`` () str JSON, the
robot file, so that a file alone rebuilds the :class:`~h5gym.dynamics.robot.Robot`. Files load
with ``numpy.load(path, allow_pickle=False)``. Writing is atomic: a failed write leaves no file
behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from h5gym.dynamics.robot import Robot, build_robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.errors import H5GymError, OutputPathError


@dataclass(frozen=True)
class TrajectoryFile:
    """The content of a trajectory file (see the module docstring for units and frames)."""

    t: np.ndarray
    q: np.ndarray
    joint_names: tuple[str, ...]
    zmp_ref: np.ndarray
    zmp: np.ndarray
    support_normal: np.ndarray
    contact_names: tuple[str, ...]
    contacts: np.ndarray
    robot_urdf: str
    robot_description: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Sample period Δt, s."""
        return float(self.t[1] - self.t[0])

    def robot(self) -> Robot:
        """The robot the trajectory was made for, rebuilt from the file alone."""
        return build_robot(self.robot_urdf, self.robot_description)


def save_trajectory(path: str | Path, traj: TrajectoryFile) -> Path:
    """Write ``traj`` to ``path`` atomically (temporary file in the same folder, then rename).

    Missing folders are created.

    Raises:
        OutputPathError: the file cannot be written there (names the path and the system's reason).
    """
    path = Path(path)
    arrays = {
        "t": np.asarray(traj.t, dtype=float),
        "q": np.asarray(traj.q, dtype=float),
        "joint_names": np.asarray(traj.joint_names, dtype=str),
        "zmp_ref": np.asarray(traj.zmp_ref, dtype=float),
        "zmp": np.asarray(traj.zmp, dtype=float),
        "support_normal": np.asarray(traj.support_normal, dtype=float),
        "contact_names": np.asarray(traj.contact_names, dtype=str),
        "contacts": np.asarray(traj.contacts, dtype=bool),
        "robot_urdf": np.asarray(traj.robot_urdf),
        "robot_description": np.asarray(json.dumps(traj.robot_description)),
        "meta": np.asarray(json.dumps(traj.meta)),
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_atomically(path, arrays)
    except OSError as exc:
        raise OutputPathError(str(path), f"cannot write the trajectory file: {exc.strerror or exc}") from None
    return path


def _write_atomically(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` into a temporary file next to ``path``, renamed to it when complete."""
    fd, tmp = tempfile.mkstemp(suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_trajectory(path: str | Path) -> TrajectoryFile:
    """Read a trajectory file; raise :class:`H5GymError` naming the missing key or bad shape."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise H5GymError(f"{path}: not a trajectory file ({exc})") from exc
    with data:
        required = (
            "t",
            "q",
            "joint_names",
            "zmp_ref",
            "zmp",
            "support_normal",
            "contact_names",
            "contacts",
            "robot_urdf",
            "robot_description",
            "meta",
        )
        missing = [k for k in required if k not in data.files]
        if missing:
            raise H5GymError(f"{path}: not a trajectory file, missing {', '.join(missing)}")
        traj = TrajectoryFile(
            t=data["t"],
            q=data["q"],
            joint_names=tuple(str(s) for s in data["joint_names"]),
            zmp_ref=data["zmp_ref"],
            zmp=data["zmp"],
            support_normal=data["support_normal"],
            contact_names=tuple(str(s) for s in data["contact_names"]),
            contacts=data["contacts"],
            robot_urdf=str(data["robot_urdf"]),
            robot_description=json.loads(str(data["robot_description"])),
            meta=json.loads(str(data["meta"])),
        )
    n = len(traj.t)
    if traj.q.shape != (n, 7 + len(traj.joint_names)) or traj.contacts.shape != (n, len(traj.contact_names)):
        raise H5GymError(
            f"{path}: inconsistent shapes (t {traj.t.shape}, q {traj.q.shape}, "
            f"contacts {traj.contacts.shape})"
        )
    return traj


def from_wbt(
    wbt: WholeBodyTrajectory, q: np.ndarray, zmp: np.ndarray, meta: dict[str, Any] | None = None
) -> TrajectoryFile:
    """The trajectory file of a whole-body trajectory, its configurations and multibody ZMP."""
    names = tuple(wbt.contacts)
    return TrajectoryFile(
        t=wbt.t,
        q=q,
        joint_names=wbt.robot.joint_names,
        zmp_ref=wbt.zmp_ref,
        zmp=zmp,
        support_normal=wbt.support_normal,
        contact_names=names,
        contacts=np.stack([wbt.contacts[n] for n in names], axis=1),
        robot_urdf=wbt.robot.urdf,
        robot_description=wbt.robot.description,
        meta={"motion": wbt.name, **wbt.meta, **(meta or {})},
    )


def save(result: Any, path: str | Path) -> Path:
    """Write a trajectory file (``h5gym.save``): ``result`` is what :func:`h5gym.equilibrate`
    returns (an :class:`~h5gym.equilibrium.generator.EquilibrationResult`: its equilibrated
    whole-body trajectory, configurations and multibody ZMP, and the figures of the run in
    ``meta``), a :class:`~h5gym.pipeline.Generated` or a :class:`TrajectoryFile`.

    The file is written atomically (see :func:`save_trajectory`); returns its path.

    Raises:
        TypeError: ``result`` is none of these.
        OutputPathError: the file cannot be written there.
    """
    if isinstance(result, TrajectoryFile):
        traj = result
    elif isinstance(getattr(result, "trajectory", None), TrajectoryFile):  # a pipeline.Generated
        traj = result.trajectory
    elif all(hasattr(result, name) for name in ("wbt", "q", "zmp", "error_history_mm")):
        traj = from_wbt(
            result.wbt,
            result.q,
            result.zmp,
            {
                "generator": {"method": result.method},
                "iterations": result.iterations,
                "stop_reason": result.stop_reason,
                "error_history_mm": list(result.error_history_mm),
                "final_error_mm": result.final_error_mm,
                "elapsed_s": result.elapsed_s,
                "gain_mode": result.gain_mode,
                "gains": [list(g) for g in result.gains],
            },
        )
    else:
        raise TypeError(
            "h5gym.save: expected the result of h5gym.equilibrate, a Generated or a TrajectoryFile, "
            f"got {type(result).__name__}"
        )
    return save_trajectory(path, traj)


def load(path: str | Path) -> TrajectoryFile:
    """Read a trajectory file (``h5gym.load``): its time grid, configurations, desired and multibody
    ZMP, contact schedule, robot and ``meta`` (see :class:`TrajectoryFile`; ``.robot()`` rebuilds
    the robot).

    Raises:
        H5GymError: not a trajectory file (names the missing key or the bad shape).
    """
    return load_trajectory(path)
