"""Named errors of h5gym, each carrying where (file, field, time, limb) and why.

The command-line interface turns any of them into one line and a non-zero exit code.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence


def unknown_name_hint(name: str, known: Sequence[str]) -> str:
    """The tail of an "unknown name" message: ``; did you mean X?`` for a close known name, else
    `` (known: a, b, ...)``."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f"; did you mean {close[0]}?" if close else f" (known: {', '.join(known)})"


class H5GymError(Exception):
    """Base of every error h5gym raises on purpose (user input, infeasible motion, divergence)."""


class RobotDescriptionError(H5GymError):
    """A robot file or URDF does not describe a robot the core can handle."""


class MotionSpecError(H5GymError):
    """A motion file is malformed: names the file, the line and the field, and what was expected."""

    def __init__(
        self, message: str, *, file: str | None = None, line: int | None = None, field: str | None = None
    ) -> None:
        self.file = file
        self.line = line
        self.field = field
        self.reason = message
        where = ""
        if file is not None:
            where = file if line is None else f"{file}:{line}"
            where += ": "
        if field:
            where += f"{field}: "
        super().__init__(where + message)


class InfeasibleMotionError(H5GymError):
    """A motion cannot be realised: IK out of reach, joint limits, ZMP outside the support polygon.

    Attributes:
        time_s: time of the first offending sample, s (None when not tied to a sample).
        limb: name of the offending limb, or None.
        reason: what is wrong, in words.
    """

    def __init__(self, reason: str, *, time_s: float | None = None, limb: str | None = None) -> None:
        self.time_s = time_s
        self.limb = limb
        self.reason = reason
        where = []
        if limb is not None:
            where.append(f"limb {limb}")
        if time_s is not None:
            where.append(f"t = {time_s:.3f} s")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + reason)


class NotConvergedError(H5GymError):
    """The equilibration iteration diverged (error growing, NaN) or could not reach its goal.

    Attributes:
        error_history_mm: mean ZMP error E_j per iteration, mm (E_0 is the input motion's).
    """

    def __init__(self, reason: str, error_history_mm: Sequence[float]) -> None:
        self.error_history_mm = list(error_history_mm)
        self.reason = reason
        hist = ", ".join(f"{e:.2f}" for e in self.error_history_mm)
        super().__init__(f"{reason} (mean ZMP error per iteration, mm: [{hist}])")


class EnvConfigError(H5GymError):
    """An environment keyword argument or reset option is unknown or out of range.

    Attributes:
        field: the offending keyword (or option) name, or None.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        self.field = field
        super().__init__(message)


class SettingError(H5GymError, ValueError):
    """A setting (a command-line flag, a function argument) is out of range or of the wrong type.

    Also a :class:`ValueError`, which the generator's range checks raised before.

    Attributes:
        setting: the setting's name as the caller spells it (``gain``, ``--tol-mm``).
        reason: what was expected and what was given, e.g. ``must be < 1, got 1.5``.
    """

    def __init__(self, setting: str, reason: str) -> None:
        self.setting = setting
        self.reason = reason
        super().__init__(f"{setting}: {reason}")


class OutputPathError(H5GymError):
    """An output file cannot be written where it was asked for.

    Attributes:
        path: the output path as given.
        reason: why, e.g. ``must end in .npz`` or ``its folder some_file is a file``.
        flag: the command-line flag or argument that named the path (``-o/--output``), or None.
    """

    def __init__(self, path: str, reason: str, *, flag: str | None = None) -> None:
        self.path = path
        self.reason = reason
        self.flag = flag
        super().__init__(f"{flag + ' ' if flag else ''}{path}: {reason}")


class InfeasibleMotionFileError(InfeasibleMotionError):
    """An :class:`InfeasibleMotionError` located in the motion file that asked for the motion.

    Says which file and plugin, which parameters differ from the plugin's defaults, and which
    parameters set the offending pose (those to change), besides the limb and time.

    Attributes:
        file: the motion file.
        plugin: the plugin that built the motion.
        changed: the parameters that differ from the plugin's defaults, with their values as the
            motion file spells them (``{"depth": "0.28"}``).
        pose_params: the names of the parameters that set the limbs' poses.
    """

    def __init__(
        self,
        cause: InfeasibleMotionError,
        *,
        file: str,
        plugin: str,
        changed: dict[str, str],
        pose_params: Sequence[str],
    ) -> None:
        super().__init__(cause.reason, time_s=cause.time_s, limb=cause.limb)
        self.file = file
        self.plugin = plugin
        self.changed = dict(changed)
        self.pose_params = tuple(pose_params)
        what = " ".join([plugin, *(f"{k}={v}" for k, v in self.changed.items())])
        pose = ", ".join(self.pose_params)
        self.args = (f"{file}: {what}: {super().__str__()} (parameters that set this pose: {pose})",)
