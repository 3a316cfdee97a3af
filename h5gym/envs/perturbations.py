"""Perturbations of an H5 episode: pushes, an early touchdown, link-mass error, floor friction, noise.

Each episode's perturbations are an :class:`Episode`, drawn by :func:`draw_episode` from the
episode's seeded generator and the environment's :class:`~h5gym.envs.config.EnvConfig`, with the
reset options (``env.reset(options={...})``) taking precedence for that episode. The simulator
builds what an episode needs on demand (:meth:`H5World <h5gym.sim.H5World>` with the touchdown box
in its scene and the scaled masses), so any height, landing or mass works per episode.

World frame, z up; m, s, N, N·s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from h5gym.dynamics.robot import Robot
from h5gym.envs.config import EnvConfig
from h5gym.envs.sensors import SensorNoise
from h5gym.errors import EnvConfigError, H5GymError, unknown_name_hint
from h5gym.scene import Box

#: Margin added on each side of the sole for the early-touchdown box, m.
TOUCHDOWN_BOX_MARGIN_M = 0.01
#: Share of the motion at whose start and end a random push never happens.
PUSH_WINDOW_MARGIN = 0.1
#: The keys ``reset(options=...)`` takes, each overriding the config for one episode.
RESET_OPTIONS = (
    "push",
    "floor_height_error_m",
    "floor_error_landing",
    "link_mass_error",
    "floor_friction",
    "sensor_noise",
)


@dataclass(frozen=True)
class Push:
    """A push on the torso: a constant force (world frame, N, (3,)) from ``time_s`` for ``duration_s``.

    ``time_s`` is motion time (0 at the first sample); the push starts at the first control step
    that begins at or after it and lasts ``duration_s`` rounded to whole physics steps.
    """

    time_s: float
    force_N: np.ndarray
    duration_s: float

    @classmethod
    def parse(cls, value: Mapping[str, Any] | Push) -> Push:
        """A push from a mapping ``{time_s, force_N, duration_s}``."""
        if isinstance(value, Push):
            return value
        try:
            force = np.asarray(value["force_N"], dtype=float).reshape(3)
            push = cls(float(value["time_s"]), force, float(value["duration_s"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise H5GymError(f"push: expected {{time_s, force_N (3,), duration_s}}, got {value!r}") from exc
        if not push.duration_s > 0 or not push.time_s >= 0 or not np.isfinite(push.force_N).all():
            raise H5GymError(f"push: time_s must be >= 0, duration_s > 0, force finite, got {value!r}")
        return push


def parse_pushes(value: Mapping[str, Any] | Push | Sequence[Mapping[str, Any]] | None) -> tuple[Push, ...]:
    """Pushes from None, one mapping or a list of mappings ``{time_s, force_N, duration_s}``."""
    if value is None:
        return ()
    if isinstance(value, Mapping | Push):
        return (Push.parse(value),)
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise H5GymError(f"push: expected a mapping or a list of mappings, got {value!r}")
    return tuple(Push.parse(v) for v in value)


@dataclass(frozen=True)
class TouchdownSpot:
    """Where a swing contact lands on a clean spot: the sole's x-y bounds (m, (2, 2)) and its height (m)."""

    bounds: np.ndarray
    z: float

    def box(self, height_m: float) -> Box:
        """A static box ``height_m`` high under the spot (plus ``TOUCHDOWN_BOX_MARGIN_M`` a side)."""
        low, high = self.bounds[0] - TOUCHDOWN_BOX_MARGIN_M, self.bounds[1] + TOUCHDOWN_BOX_MARGIN_M
        centre = 0.5 * (low + high)
        return Box(
            name="touchdown_error",
            size=(float(high[0] - low[0]), float(high[1] - low[1]), height_m),
            position=(float(centre[0]), float(centre[1]), self.z + 0.5 * height_m),
        )


