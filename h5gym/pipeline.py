"""The path of the data: motion file -> plugin -> whole-body trajectory -> equilibration -> file.

One function, :func:`generate`, used by ``h5gym generate``, the environments and the scripts.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.equilibrium.generator import EquilibrationResult, equilibrate, equilibrate_preview_control
from h5gym.motion.loader import LoadedMotion, load_motion
from h5gym.motion.registry import build_motion
from h5gym.trajfile import TrajectoryFile, from_wbt


@dataclass(frozen=True)
class Generated:
    """A generated motion: the loaded file, the input WBT, the equilibration and the file content."""

    motion: LoadedMotion
    input: WholeBodyTrajectory
    result: EquilibrationResult
    trajectory: TrajectoryFile


def generate(
    path: str | Path,
    overrides: dict[str, Any] | None = None,
    *,
    gain: float | None = None,
    tol_mm: float | None = None,
    max_iter: int | None = None,
    method: str | None = None,
    progress: bool | None = None,
) -> Generated:
    """Load, build and equilibrate a motion file; settings given here override the file's.

    Raises:
        MotionSpecError: the file is malformed (file, line, field).
        InfeasibleMotionError: the motion cannot be realised (limb, time).
        NotConvergedError: the equilibration diverges (error history).
    """
    motion = load_motion(path, overrides)
    settings = motion.generator.model_copy(
        update={
            k: v
            for k, v in {"gain": gain, "tol_mm": tol_mm, "max_iter": max_iter, "method": method}.items()
            if v is not None
        }
    )
    wbt = build_motion(motion, settings.dt)
    if settings.method == "preview_control":
        result = equilibrate_preview_control(wbt)
    else:
        result = equilibrate(
            wbt, gain=settings.gain, tol_mm=settings.tol_mm, max_iter=settings.max_iter, progress=progress
        )
    meta = {
        "plugin": motion.file.plugin,
        "params": motion.params.model_dump(),
        "scene": [obj.model_dump() for obj in motion.scene],
        "source_sha256": motion.sha256,
        "generator": {**settings.model_dump(), "method": result.method},
        "iterations": result.iterations,
        "stop_reason": result.stop_reason,
        "error_history_mm": result.error_history_mm,
        "final_error_mm": result.final_error_mm,
        "elapsed_s": result.elapsed_s,
    }
    return Generated(motion, wbt, result, from_wbt(result.wbt, result.q, result.zmp, meta))
