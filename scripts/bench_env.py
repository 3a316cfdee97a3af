"""Benchmark: environment steps per second against bare ``stepSimulation`` of the same model.

In one process, for the walk at the default rates (1 kHz physics, 200 Hz control, 5 physics steps
per environment step): (1) ``H5Walk-v0`` with ``compensator=False``; (2) ``H5Walk-v0`` with the
torso compliance; (3) the baseline, ``stepSimulation`` alone (5 calls per control step) on the very
world the environment built, continuing from where its episode stopped. Reports control steps per
second, real-time factor and the time ratios to the baseline.

    python scripts/bench_env.py [--steps 1000] [--out out/bench_env.json]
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


def env_rate(compensator: bool, steps: int) -> tuple[float, object]:
    """Environment steps per second over ``steps`` zero-action steps (after reset), and the env."""
    env = gym.make("H5Walk-v0", compensator=compensator)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return steps / (time.perf_counter() - start), env


def bare_rate(env: object, steps: int) -> float:
    """Control steps per second of ``stepSimulation`` alone (5 physics steps each) on the env's world."""
    base = env.unwrapped  # type: ignore[attr-defined]
    world = base._world
    client, substeps = world.client, base.substeps
    start = time.perf_counter()
    for _ in range(steps):
        for _ in range(substeps):
            client.stepSimulation()
    return steps / (time.perf_counter() - start)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000, help="environment steps per measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="out/bench_env.json")
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args()
    rates: dict[str, list[float]] = {
        "bare stepSimulation": [],
        "env, bare playback": [],
        "env + compensator": [],
    }
    for _ in range(args.repeat):
        for compensator, key in ((False, "env, bare playback"), (True, "env + compensator")):
            rate, env = env_rate(compensator, args.steps)
            rates[key].append(rate)
            rates["bare stepSimulation"].append(bare_rate(env, args.steps))
            env.close()  # type: ignore[attr-defined]
    med = {k: float(np.median(v)) for k, v in rates.items()}
    base = med["bare stepSimulation"]
    rows = [[k, round(v, 1), round(v / 200.0, 2), round(base / v, 3)] for k, v in med.items()]
    text = table(["what", "control steps/s", "x real time", "time ratio to bare"], rows)
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"machine": machine(), "steps": args.steps, "rates": rates, "median": med}, indent=1)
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
                    "per env step), zero action, median of the repeats; 'bare' is `stepSimulation` "
                    "alone on the same world.",
                    "",
                    text,
                    "",
                    "The environment's overhead is the time ratio minus 1 (target: at most 25 %). "
                    "It goes to the servo (joint states, PD torques, two motor calls per physics "
                    "step), the sole sensing and the per-step leg IK.",
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