def touchdown_spots(
    robot: Robot, q: np.ndarray, contact_names: Sequence[str], contacts: np.ndarray
) -> tuple[TouchdownSpot, ...]:
    """The motion's clean touchdowns, in time order, where an early-touchdown box can go.

    Every contact interval that does not start at the first sample is a touchdown; its sole's
    rectangle is taken at the middle of the interval. Touchdowns whose box would reach under
    another stance of any contact (a short closing step lands where the same foot stood before)
    are left out: there the box would tilt a stance foot instead.

    Args:
        robot: the robot.
        q: planned configurations, (T, nq).
        contact_names: the contact schedule's columns.
        contacts: which contact is loaded at each sample, bool, (T, k).
    """
    model = robot.model
    data = model.createData()
    stances = []  # (contact column, first sample, x-y bounds (2, 2), sole z) of every contact interval
    for k, name in enumerate(contact_names):
        contact = robot.contacts[name]
        edges = np.flatnonzero(np.diff(np.r_[0, contacts[:, k].astype(int), 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            mid = (start + stop - 1) // 2
            pin.framesForwardKinematics(model, data, q[mid])
            pose = data.oMf[robot.frame_id(contact.frame)]
            corners = contact.corners(np.asarray(pose.translation), np.asarray(pose.rotation))
            bounds = np.stack([corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)])
            stances.append((k, int(start), bounds, float(pose.translation[2])))
    margin = TOUCHDOWN_BOX_MARGIN_M
    spots = []
    for k, start, bounds, z in sorted(stances, key=lambda s: s[1]):
        if start == 0:
            continue  # standing there from the beginning: not a touchdown
        low, high = bounds[0] - margin, bounds[1] + margin
        if any(
            ((low < other[1]) & (other[0] < high)).all()
            for kk, ss, other, _ in stances
            if (kk, ss) != (k, start)
        ):
            continue
        spots.append(TouchdownSpot(bounds, z))
    return tuple(spots)


@dataclass(frozen=True)
class Episode:
    """One episode's perturbations.

    Attributes:
        pushes: pushes on the torso, in time order.
        mass: a factor on every link's mass, or per link name its factor (sorted pairs).
        box: the early-touchdown box laid in the world, or None.
        friction: the floor's Coulomb friction coefficient, or None (the world's default).
        noise: the sensor noise of the episode's steps (default: none).
    """

    pushes: tuple[Push, ...]
    mass: float | tuple[tuple[str, float], ...]
    box: Box | None
    friction: float | None = None
    noise: SensorNoise = field(default_factory=SensorNoise)

    @property
    def world_key(self) -> tuple[Any, ...]:
        """What the simulated world depends on: equal keys, the same settled world."""
        return (self.mass, self.box, self.friction)


def check_options(options: Mapping[str, Any]) -> None:
    """Raise EnvConfigError for an unknown reset option (with a "did you mean")."""
    for key in options:
        if key not in RESET_OPTIONS:
            hint = unknown_name_hint(key, RESET_OPTIONS)
            raise EnvConfigError(f"reset options: unknown key {key!r}{hint}", field=key)


def draw_episode(
    config: EnvConfig,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    *,
    duration_s: float,
    link_names: Sequence[str],
    spots: Any,
) -> Episode:
    """This episode's perturbations, drawn from ``rng`` in a fixed order: push, masses, landing.

    Args:
        config: the environment's configuration.
        options: the reset options (:data:`RESET_OPTIONS`); each replaces the config's value of
            the same name for this episode (``push`` replaces the fixed pushes, the random push of
            ``push_impulse_Ns`` still comes on top).
        rng: the episode's generator (seeded by ``reset(seed=...)``).
        duration_s: the motion's duration, s.
        link_names: the robot's link names, in the order their mass factors are drawn.
        spots: a callable returning the motion's :class:`TouchdownSpot` s (called only when a box
            is needed, so that motions played without one never compute them).

    Raises:
        EnvConfigError: an unknown option or a value out of range.
        H5GymError: a malformed push.
    """
    check_options(options)
    overrides = {k: v for k, v in options.items() if k != "push"}
    cfg = config.replace(**overrides) if overrides else config
    pushes = list(parse_pushes(options.get("push", cfg.push)))
    if cfg.push_impulse_Ns > 0:
        when = rng.uniform(PUSH_WINDOW_MARGIN * duration_s, (1 - PUSH_WINDOW_MARGIN) * duration_s)
        if cfg.push_direction == "any":
            angle = rng.uniform(0.0, 2 * math.pi)
        else:
            angle = (0.5 * math.pi if cfg.push_direction == "lateral" else 0.0) + math.pi * rng.integers(2)
        force = cfg.push_impulse_Ns / cfg.push_duration_s * np.array([math.cos(angle), math.sin(angle), 0.0])
        pushes.append(Push(float(when), force, cfg.push_duration_s))
    mass: float | tuple[tuple[str, float], ...] = cfg.mass_scale
    if cfg.link_mass_error > 0:
        e = cfg.link_mass_error
        factors = rng.uniform(1 - e, 1 + e, size=len(link_names))
        mass = tuple(
            sorted((name, cfg.mass_scale * float(f)) for name, f in zip(link_names, factors, strict=True))
        )
    box = None
    if cfg.floor_height_error_m > 0:
        clean: tuple[TouchdownSpot, ...] = spots()
        landing = cfg.floor_error_landing
        if landing is not None and not 0 <= landing < len(clean):
            raise EnvConfigError(
                f"floor_error_landing {landing}: the motion has {len(clean)} clean touchdowns",
                field="floor_error_landing",
            )
        if clean:
            spot = clean[int(rng.integers(len(clean)))] if landing is None else clean[landing]
            box = spot.box(cfg.floor_height_error_m)
    return Episode(
        tuple(sorted(pushes, key=lambda p: p.time_s)),
        mass,
        box,
        cfg.floor_friction,
        SensorNoise.parse(cfg.sensor_noise),
    )
