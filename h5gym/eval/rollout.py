"""One episode of an H5 environment played to its end, and the figures of that episode.

:func:`rollout` plays an already built environment (a registered id, ``make_env``, or one wrapped
for a residual policy) with a zero action or a policy's, and returns an :class:`EpisodeRecord`.
The record holds the per-step quantities of ``info`` and the one definition of the episode's
figures that ``h5gym play`` and ``scripts/benchmark.py`` report.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm.auto import tqdm

#: An action source: raw observation -> action (e.g. :class:`h5gym.rl.ResidualPolicy`).
Policy = Callable[[np.ndarray], np.ndarray]
#: Planned horizontal torso travel, m, below which the distance walked is the displacement's norm
#: (a motion in place has no direction to project on).
MIN_PLANNED_TRAVEL_M = 0.01


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode, one row per control step (world frame, m, s).

    Attributes:
        name: motion name.
        t: motion time of each row, s, (N,).
        zmp: measured ZMP, m, (N, 3) (NaN when airborne).
        zmp_desired: desired ZMP, m, (N, 3).
        torso: torso position, m, (N, 3).
        torso_desired: planned torso position, m, (N, 3).
        margin: ZMP margin inside the support polygon, m, (N,) (−inf when airborne).
        torso_start: torso position at the start of the motion (after the settling), m, (3,).
        fell: whether the robot fell (the episode was terminated, not truncated).
        planned_displacement: planned horizontal torso displacement from the first to the last
            sample of the motion, world x, y, m, (2,).
    """

    name: str
    t: np.ndarray
    zmp: np.ndarray
    zmp_desired: np.ndarray
    torso: np.ndarray
    torso_desired: np.ndarray
    margin: np.ndarray
    torso_start: np.ndarray
    fell: bool
    planned_displacement: np.ndarray

    @property
    def planned_distance_m(self) -> float:
        """Planned horizontal travel of the torso, m."""
        return float(np.linalg.norm(self.planned_displacement))

    @property
    def zmp_error(self) -> np.ndarray:
        """Horizontal distance of the measured from the desired ZMP, m, (N,) (NaN when airborne)."""
        return np.asarray(np.linalg.norm(self.zmp[:, :2] - self.zmp_desired[:, :2], axis=1))

    @property
    def time_s(self) -> float:
        """Motion time of the last step, s (the fall time when the robot fell)."""
        return float(self.t[-1])

    @property
    def zmp_rms_mm(self) -> float:
        """RMS of :attr:`zmp_error` over the steps whose measured ZMP is finite, mm (NaN if none)."""
        finite = np.isfinite(self.zmp[:, :2]).all(axis=1)
        if not finite.any():
            return math.nan
        err2 = np.sum((self.zmp[finite, :2] - self.zmp_desired[finite, :2]) ** 2, axis=1)
        return 1000.0 * math.sqrt(np.mean(err2))

    @property
    def support_margin_min_mm(self) -> float:
        """Smallest finite ZMP margin inside the support polygon, mm (0: on its edge; NaN if none)."""
        finite = self.margin[np.isfinite(self.margin)]
        return 1000.0 * float(finite.min()) if len(finite) else math.nan

    @property
    def zmp_inside_share(self) -> float:
        """Share of the steps whose ZMP is strictly inside the support polygon (airborne: outside)."""
        return float(np.mean(self.margin > 0.0))

    @property
    def distance_m(self) -> float:
        """Distance walked, m: the torso's horizontal displacement from :attr:`torso_start` to the
        last step, projected on :attr:`planned_displacement`, or its norm when the planned travel is
        under :data:`MIN_PLANNED_TRAVEL_M`."""
        moved = np.asarray(self.torso[-1, :2] - self.torso_start[:2], dtype=float)
        planned = np.asarray(self.planned_displacement, dtype=float)
        norm = float(np.linalg.norm(planned))
        return float(moved @ planned / norm) if norm > MIN_PLANNED_TRAVEL_M else float(np.linalg.norm(moved))

    def metrics(self) -> dict[str, Any]:
        """The episode's figures: ``fell``, ``time_s`` (s), ``zmp_rms_mm``, ``support_margin_min_mm``
        (mm), ``zmp_inside_share`` and ``distance_m`` (m), unrounded."""
        return {
            "fell": self.fell,
            "time_s": self.time_s,
            "zmp_rms_mm": self.zmp_rms_mm,
            "support_margin_min_mm": self.support_margin_min_mm,
            "zmp_inside_share": self.zmp_inside_share,
            "distance_m": self.distance_m,
        }

    def summary(self) -> dict[str, Any]:
        """The figures of ``h5gym play``'s summary line, rounded (s, m, mm)."""
        return {
            "motion": self.name,
            "fell": self.fell,
            "fall_time_s": round(self.time_s, 3) if self.fell else None,
            "distance_m": round(self.distance_m, 4),
            "planned_distance_m": round(self.planned_distance_m, 4),
            "zmp_rms_error_mm": round(self.zmp_rms_mm, 2),
            "zmp_inside_share": round(self.zmp_inside_share, 4),
            "steps": len(self.t),
        }


def rollout(
    env: Any,
    policy: Policy | None = None,
    *,
    seed: int | None = 0,
    frame_every: int = 0,
    progress: bool = False,
    max_steps: int | None = None,
) -> tuple[EpisodeRecord, list[np.ndarray]]:
    """Play one episode of ``env`` from ``env.reset(seed=seed)`` to its end.

    Args:
        env: an H5 environment, possibly wrapped (``env.unwrapped`` is an
            :class:`~h5gym.envs.h5_motion.H5MotionEnv`).
        policy: the action of each step from the observation; None plays a zero action (the
            controller of the environment alone, or bare playback).
        seed: seed of the episode's perturbations.
        frame_every: grab ``env.render()`` before every this many steps (0: no frames).
        progress: show a progress bar.
        max_steps: stop after this many control steps, not fallen (None: at the end of the motion).

    Returns:
        The record, and the frames grabbed.
    """
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    start = np.asarray(info["torso_position"], dtype=float)
    planned = np.asarray(base.plan.torso[-1, :2] - base.plan.torso[0, :2], dtype=float)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    total = base.max_episode_steps if max_steps is None else min(max_steps, base.max_episode_steps)
    rows: list[dict[str, Any]] = []
    frames: list[np.ndarray] = []
    fell = False
    with tqdm(
        total=total, desc=f"playing {base.plan.name}", unit="step", disable=not progress, leave=False
    ) as bar:
        for step in itertools.count():
            if frame_every and step % frame_every == 0:
                frames.append(env.render())
            obs, _, terminated, truncated, info = env.step(zero if policy is None else policy(obs))
            rows.append(info)
            bar.update()
            if terminated or truncated or len(rows) == max_steps:
                fell = bool(terminated)
                break
    record = EpisodeRecord(
        name=base.plan.name,
        t=np.array([r["time_s"] for r in rows], dtype=float),
        zmp=np.array([r["zmp_measured"] for r in rows], dtype=float),
        zmp_desired=np.array([r["zmp_desired"] for r in rows], dtype=float),
        torso=np.array([r["torso_position"] for r in rows], dtype=float),
        torso_desired=np.array([r["torso_position_desired"] for r in rows], dtype=float),
        margin=np.array([r["zmp_margin_m"] for r in rows], dtype=float),
        torso_start=start,
        fell=fell,
        planned_displacement=planned,
    )
    return record, frames
