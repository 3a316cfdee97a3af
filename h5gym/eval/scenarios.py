"""The perturbation scenarios of the benchmark: environment kwargs of H5MotionEnv, named."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

#: Push impulses of the full set, N·s (a 33 kg robot: 10 N·s is a 0.3 m/s change of velocity).
PUSH_LEVELS_NS = (5.0, 10.0, 15.0, 20.0, 30.0)
#: Sensor noise of the noise scenario (standard deviations; see H5MotionEnv's ``sensor_noise``).
SENSOR_NOISE = {"zmp_m": 0.005, "imu_rad": 0.005, "gyro_rad_s": 0.02}


@dataclass(frozen=True)
class Scenario:
    """A perturbation: environment kwargs, and whether an episode depends on its seed.

    Attributes:
        name: the row label.
        kwargs: keyword arguments of :class:`~h5gym.envs.h5_motion.H5MotionEnv`.
        seeded: whether episodes differ by seed (False: one episode is enough).
        push_impulse_Ns: impulse of the scenario's push, N·s (0: none).
        push_direction: ``"lateral"`` or ``"sagittal"``, or None without a push.
    """

    name: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    seeded: bool = True
    push_impulse_Ns: float = 0.0
    push_direction: str | None = None


NOMINAL = Scenario("nominal", seeded=False)


def push_scenario(direction: str, impulse_Ns: float) -> Scenario:
    """One push on the torso of ``impulse_Ns`` N·s along ``direction`` (time and sign from the seed)."""
    return Scenario(
        f"push_{direction}_{impulse_Ns:g}Ns",
        {"push_impulse_Ns": impulse_Ns, "push_direction": direction},
        push_impulse_Ns=impulse_Ns,
        push_direction=direction,
    )


def scenarios(push_levels: Iterable[float], floor_error_mm: float, mass_error: float) -> list[Scenario]:
    """The full set, nominal first: lateral and sagittal pushes of ``push_levels`` (N·s), an early
    touchdown on a box ``floor_error_mm`` high, link masses × U(1 ± ``mass_error``), sensor noise."""
    levels = list(push_levels)
    return [
        NOMINAL,
        *(push_scenario(direction, j) for direction in ("lateral", "sagittal") for j in levels),
        Scenario(f"floor_{floor_error_mm:g}mm", {"floor_height_error_m": floor_error_mm / 1000.0}),
        Scenario(f"mass_{100 * mass_error:g}pct", {"link_mass_error": mass_error}),
        Scenario("sensor_noise", {"sensor_noise": SENSOR_NOISE}),
    ]
