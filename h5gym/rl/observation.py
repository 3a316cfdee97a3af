"""The observation of a residual policy: the environment's, plus what its base controller acts on
(:class:`CompensatorObservation`) and the balance state at a push (:class:`BalanceObservation`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from h5gym.dynamics.scalar import floor_margin
from h5gym.dynamics.stabilizer import capture_point, patch_hull
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.h5_motion import FOOT_LIMBS, H5MotionEnv
from h5gym.errors import H5GymError
from h5gym.rl.multi import MOTIONS, active_env

#: Names of the entries appended to the observation, in order (world frame).
EXTRA_OBSERVATION: tuple[str, ...] = (
    "cog_error_x_m",
    "cog_error_y_m",
    "cog_velocity_error_x_m_s",
    "cog_velocity_error_y_m_s",
    "compensation_x_m",
    "compensation_y_m",
    "zmp_command_error_x_m",
    "zmp_command_error_y_m",
)


class AppendedObservation(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Appends ``extra(info)`` (:attr:`names`, in order) to the environment's observation."""

    #: Names of the appended entries.
    names: tuple[str, ...] = ()

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray]) -> None:
        super().__init__(env)
        base = env.observation_space
        assert isinstance(base, spaces.Box)
        n = base.shape[0] + len(self.names)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)

    def extra(self, info: dict[str, Any]) -> np.ndarray:
        """The appended entries from a step's or a reset's ``info``."""
        raise NotImplementedError

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment; the observation gains :attr:`names`."""
        obs, info = self.env.reset(seed=seed, options=options)
        return np.concatenate([obs, self.extra(info)]).astype(np.float32), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the environment; the observation gains :attr:`names`."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return np.concatenate([obs, self.extra(info)]).astype(np.float32), reward, terminated, truncated, info


class CompensatorObservation(AppendedObservation):
    """Appends the state of :class:`~h5gym.wrappers.TorsoCompliance` to the observation.

    The environment's observation holds no COG and no compensator state, which a residual on top of
    the compensator needs to know what it corrects. Appended, world x and y each
    (:data:`EXTRA_OBSERVATION`):

    - the COG error c − c* from the plan, m, and its rate ċ − ċ*, m/s, as the sensors give them
      (``info["cog"]``, ``info["cog_velocity"]`` and the plan's ``*_desired``);
    - the compensator's torso offset for the next step, m (``info["compensation_next_m"]``);
    - its ZMP error, commanded minus filtered measured ZMP, m (``info["zmp_command"]`` −
      ``info["zmp_filtered"]``).

    Without a compensator in the stack (``compensator=False``) the last four entries are 0.
    """

    names = EXTRA_OBSERVATION

    def extra(self, info: dict[str, Any]) -> np.ndarray:
        """The appended entries (8,) from a step's or a reset's ``info``."""
        zero = np.zeros(2)
        cog = np.asarray(info["cog"][:2]) - np.asarray(info["cog_desired"][:2])
        cog_rate = np.asarray(info["cog_velocity"][:2]) - np.asarray(info["cog_velocity_desired"][:2])
        offset = np.asarray(info.get("compensation_next_m", zero))
        zmp = np.asarray(info.get("zmp_command", zero)) - np.asarray(info.get("zmp_filtered", zero))
        return np.concatenate([cog, cog_rate, offset, zmp])


#: Names of the entries :class:`BalanceObservation` appends, in order (world frame, m and s), then
#: the one-hot of the motion (``motion_<name>``, :data:`h5gym.rl.multi.MOTIONS`).
BALANCE_OBSERVATION: tuple[str, ...] = (
    "dcm_minus_support_centre_x_m",
    "dcm_minus_support_centre_y_m",
    "dcm_support_margin_m",
    "dcm_error_x_m",
    "dcm_error_y_m",
    "left_sole_loaded",
    "right_sole_loaded",
    "left_sole_phase",
    "right_sole_phase",
    "time_to_touchdown_s",
    *(f"motion_{name}" for name in MOTIONS),
)
#: The time to the next touchdown is capped here (and is this when no touchdown is left), s.
TOUCHDOWN_HORIZON_S = 1.0
#: The DCM margin is clipped to ± this, m (a DCM metres away says no more than one 0.2 m away).
MARGIN_CLIP_M = 0.2


@dataclass(frozen=True)
class ContactSchedule:
    """The planned schedule of the soles of a motion, per sample (the observation's contact phase).

    Attributes:
        loaded: whether each sole is loaded, (T, 2) bool (left, right: ``FOOT_LIMBS`` order).
        phase: progress through each sole's current loaded or unloaded interval, 0 to 1, (T, 2).
        to_touchdown_s: time to the next touchdown of either sole, s, capped at
            :data:`TOUCHDOWN_HORIZON_S`, (T,).
    """

    loaded: np.ndarray
    phase: np.ndarray
    to_touchdown_s: np.ndarray

    @classmethod
    def of(cls, contact_active: np.ndarray, limbs: Sequence[str], dt_s: float) -> ContactSchedule:
        """The schedule of the plan's contact flags (T, k) for the contacts of ``limbs`` (k,), Δt s.

        Raises:
            H5GymError: the robot lacks a sole on one of ``FOOT_LIMBS``.
        """
        columns = []
        for limb in FOOT_LIMBS:
            if limb not in limbs:
                raise H5GymError(f"BalanceObservation: the robot has no contact on {limb}")
            columns.append(list(limbs).index(limb))
        loaded = np.asarray(contact_active, dtype=bool)[:, columns]
        n = len(loaded)
        phase = np.zeros((n, 2))
        to_touchdown = np.full(n, TOUCHDOWN_HORIZON_S)
        for j in range(2):
            edges = np.flatnonzero(np.diff(loaded[:, j].astype(int))) + 1
            bounds = np.r_[0, edges, n]
            for a, b in itertools.pairwise(bounds):
                phase[a:b, j] = np.arange(b - a) / max(b - a, 1)
            for e in edges[loaded[edges, j]]:  # the touchdowns: unloaded -> loaded
                before = np.arange(n) < e
                to_touchdown[before] = np.minimum(to_touchdown[before], (e - np.arange(n)[before]) * dt_s)
        return cls(loaded, phase, to_touchdown)


class BalanceObservation(AppendedObservation):
    """Appends the balance state a residual needs to act on a push (:data:`BALANCE_OBSERVATION`).

    - The measured DCM (capture point) ξ = c + ċ/ω, ω = √(g / z_c), from the sensed COG and its
      velocity (``info["cog"]``, ``info["cog_velocity"]``, ``info["cog_height_m"]``), relative to
      the support polygon of the soles and palms the plan loads now (the convex hull of the planned
      patches, :func:`~h5gym.dynamics.stabilizer.patch_hull`): ξ minus the polygon's vertex mean,
      m, and ξ's signed distance inside it, m (negative outside, clipped to ±
      :data:`MARGIN_CLIP_M`); and the DCM error ξ − ξ* from the plan's, m.
    - The contact phase: which soles the plan loads, and how far through its current loaded or
      swing interval each sole is (0 to 1); the time to the next planned touchdown, s.
    - The motion's identity, a one-hot over :data:`h5gym.rl.multi.MOTIONS` (all 0 for another
      motion). Its phase t / T is the environment's last entry already.
    """

    names = BALANCE_OBSERVATION

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray]) -> None:
        super().__init__(env)
        self._schedules: dict[int, tuple[ContactSchedule, np.ndarray]] = {}

    def _schedule(self) -> tuple[H5MotionEnv, ContactSchedule, np.ndarray]:
        """The playing environment, its sole schedule and its motion one-hot (computed once per plan)."""
        env = active_env(self.env)
        key = id(env.plan)
        if key not in self._schedules:
            plan = env.plan
            onehot = np.array([float(plan.name == m) for m in MOTIONS])
            schedule = ContactSchedule.of(plan.contact_active, env.contact_limbs, plan.traj.dt)
            self._schedules[key] = (schedule, onehot)
        return (env, *self._schedules[key])

    def extra(self, info: dict[str, Any]) -> np.ndarray:
        """The appended entries from a step's or a reset's ``info``."""
        env, schedule, onehot = self._schedule()
        omega = math.sqrt(GRAVITY / max(float(info["cog_height_m"]), 1e-3))
        dcm = np.array(capture_point(info["cog"][:2].tolist(), info["cog_velocity"][:2].tolist(), omega))
        dcm_d = capture_point(
            info["cog_desired"][:2].tolist(), info["cog_velocity_desired"][:2].tolist(), omega
        )
        active = np.flatnonzero(info["contact_active_desired"])
        hull = patch_hull(
            info["contact_position_desired"][active],
            info["contact_rotation_desired"][active],
            env.contact_size_m[active],
        )
        if hull:
            centre = np.mean(hull, axis=0)
            margin = float(np.clip(floor_margin(dcm, hull), -MARGIN_CLIP_M, MARGIN_CLIP_M))
        else:
            centre, margin = dcm, -MARGIN_CLIP_M
        i = min(max(round(float(info["time_s"]) / env.plan.traj.dt), 0), len(schedule.phase) - 1)
        return np.concatenate(
            [
                dcm - centre,
                [margin],
                dcm - np.array(dcm_d),
                schedule.loaded[i].astype(float),
                schedule.phase[i],
                [schedule.to_touchdown_s[i]],
                onehot,
            ]
        )
