"""Benchmark: environment steps per second against the ``stepSimulation`` calls inside them.

In one process, for the walk at the default rates (1 kHz physics, 200 Hz control, 5 physics steps
per environment step), ``H5Walk-v0`` in bare playback, with the torso compliance and with the DCM
stabilizer, zero action. The baseline is PyBullet itself on the very same states: every
``stepSimulation`` call of the episode is timed, so "bare" is what the same steps cost without the
environment around them. (Stepping the world alone after an episode is no baseline: without the
servo the robot collapses, and a robot lying on the floor has more contacts and costs more per step.)

Reports control steps per second, real-time factor and the ratio of the environment's time to its
``stepSimulation`` time; the overhead is that ratio minus 1.

    python scripts/bench_env.py [--steps 1000] [--repeat 7] [--out out/bench_env.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section

import h5gym  # noqa: F401  (registers the environments)

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


#: The rows: label -> controller (None: bare playback).
SETUPS: dict[str, str | None] = {
    "env, bare playback": None,
    "env + compensator": "torso_compliance",
    "env + dcm stabilizer": "dcm",
}


def env_run(controller: str | None, steps: int) -> tuple[float, float]:
    """Wall time of ``steps`` zero-action environment steps after reset, s, and the time spent in
    their ``stepSimulation`` calls, s."""
    env = gym.make("H5Walk-v0", controller=controller)
    env.reset(seed=0)
    client = env.unwrapped.world.client  # type: ignore[attr-defined]
    step_simulation = client.stepSimulation
    inside = [0.0]

    def timed() -> None:
        t0 = time.perf_counter()
        step_simulation()
        inside[0] += time.perf_counter() - t0

    # An instance attribute wins over BulletClient.__getattr__: the world now calls the timer.
    client.stepSimulation = timed
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            raise RuntimeError("the walk ended during the benchmark: use fewer --steps")
    total = time.perf_counter() - start
    env.close()
    return total, inside[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000, help="environment steps per measurement")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default="out/bench_env.json")
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args()
    runs: dict[str, list[tuple[float, float]]] = {key: [] for key in SETUPS}
    for _ in range(args.repeat):
        for key, controller in SETUPS.items():
            runs[key].append(env_run(controller, args.steps))
    rows, summary = [], {}
    for key, values in runs.items():
        total = float(np.median([t for t, _ in values]))
        inside = float(np.median([s for _, s in values]))
        ratios = [t / s for t, s in values]
        ratio = float(np.median(ratios))
        summary[key] = {"env_steps_per_s": args.steps / total, "bare_steps_per_s": args.steps / inside}
        summary[key].update(ratio=ratio, ratio_min=min(ratios), ratio_max=max(ratios))
        rows.append(
            [
                key,
                round(args.steps / inside, 1),
                round(args.steps / total, 1),
                round(args.steps / total / 200.0, 2),
                round(ratio, 3),
                f"{min(ratios):.3f}-{max(ratios):.3f}",
            ]
        )
    text = table(
        [
            "what",
            "stepSimulation alone, control steps/s",
            "env, control steps/s",
            "x real time",
            "time ratio",
            "ratio, min-max of the repeats",
        ],
        rows,
    )
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"machine": machine(), "steps": args.steps, "runs_s": runs, "median": summary}, indent=1)
    )
    if not args.no_doc:
        update_section(
            DOC,
            "bench_env",
            "\n".join(
                [
                    "## Environment speed against bare PyBullet",
                    "",
                    f"`python scripts/bench_env.py --steps {args.steps} --repeat {args.repeat}` "
                    f"on {machine()}: H5Walk-v0, 1 kHz physics, 200 Hz control (5 physics steps "
                    "per env step), zero action, medians of the repeats. 'stepSimulation alone' is "
                    "the time of the episode's own `stepSimulation` calls, timed one by one: the "
                    "same states, contacts and all, without the environment around them.",
                    "",
                    text,
                    "",
                    "The environment's overhead is the time ratio minus 1 (target: at most 25 %). "
                    "It goes to the servo (joint states, PD torques, two motor calls per physics "
                    "step), the sole sensing, the observation and `info`, and the per-step leg IK "
                    "and law of the controller. On this VM the ratio moves by a few hundredths from run "
                    "to run (the min-max column): the repeats alternate bare and compensated runs, "
                    "so both see the same drift.",
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
