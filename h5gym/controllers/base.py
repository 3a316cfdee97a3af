"""The controller interface: what a balance controller reads each control step and what it commands.

A controller runs beside an H5 environment (:class:`~h5gym.wrappers.ControlledEnv`): it is reset
from the ``info`` of ``env.reset()``, then after every step it reads that step's ``info`` and
returns the :class:`Command` applied during the next step. It sees only what ``info`` holds (the
robot's sensors and the plan), never the simulator, so the same controller runs on any backend and
in the benchmark, ``h5gym play`` and RL alike.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Protocol, Self, runtime_checkable

import numpy as np

from h5gym.envs.commands import FootAdjustment
from h5gym.errors import H5GymError, unknown_name_hint


@dataclass(frozen=True)
class Command:
    """What a controller commands for the next control step.

    Attributes:
        torso_offset_m: horizontal offset of the torso from its planned path, world x, y, m, (2,);
            the contact limbs follow by inverse kinematics.
        entries: quantities the controller reports, added to the step's ``info`` under their names.
        feet: end-effector adjustments by contact name (height, sole tilts;
            :class:`~h5gym.envs.commands.FootAdjustment`); empty: the planned poses.
        torso_tilt_rad: rotation of the torso about its origin from its planned orientation,
            (pitch about the world y axis, roll about the world x axis), rad, (2,) (positive pitch
            leans the torso towards +x, positive roll towards −y; the rotation is
            R_y(pitch) R_x(roll)); the contact limbs follow by inverse kinematics, the other
            limbs (arms, head) ride on the torso. Default zeros: the planned orientation.
        torso_tilt_pivot: the point the tilt turns the upper body about
            (:data:`~h5gym.envs.actuation.TILT_PIVOTS`): ``"torso"`` (its origin, default) or
            ``"hips"`` (the legs' hip joints' midpoint, which then stays where the plan has it).
    """

    torso_offset_m: np.ndarray
    entries: dict[str, Any] = field(default_factory=dict)
    feet: Mapping[str, FootAdjustment] = field(default_factory=dict)
    torso_tilt_rad: np.ndarray = field(default_factory=lambda: np.zeros(2))
    torso_tilt_pivot: str = "torso"


@runtime_checkable
class Controller(Protocol):
    """A balance controller: reset from the first ``info``, then one :class:`Command` per step."""

    #: The name the controller is chosen by (``gymnasium.make(..., controller=name)``).
    name: str

    def reset(self, info: MutableMapping[str, Any], control_dt_s: float) -> Command:
        """Start an episode from ``env.reset()``'s ``info``; the command of the first step.

        Args:
            info: the reset's info (the controller may add its entries).
            control_dt_s: the control period Δt, s.
        """
        ...

    def command(self, info: MutableMapping[str, Any]) -> Command:
        """The command of the next step from the ``info`` of the step just taken."""
        ...

    def gains(self) -> dict[str, float]:
        """The controller's parameters by name (recorded with results and policies)."""
        ...


class Gains:
    """Base of a controller's gains: a frozen dataclass of floats, every one finite and >= 0.

    Subclasses are ``@dataclass(frozen=True)`` and set ``controller`` (the controller's name,
    used in the messages).
    """

    controller: ClassVar[str] = "controller"

    def __post_init__(self) -> None:
        values = asdict(self)  # type: ignore[call-overload]
        if not all(isinstance(v, int | float) and math.isfinite(v) and v >= 0 for v in values.values()):
            raise H5GymError(
                f"{self.controller}: gains, time constants and bounds must be finite and non-negative, "
                f"got {values}"
            )

    @classmethod
    def from_mapping(cls, gains: Mapping[str, Any]) -> Self:
        """Gains by name, with a "did you mean" error for an unknown one."""
        known = list(cls.__dataclass_fields__)  # type: ignore[attr-defined]
        for key in gains:
            if key not in known:
                raise H5GymError(f"{cls.controller}: unknown gain {key!r}{unknown_name_hint(key, known)}")
        return cls(**{k: float(v) for k, v in gains.items()})


#: Controller factories by name: ``name -> (**gains) -> Controller``.
_REGISTRY: dict[str, Callable[..., Controller]] = {}


def register_controller(name: str, factory: Callable[..., Controller]) -> None:
    """Make ``factory`` (keyword gains -> controller) available as ``controller=name``."""
    _REGISTRY[name] = factory


def controller_names() -> tuple[str, ...]:
    """The names of the registered controllers."""
    return tuple(_REGISTRY)


def make_controller(name: str, **gains: Any) -> Controller:
    """The controller registered as ``name`` with ``gains``.

    Raises:
        H5GymError: no controller of that name, or gains it does not take.
    """
    if name not in _REGISTRY:
        close = difflib.get_close_matches(name, list(_REGISTRY), n=1)
        hint = f"; did you mean {close[0]}?" if close else ""
        raise H5GymError(
            f"unknown controller {name!r}{hint} (known: {', '.join(_REGISTRY)}, or None for bare playback)"
        )
    return _REGISTRY[name](**gains)
