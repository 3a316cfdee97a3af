"""Gymnasium wrappers of the H5 environments: the paper's online torso-position compliance.

:class:`TorsoCompliance` is the online ZMP compensation of Kagami et al., section 4.4 (Nagasaka et
al. 1999): the measured ZMP is made to track the desired one by moving the torso horizontally.
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.errors import H5GymError

#: Default gains of :class:`TorsoCompliance` (see its docstring for the meaning and units).
DEFAULT_GAINS: dict[str, float] = {
    "k_zmp": 0.7,
    "k_p": 1.0,
    "k_d": 0.0,
    "zmp_filter_s": 0.01,
    "leak_rad_s": 4.0,
    "leak_damping": 1.0,
    "max_offset_m": 0.05,
}


class TorsoCompliance(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Online torso-position compliance: the torso moves so that the measured ZMP tracks the plan's.

    Two parts, per control step Δt (section 4.4 of the paper), for each horizontal axis:

    1. **Inverted pendulum about the desired ZMP**: the ZMP to command is
       ``p_cmd = p* + k_p (c − c*) + k_d (ċ − ċ*)``, where c, ċ are the COG and its velocity as the
       robot's sensors give them (the model's COG on the IMU's base pose and the joint encoders:
       ``info["cog"]``, ``info["cog_velocity"]``) and c*, ċ* the plan's (Pinocchio). For a linear
       inverted pendulum on this ZMP, e = c − c* obeys ë = ω₀² ((1 − k_p) e − k_d ė), ω₀² = g / z_c.
    2. **ZMP tracking**: one step of eq. 14. With e = p_cmd − p̄ (p̄: the measured ZMP low-passed
       with time constant ``zmp_filter_s``; the contact forces at 1 kHz are noisy), the COG
       correction that moves the ZMP by e within one step solves a r₋₁ + b r₀ + c r₁ = e with
       r₋₁ = r₀ = 0 and c = −z_c / (g Δt²): r₁ = −(g Δt² / z_c) e, a COG acceleration −(g / z_c) e.
       Scaled by the gain ``k_zmp`` (the paper's K) and by k_cog = Δtorso/Δcog of the plan
       (``info["k_cog"]``), it drives the torso offset δ, which leaks back to zero:

       ``δ̈ = −k_zmp k_cog (g / z_c) e − 2 ζ ω δ̇ − ω² δ``

       integrated by semi-implicit Euler at the control rate (δ̇ += Δt δ̈, δ += Δt δ̇), δ clipped to
       ±``max_offset_m`` per axis. δ is written to the environment's ``compensation_m`` before each
       step, so it adds to the agent's torso offset; the legs follow by inverse kinematics.

    What it does: the ZMP responds at once to the torso's acceleration (the cart-table relation of
    eq. 14, p = c − (z_c / g) c̈), so the tracking term unloads a sole edge the ZMP has run onto
    (a push, an early touchdown) before the foot tips; the leak (ω, ζ) and the pendulum term keep
    the offset bounded. The ZMP's response to the COG *position* has the opposite sign (a zero of
    1 − s²/ω₀² at s = +ω₀), so the compensator does not remove a steady ZMP offset (a sustained
    push, a mass error): with k_p = 1 the COG deviation is not fed back, and the leak returns the
    torso to the plan within ~1 s. Larger k_p or k_d (1.2, 0.05 s) stiffen the COG towards the plan,
    which with the ZMP on a sole edge drives the torso back into the fall.

    Defaults, tuned on a four-step walk with early touchdowns (8-12 mm box), lateral and
    any-direction pushes (6-8 N·s in 0.1 s) and ±10 % link masses, 48 episodes on 12 seeds: falls
    14 without the compensator, 0 with it. On 24 of them, k_zmp = 0.5-1.0 with ω = 2-4 rad/s also
    gave 0 falls; k_zmp = 0.2-0.3 with ω = 1-2 rad/s, or k_p = 1.2 with k_d = 0.05 s, gave 1-3.

    With ``k_zmp = 0`` the offset stays exactly zero: the wrapper is bare playback.

    Args:
        env: an :class:`~h5gym.envs.h5_motion.H5MotionEnv`, possibly wrapped.
        k_zmp: ZMP-tracking gain K, dimensionless (default 0.7): the share of the ZMP error the
            torso acceleration corrects per step by the eq. 14 relation.
        k_p: COG position gain of the inverted-pendulum term, m of ZMP per m of COG (default 1).
        k_d: COG velocity gain of the inverted-pendulum term, s (default 0).
        zmp_filter_s: time constant of the first-order low-pass on the measured ZMP, s (default 0.01).
        leak_rad_s: natural frequency ω of the leak that returns the offset to zero, rad/s (default 4).
        leak_damping: damping ratio ζ of that leak (default 1: critically damped).
        max_offset_m: bound on the offset per horizontal axis, m (default 0.05).

    ``info`` gains ``zmp_filtered`` (p̄, m, (2,)), ``zmp_command`` (p_cmd, m, (2,)) and
    ``compensation_next_m`` (the offset of the next step, m, (2,)); ``info["compensation_m"]`` is
    the offset applied during the step.
    """

    def __init__(
        self,
        env: gym.Env[np.ndarray, np.ndarray],
        *,
        k_zmp: float = DEFAULT_GAINS["k_zmp"],
        k_p: float = DEFAULT_GAINS["k_p"],
        k_d: float = DEFAULT_GAINS["k_d"],
        zmp_filter_s: float = DEFAULT_GAINS["zmp_filter_s"],
        leak_rad_s: float = DEFAULT_GAINS["leak_rad_s"],
        leak_damping: float = DEFAULT_GAINS["leak_damping"],
        max_offset_m: float = DEFAULT_GAINS["max_offset_m"],
    ) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, H5MotionEnv):
            raise H5GymError(f"TorsoCompliance wraps an H5MotionEnv, got {type(env.unwrapped).__name__}")
        if min(k_zmp, k_p, k_d, zmp_filter_s, leak_rad_s, leak_damping, max_offset_m) < 0:
            raise H5GymError("TorsoCompliance: gains, time constants and bounds must be non-negative")
        self.k_zmp = float(k_zmp)
        self.k_p = float(k_p)
        self.k_d = float(k_d)
        self.zmp_filter_s = float(zmp_filter_s)
        self.leak_rad_s = float(leak_rad_s)
        self.leak_damping = float(leak_damping)
        self.max_offset_m = float(max_offset_m)
        self._base: H5MotionEnv = env.unwrapped
        self.dt = 1.0 / self._base.control_hz
        #: Offset δ (m), its rate (m/s) and the filtered ZMP p̄ (world, m), per horizontal axis.
        self._offset: list[float] = [0.0, 0.0]
        self._rate: list[float] = [0.0, 0.0]
        self._zmp: list[float] = [0.0, 0.0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment and the compensator's state (offset, its rate, the ZMP filter)."""
        self._base.compensation_m = np.zeros(2)
        obs, info = self.env.reset(seed=seed, options=options)
        self._offset = [0.0, 0.0]
        self._rate = [0.0, 0.0]
        measured = info["zmp_measured"][:2].tolist()
        self._zmp = measured if all(map(math.isfinite, measured)) else info["zmp_desired"][:2].tolist()
        self._base.compensation_m = self._update(info)
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step with the current offset, then compute the next one from the step's measurements."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._base.compensation_m = self._update(info)
        return obs, reward, terminated, truncated, info

    def _update(self, info: dict[str, Any]) -> np.ndarray:
        """The offset for the next step from a step's ``info`` (also adds the wrapper's entries).

        Per axis in floats: on two numbers, numpy's per-call overhead costs more than the law.
        """
        dt, w, zeta, bound = self.dt, self.leak_rad_s, self.leak_damping, self.max_offset_m
        measured = info["zmp_measured"][:2].tolist()
        if all(math.isfinite(m) for m in measured):
            alpha = dt / (self.zmp_filter_s + dt)
            self._zmp = [z + alpha * (m - z) for z, m in zip(self._zmp, measured, strict=True)]
        omega0_sq = GRAVITY / max(float(info["cog_height_m"]), 1e-3)
        command, offset, rate = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
        rows = zip(
            info["zmp_desired"][:2].tolist(),
            info["cog"][:2].tolist(),
            info["cog_desired"][:2].tolist(),
            info["cog_velocity"][:2].tolist(),
            info["cog_velocity_desired"][:2].tolist(),
            np.asarray(info["k_cog"]).tolist(),
            strict=True,
        )
        for axis, (zmp_d, cog, cog_d, cog_v, cog_v_d, k_cog) in enumerate(rows):
            command[axis] = zmp_d + self.k_p * (cog - cog_d) + self.k_d * (cog_v - cog_v_d)
            error = command[axis] - self._zmp[axis]
            acc = (
                -self.k_zmp * k_cog * omega0_sq * error
                - 2.0 * zeta * w * self._rate[axis]
                - w * w * self._offset[axis]
            )
            r = self._rate[axis] + dt * acc
            x = self._offset[axis] + dt * r
            offset[axis] = min(max(x, -bound), bound)
            rate[axis] = 0.0 if offset[axis] != x else r
        self._rate, self._offset = rate, offset
        info["zmp_filtered"] = np.array(self._zmp)
        info["zmp_command"] = np.array(command)
        info["compensation_next_m"] = np.array(offset)
        return np.array(offset)
