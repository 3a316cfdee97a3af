"""Record zero-action episodes of the registered environments, or compare them with a recording.

Behaviour that a refactoring must keep: the four built-in motions, bare playback and with the
torso compliance (``--controllers`` adds others, e.g. ``dcm``), under the same seeds and
perturbations (nominal, a push, an early touchdown, a link-mass error, sensor noise), in one engine
(``--engine``, PyBullet by default). Each episode's observations, rewards and every numeric
``info`` entry (the environment's and the controller's, wall-clock times aside) are stored per control step;
``--against`` replays the same episodes and prints the largest difference of each (0 is
bit-identical; ``--tol 0`` asks for that).

    python scripts/compare_episodes.py --record out/episodes_before.npz    # on the old commit
    python scripts/compare_episodes.py --against out/episodes_before.npz   # on the new one
    python scripts/compare_episodes.py --engine mujoco --controllers none dcm --record out/mj.npz

Only public API is used (``gymnasium.make`` with ``controller=``, ``engine=``, the perturbation
kwargs), so the same command runs on both sides of a change.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import h5gym  # noqa: F401  (registers the environments)

MOTIONS = {
    "walk": "H5Walk-v0",
    "step_down": "H5StepDown-v0",
    "squat": "H5Squat-v0",
    "stand_up_arms": "H5StandUpArms-v0",
}
#: Scenario name -> (environment kwargs, seed).
SCENARIOS: dict[str, tuple[dict[str, Any], int]] = {
    "nominal": ({}, 0),
    "push": ({"push_impulse_Ns": 8.0, "push_direction": "any"}, 3),
    "floor": ({"floor_height_error_m": 0.01}, 1),
    "mass": ({"link_mass_error": 0.1}, 2),
    "noise": ({"sensor_noise": {"zmp_m": 0.005, "imu_rad": 0.005, "gyro_rad_s": 0.02}}, 4),
}
#: Controller name -> its label in the recording's keys (``none``: bare playback).
CONTROLLERS = {"none": "bare", "torso_compliance": "compliance", "dcm": "dcm", "online": "online"}
#: Engine -> the recording's key prefix (PyBullet's keys have none, as before the option).
ENGINE_PREFIX = {"pybullet": "", "mujoco": "mujoco/"}
#: ``info`` entries that are wall-clock times, not behaviour: neither recorded nor compared.
WALL_CLOCK = frozenset({"replan_elapsed_ms"})


def _numeric(value: Any) -> np.ndarray | None:
    """An info entry as a float array, or None for one that is not numeric (names, mappings)."""
    if isinstance(value, bool | int | float | np.ndarray | np.generic):
        array = np.asarray(value)
        return array.astype(float) if array.dtype.kind in "biuf" else None
    return None


def episode(
    env_id: str, controller: str, engine: str, kwargs: dict[str, Any], seed: int
) -> dict[str, np.ndarray]:
    """One zero-action episode: per control step, observation, reward, flags and every numeric
    ``info`` entry of the steps (``info/<key>``; the reset's values of the same keys first)."""
    env = gym.make(env_id, controller=None if controller == "none" else controller, engine=engine, **kwargs)
    obs, first = env.reset(seed=seed)
    infos = [first]
    rows: dict[str, list[Any]] = {"obs": [obs], "reward": [0.0], "done": [0.0]}
    zero = np.zeros_like(env.action_space.sample())
    while True:
        obs, reward, terminated, truncated, info = env.step(zero)
        rows["obs"].append(obs)
        rows["reward"].append(float(reward))
        rows["done"].append(float(terminated) + 2.0 * float(truncated))
        infos.append(info)
        if terminated or truncated:
            break
    env.close()
    for key, value in infos[-1].items():
        if key not in WALL_CLOCK and _numeric(value) is not None:
            rows[f"info/{key}"] = [_numeric(i.get(key, np.nan)) for i in infos]
    return {k: np.asarray(v, dtype=float) for k, v in rows.items()}


def cases(motions: list[str], scenarios: list[str], controllers: list[str]) -> list[tuple[str, str, str]]:
    """(motion, scenario, controller) of every recorded episode."""
    return [(m, s, c) for m in motions for s in scenarios for c in controllers]


def name(motion: str, scenario: str, controller: str, engine: str = "pybullet") -> str:
    """Key prefix of one episode in the recording."""
    return f"{ENGINE_PREFIX[engine]}{motion}/{scenario}/{CONTROLLERS[controller]}"


def main(argv: list[str] | None = None) -> int:
    """Record or compare; the exit status is 1 when a compared episode differs by more than --tol."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--record", type=Path, help="write the episodes to this .npz")
    g.add_argument("--against", type=Path, help="compare with the episodes of this .npz")
    p.add_argument("--motions", nargs="+", choices=sorted(MOTIONS), default=list(MOTIONS))
    p.add_argument("--scenarios", nargs="+", choices=list(SCENARIOS), default=list(SCENARIOS))
    p.add_argument(
        "--controllers",
        nargs="+",
        choices=list(CONTROLLERS),
        default=["none", "torso_compliance"],
        help="controllers of the episodes (none: bare playback; default none torso_compliance)",
    )
    p.add_argument("--engine", choices=list(ENGINE_PREFIX), default="pybullet", help="physics engine")
    p.add_argument("--tol", type=float, default=1e-9, help="largest accepted difference (default 1e-9)")
    args = p.parse_args(argv)
    reference = dict(np.load(args.against)) if args.against else {}
    out: dict[str, np.ndarray] = {}
    worst = 0.0
    for motion, scenario, controller in tqdm(
        cases(args.motions, args.scenarios, args.controllers), desc="episodes"
    ):
        kwargs, seed = SCENARIOS[scenario]
        rec = episode(MOTIONS[motion], controller, args.engine, kwargs, seed)
        key = name(motion, scenario, controller, args.engine)
        if args.record:
            out.update({f"{key}/{k}": v for k, v in rec.items()})
            continue
        diffs = {}
        for k, v in rec.items():
            ref = reference.get(f"{key}/{k}")
            if ref is None and k.startswith("info/"):
                continue  # an entry the recording has not (an older one): not compared
            if ref is None or ref.shape != v.shape:
                diffs[k] = float("inf")
                continue
            both_nan = np.isnan(ref) & np.isnan(v)
            same_inf = np.isinf(ref) & (ref == v)
            with np.errstate(invalid="ignore"):
                d = np.where(both_nan | same_inf, 0.0, np.abs(ref - v))
            diffs[k] = float(np.nan_to_num(d, nan=np.inf).max()) if d.size else 0.0
        largest = max(diffs.values())
        worst = max(worst, largest)
        where = f" ({max(diffs, key=diffs.__getitem__)})" if largest > 0 else ""
        tqdm.write(f"{key}: {len(rec['reward'])} steps, largest difference {largest:.3g}{where}")
    if args.record:
        args.record.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.record, allow_pickle=False, **out)
        print(f"wrote {args.record}: {len(cases(args.motions, args.scenarios, args.controllers))} episodes")
        return 0
    print(f"largest difference over all episodes: {worst:.3g} (tolerance {args.tol:g})")
    return 0 if worst <= args.tol else 1


if __name__ == "__main__":
    sys.exit(main())
