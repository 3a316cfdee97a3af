"""Domain randomisation of an H5 environment, drawn at each reset from the episode's seed.

:class:`Randomization` holds the distributions, each switchable (a probability of 0 or a range of
None turns it off): a push on the torso (impulse, duration, time, direction), with a curriculum
that widens the impulse range as the success rate rises; an early touchdown (the height of a box
under one landing); the floor friction; the link masses; the sensor noise; and a delay of the
policy's action of whole control steps. :class:`PerturbationRandomizer` draws them at every reset
and hands them to the environment as reset options (``push``, ``floor_height_error_m``,
``floor_friction``, ``link_mass_error``, ``sensor_noise``; :meth:`H5MotionEnv.reset
<h5gym.envs.h5_motion.H5MotionEnv.reset>`), and reports the values drawn in ``info["randomization"]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.envs.perturbations import PUSH_WINDOW_MARGIN
from h5gym.errors import H5GymError

#: Mixed into the episode seed so that the draws here are independent of the environment's own.
_SEED_SALT = 0x5EED

#: Sensor noise standard deviations at ``sensor_noise_scale`` 1: those of the benchmark's noise
#: scenario (``h5gym.eval.scenarios.SENSOR_NOISE``, not imported: h5gym.eval loads SciPy's statistics).
NOISE_AT_SCALE_1 = {"zmp_m": 0.005, "imu_rad": 0.005, "gyro_rad_s": 0.02}

Range = tuple[float, float]


def _range(name: str, value: Any, *, low: float = 0.0, integer: bool = False) -> Range:
    """``value`` as a (low, high) range, checked: two finite numbers, ``low`` <= lo <= hi.

    Raises:
        H5GymError: a malformed, empty or inverted range (one line naming the field).
    """
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise H5GymError(f"Randomization.{name}: expected a range [low, high], got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise H5GymError(f"Randomization.{name}: range [{lo:g}, {hi:g}] is not finite")
    if hi < lo:
        raise H5GymError(f"Randomization.{name}: empty or inverted range [{lo:g}, {hi:g}] (low > high)")
    if lo < low:
        raise H5GymError(f"Randomization.{name}: range [{lo:g}, {hi:g}] starts below {low:g}")
    if integer and (lo != round(lo) or hi != round(hi)):
        raise H5GymError(f"Randomization.{name}: range [{lo:g}, {hi:g}] must be whole numbers")
    return (lo, hi)


@dataclass(frozen=True)
class Randomization:
    """Distributions of the perturbations drawn at each reset (uniform within each range).

    Attributes:
        push_probability: probability that the episode has one push on the torso (0: no pushes).
        push_impulse_Ns: (low, high) of the push's impulse, N·s; its direction is a uniform
            horizontal angle and its time uniform in the middle of the motion (the environment's
            ``PUSH_WINDOW_MARGIN`` left out at each end).
        push_duration_s: (low, high) of its duration, s (force = impulse / duration); a single
            float is a fixed duration.
        push_curriculum: widen the impulse range with the success rate: its high end starts at
            ``curriculum_start_Ns`` and grows by ``curriculum_step_Ns`` (up to
            ``push_impulse_Ns``'s high end) whenever ``curriculum_success`` of the last
            ``curriculum_window`` pushed episodes did not fall.
        curriculum_start_Ns, curriculum_step_Ns: see ``push_curriculum``, N·s.
        curriculum_success: success rate that widens the range, in (0, 1].
        curriculum_window: pushed episodes per decision, >= 1.
        floor_probability: probability that one touchdown of the motion lands early (0: never).
        floor_height_error_m: (low, high) of the height of the box under that foot, m.
        floor_friction: (low, high) of the floor's Coulomb friction coefficient, or None (off).
        link_mass_error: every link's mass × U(1 ± e) per episode (the environment draws the
            factors from the episode's seed), or None (off).
        sensor_noise_scale: (low, high) of a factor on :data:`NOISE_AT_SCALE_1`'s deviations, or
            None (off: the environment's ``sensor_noise``).
        actuation_delay_steps: (low, high) whole control steps by which the policy's action reaches
            the robot late, or None (off).
    """

    push_probability: float = 0.8
    push_impulse_Ns: Range = (0.0, 25.0)
    push_duration_s: Range | float = (0.08, 0.15)
    push_curriculum: bool = True
    curriculum_start_Ns: float = 12.0
    curriculum_step_Ns: float = 2.0
    curriculum_success: float = 0.75
    curriculum_window: int = 20
    floor_probability: float = 0.3
    floor_height_error_m: Range = (0.005, 0.015)
    floor_friction: Range | None = (0.5, 1.2)
    link_mass_error: float | None = 0.1
    sensor_noise_scale: Range | None = (0.0, 1.0)
    actuation_delay_steps: Range | None = (0.0, 2.0)

    def __post_init__(self) -> None:
        for name in ("push_probability", "floor_probability"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise H5GymError(f"Randomization.{name}: a probability in [0, 1], got {p!r}")
        duration = self.push_duration_s
        if isinstance(duration, int | float):
            duration = (float(duration), float(duration))
        checked: dict[str, Any] = {
            "push_impulse_Ns": _range("push_impulse_Ns", self.push_impulse_Ns),
            "push_duration_s": _range("push_duration_s", duration),
            "floor_height_error_m": _range("floor_height_error_m", self.floor_height_error_m),
        }
        if checked["push_duration_s"][0] <= 0:
            raise H5GymError(f"Randomization.push_duration_s: durations must be > 0, got {duration!r}")
        if self.floor_friction is not None:
            checked["floor_friction"] = _range("floor_friction", self.floor_friction)
            if checked["floor_friction"][0] <= 0:
                raise H5GymError(f"Randomization.floor_friction: must be > 0, got {self.floor_friction!r}")
        if self.sensor_noise_scale is not None:
            checked["sensor_noise_scale"] = _range("sensor_noise_scale", self.sensor_noise_scale)
        if self.actuation_delay_steps is not None:
            checked["actuation_delay_steps"] = _range(
                "actuation_delay_steps", self.actuation_delay_steps, integer=True
            )
        if self.link_mass_error is not None and not 0.0 <= self.link_mass_error < 1.0:
            raise H5GymError(
                f"Randomization.link_mass_error: expected 0 <= e < 1, got {self.link_mass_error!r}"
            )
        if self.push_curriculum and not (
            self.curriculum_start_Ns >= 0
            and self.curriculum_step_Ns > 0
            and 0 < self.curriculum_success <= 1
            and self.curriculum_window >= 1
        ):
            raise H5GymError(
                "Randomization: the push curriculum needs curriculum_start_Ns >= 0, curriculum_step_Ns > 0, "
                f"0 < curriculum_success <= 1 and curriculum_window >= 1, got {self}"
            )
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-serialisable mapping."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Randomization:
        """The inverse of :meth:`to_dict` (fields missing from ``data`` keep their defaults).

        Raises:
            H5GymError: an unknown field, or a value :class:`Randomization` refuses.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise H5GymError(
                f"Randomization: unknown field {', '.join(unknown)} (known: {', '.join(sorted(known))})"
            )
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**values)


def _uniform(rng: np.random.Generator, bounds: Sequence[float]) -> float:
    lo, hi = bounds
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


class PerturbationRandomizer(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Draws each episode's perturbations from a :class:`Randomization`; delays the action.

    At ``reset(seed=s)`` the wrapper's generator is re-seeded from s, so an episode is a function
    of its seed (and of the curriculum's stage); resets without a seed continue the sequence. The
    draws go to the environment as reset options (explicit ``options`` win). ``info["randomization"]``
    holds the episode's draw: ``push_impulse_Ns`` (0: none), ``push_angle_rad``, ``push_time_s``,
    ``push_duration_s``, ``push_impulse_high_Ns`` (the curriculum's high end now),
    ``floor_height_error_m`` (0: none), ``floor_friction`` (NaN: off), ``link_mass_error`` (0: off),
    ``link_mass_factor_min``/``_max`` (the factors the environment drew), ``sensor_noise_scale``
    and ``actuation_delay_steps``.

    The delay holds the action passed to :meth:`step` for that many control steps (zeros first):
    the residual acts late, the base controller does not. The last step's ``info`` of an episode
    holds ``randomization`` again (for a training's learning curve).

    Args:
        env: an H5 environment (:class:`~h5gym.envs.h5_motion.H5MotionEnv`, possibly wrapped).
        randomization: the distributions (default :class:`Randomization`).

    Raises:
        H5GymError: ``env`` is not an H5 environment.
    """

    def __init__(
        self, env: gym.Env[np.ndarray, np.ndarray], randomization: Randomization | None = None
    ) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, H5MotionEnv):
            raise H5GymError(
                f"PerturbationRandomizer wraps an H5MotionEnv, got {type(env.unwrapped).__name__}"
            )
        self._base: H5MotionEnv = env.unwrapped
        r = self.randomization = randomization if randomization is not None else Randomization()
        self._rng = np.random.default_rng()
        top = r.push_impulse_Ns[1]
        #: The high end of the push impulses drawn now, N·s (the curriculum widens it).
        self.push_high_Ns = min(r.curriculum_start_Ns, top) if r.push_curriculum else top
        self._outcomes: list[bool] = []
        self._pushed = False
        self._delay: list[np.ndarray] = []
        self._episode: dict[str, float] = {}

    def draw(self) -> dict[str, float]:
        """The next episode's perturbations (0 or NaN where there is none), in a fixed order of draws."""
        r, rng = self.randomization, self._rng
        pushed = rng.random() < r.push_probability
        lo = min(r.push_impulse_Ns[0], self.push_high_Ns)
        impulse = _uniform(rng, (lo, self.push_high_Ns)) if pushed else 0.0
        angle = float(rng.uniform(0.0, 2.0 * math.pi))
        duration = self._base.plan.duration_s
        time_s = float(rng.uniform(PUSH_WINDOW_MARGIN * duration, (1.0 - PUSH_WINDOW_MARGIN) * duration))
        push_duration = _uniform(rng, r.push_duration_s)  # type: ignore[arg-type]
        early = rng.random() < r.floor_probability
        height = _uniform(rng, r.floor_height_error_m) if early else 0.0
        friction = _uniform(rng, r.floor_friction) if r.floor_friction is not None else math.nan
        noise = _uniform(rng, r.sensor_noise_scale) if r.sensor_noise_scale is not None else math.nan
        delay = r.actuation_delay_steps
        steps = int(rng.integers(int(delay[0]), int(delay[1]) + 1)) if delay is not None else 0
        return {
            "push_impulse_Ns": impulse,
            "push_angle_rad": angle,
            "push_time_s": time_s,
            "push_duration_s": push_duration,
            "push_impulse_high_Ns": self.push_high_Ns,
            "floor_height_error_m": height,
            "floor_friction": friction,
            "link_mass_error": r.link_mass_error or 0.0,
            "sensor_noise_scale": noise,
            "actuation_delay_steps": steps,
        }

    def options(self, episode: dict[str, float]) -> dict[str, Any]:
        """The environment's reset options of a draw (:meth:`draw`)."""
        pushes = []
        if episode["push_impulse_Ns"] > 0:
            force = episode["push_impulse_Ns"] / episode["push_duration_s"]
            angle = episode["push_angle_rad"]
            pushes.append(
                {
                    "time_s": episode["push_time_s"],
                    "duration_s": episode["push_duration_s"],
                    "force_N": [force * math.cos(angle), force * math.sin(angle), 0.0],
                }
            )
        out: dict[str, Any] = {"push": pushes, "floor_height_error_m": episode["floor_height_error_m"]}
        if not math.isnan(episode["floor_friction"]):
            out["floor_friction"] = episode["floor_friction"]
        if self.randomization.link_mass_error is not None:
            out["link_mass_error"] = episode["link_mass_error"]
        if not math.isnan(episode["sensor_noise_scale"]):
            out["sensor_noise"] = {k: episode["sensor_noise_scale"] * v for k, v in NOISE_AT_SCALE_1.items()}
        return out

    def _record(self, survived: bool) -> None:
        """One pushed episode's outcome for the curriculum."""
        r = self.randomization
        if not r.push_curriculum:
            return
        self._outcomes.append(survived)
        if len(self._outcomes) >= r.curriculum_window:
            if np.mean(self._outcomes) >= r.curriculum_success:
                self.push_high_Ns = min(self.push_high_Ns + r.curriculum_step_Ns, r.push_impulse_Ns[1])
            self._outcomes = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw the episode's perturbations, then reset the environment with them."""
        if seed is not None:
            self._rng = np.random.default_rng([seed, _SEED_SALT])
        episode = self.draw()
        obs, info = self.env.reset(seed=seed, options={**self.options(episode), **(options or {})})
        mass = self._base.episode.mass if self._base.episode is not None else 1.0
        factors = [f for _, f in mass] if isinstance(mass, tuple) else [mass]
        episode["link_mass_factor_min"], episode["link_mass_factor_max"] = min(factors), max(factors)
        shape = self.action_space.shape
        assert shape is not None
        self._delay = [
            np.zeros(shape, dtype=np.float32) for _ in range(int(episode["actuation_delay_steps"]))
        ]
        self._pushed = episode["push_impulse_Ns"] > 0
        self._episode = episode
        info["randomization"] = episode
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step with the action of ``actuation_delay_steps`` steps ago; count the episode's outcome."""
        if self._delay:
            self._delay.append(np.asarray(action, dtype=np.float32))
            action = self._delay.pop(0)
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info["randomization"] = self._episode
            if self._pushed:
                self._record(not terminated)
                self._pushed = False
        return obs, reward, terminated, truncated, info
