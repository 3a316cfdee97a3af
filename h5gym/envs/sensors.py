"""Sensor noise of the H5 environments: what the robot's sensors report instead of the truth.

Gaussian, independent per step, drawn from the episode's seeded generator in a fixed order
(ZMP, sole forces, IMU orientation, gyro), so that an episode is a function of its seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from h5gym.dynamics.scalar import quaternion_product
from h5gym.errors import EnvConfigError

#: The keys of a ``sensor_noise`` mapping.
NOISE_KEYS = ("zmp_m", "imu_rad", "gyro_rad_s", "force_N")


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the sensor noise (0: exact).

    Attributes:
        zmp_m: measured ZMP, per horizontal axis, m.
        imu_rad: torso orientation, a world-frame rotation vector per axis, rad.
        gyro_rad_s: torso angular velocity, per axis, rad/s.
        force_N: normal force of each contact patch, N (the result clipped at 0).
    """

    zmp_m: float = 0.0
    imu_rad: float = 0.0
    gyro_rad_s: float = 0.0
    force_N: float = 0.0

    @classmethod
    def parse(cls, value: float | Mapping[str, float]) -> SensorNoise:
        """From a float σ (ZMP σ m, orientation σ rad, angular velocity σ rad/s) or a mapping.

        Raises:
            EnvConfigError: an unknown key or a negative or non-finite deviation.
        """
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - set(NOISE_KEYS))
            if unknown:
                raise EnvConfigError(
                    f"sensor_noise: unknown key {', '.join(unknown)} (keys: {', '.join(NOISE_KEYS)})",
                    field="sensor_noise",
                )
            noise = cls(**{k: float(value.get(k, 0.0)) for k in NOISE_KEYS})
        else:
            s = float(value)
            noise = cls(zmp_m=s, imu_rad=s, gyro_rad_s=s)
        if not all(v >= 0 and math.isfinite(v) for v in noise.as_dict().values()):
            raise EnvConfigError(
                "sensor_noise: standard deviations must be finite and >= 0", field="sensor_noise"
            )
        return noise

    def as_dict(self) -> dict[str, float]:
        """The deviations by key."""
        return {k: getattr(self, k) for k in NOISE_KEYS}

    def measure(
        self, rng: np.random.Generator, zmp: np.ndarray, force: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What the sensors report: the ZMP (3,), patch forces (k,), and q, v with the IMU's noise.

        The inputs are the truth and are not modified; outputs without noise are the inputs
        themselves (the ZMP and forces are always copies).
        """
        zmp = zmp.copy()
        if self.zmp_m > 0:
            zmp[:2] += rng.normal(0.0, self.zmp_m, 2)
        force = force.copy()
        if self.force_N > 0:
            force = np.maximum(force + rng.normal(0.0, self.force_N, force.shape), 0.0)
        if self.imu_rad > 0:
            q = q.copy()
            q[3:7] = small_rotation(q[3:7], rng.normal(0.0, self.imu_rad, 3))
        if self.gyro_rad_s > 0:
            v = v.copy()
            v[3:6] += rng.normal(0.0, self.gyro_rad_s, 3)
        return zmp, force, q, v


def small_rotation(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) ``quat`` rotated by the world-frame rotation vector ``rotvec``, rad."""
    angle = float(np.linalg.norm(rotvec))
    if angle == 0.0:
        return quat
    axis = rotvec / angle
    dq = np.append(axis * math.sin(0.5 * angle), math.cos(0.5 * angle))
    return np.array(quaternion_product(dq, quat))
