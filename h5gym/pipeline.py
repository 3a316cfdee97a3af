"""The path of the data: motion file -> plugin -> whole-body trajectory -> equilibration -> file.

One function, :func:`generate`, used by ``h5gym generate``, the environments and the scripts.
The generator and the motion loader (Pinocchio, SciPy) are imported when :func:`generate` first
runs, so importing this module, as a command line's parser does, stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from h5gym.errors import NotConvergedError, SettingError
from h5gym.motion.messages import describe_error, field_name
from h5gym.motion.spec import GeneratorSettings

if TYPE_CHECKING:
    from h5gym.dynamics.wbt import WholeBodyTrajectory
    from h5gym.equilibrium.generator import EquilibrationResult
    from h5gym.motion.loader import LoadedMotion
    from h5gym.trajfile import TrajectoryFile


@dataclass(frozen=True)
class Generated:
    """A generated motion: the loaded file, the input WBT, the equilibration and the file content."""

    motion: LoadedMotion
    input: WholeBodyTrajectory
    result: EquilibrationResult
    trajectory: TrajectoryFile
    threads: int = 1


def generator_settings(base: GeneratorSettings, update: dict[str, Any]) -> GeneratorSettings:
    """``base`` with the settings of ``update`` that are not None, validated like the file's.

    Raises:
        SettingError: an updated setting is out of range or of the wrong type; names the first
            (``gain: must be < 1, got 1.5``).
    """
    given = {k: v for k, v in update.items() if v is not None}
    try:
        return GeneratorSettings.model_validate({**base.model_dump(), **given})
    except ValidationError as exc:
        problem = describe_error(GeneratorSettings, exc.errors()[0], given)
        raise SettingError(field_name(problem.path), problem.message) from None


def generate(
    path: str | Path,
    overrides: dict[str, Any] | None = None,
    *,
    gain: float | str | None = None,
    tol_mm: float | None = None,
    max_iter: int | None = None,
    method: str | None = None,
    progress: bool | None = None,
    threads: int = 1,
) -> Generated:
    """Load, build and equilibrate a motion file; settings given here override the file's.

    ``gain`` is a number 0 < K < 1 or ``"auto"``; ``threads`` run the batched inverse dynamics
    (the result does not depend on it, so it is no setting of the file).

    Raises:
        SettingError: a setting given here is out of range (names it: ``gain``, ``tol_mm``...).
        MotionSpecError: the file is malformed (file, line, field).
        InfeasibleMotionFileError: the motion cannot be realised (file, parameters, limb, time).
        NotConvergedError: the equilibration diverges (the file, the error history).
    """
    from h5gym.equilibrium.generator import equilibrate, equilibrate_preview_control
    from h5gym.motion.loader import load_motion
    from h5gym.motion.registry import build_motion
    from h5gym.trajfile import from_wbt

    motion = load_motion(path, overrides)
    settings = generator_settings(
        motion.generator, {"gain": gain, "tol_mm": tol_mm, "max_iter": max_iter, "method": method}
    )
    try:
        wbt = build_motion(motion, settings.dt)
        with motion.locating_infeasibility():  # a limb that cannot follow the corrected torso
            if settings.method in ("preview_control", "preview_control2"):
                stages = 2 if settings.method == "preview_control2" else 1
                result = equilibrate_preview_control(wbt, stages=stages, threads=threads)
            else:
                result = equilibrate(
                    wbt,
                    gain=settings.gain,
                    tol_mm=settings.tol_mm,
                    max_iter=settings.max_iter,
                    progress=progress,
                    threads=threads,
                )
    except NotConvergedError as exc:  # name the file, as every other error of the motion does
        raise NotConvergedError(f"{motion.path}: {exc.reason}", exc.error_history_mm) from exc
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
        "gain_mode": result.gain_mode,
        "gains": [list(g) for g in result.gains],
        "fallback_reason": result.fallback_reason,
    }
    return Generated(motion, wbt, result, from_wbt(result.wbt, result.q, result.zmp, meta), threads)
