"""Benchmark: environment steps per second against the engine's own steps inside them.

In one process, for the walk at the default rates (1 kHz physics, 200 Hz control, 5 physics steps
per environment step), ``H5Walk-v0`` in bare playback, with the torso compliance and with the DCM
stabilizer, zero action. The baseline is PyBullet itself on the very same states: every
``stepSimulation`` call of the episode is timed, so "bare" is what the same steps cost without the
environment around them. (Stepping the world alone after an episode is no baseline: without the
servo the robot collapses, and a robot lying on the floor has more contacts and costs more per step.)

Reports control steps per second, real-time factor and the ratio of the environment's time to its
``stepSimulation`` time; the overhead is that ratio minus 1.

``--engines pybullet mujoco`` measures both engines side by side (MuJoCo: every ``mj_step`` call is
timed, and the world's own ``run``, so the world's overhead over ``mj_step`` shows apart from the
environment's) and writes the section "MuJoCo backend and sim-to-sim" instead; ``--processes N``
adds rows of N processes stepping MuJoCo environments at once (their summed steps/s).

    python scripts/bench_env.py [--steps 1000] [--repeat 7] [--out out/bench_env.json]
    python scripts/bench_env.py --engines pybullet mujoco --processes 2 --out out/bench_engines.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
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


def env_run(controller: str | None, steps: int, engine: str = "pybullet") -> tuple[float, float, float]:
    """Wall time of ``steps`` zero-action environment steps after reset, s, the time spent in
    their engine steps (``stepSimulation`` or ``mj_step`` calls), s, and in the world's ``run``
    (servo and steps; NaN for PyBullet, whose servo is timed with its steps), s."""
    env = gym.make("H5Walk-v0", controller=controller, engine=engine)
    env.reset(seed=0)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    inside = [0.0]
    in_run = [0.0]
    if engine == "mujoco":
        import mujoco

        mj_step = mujoco.mj_step

        def timed_mj_step(m: object, d: object) -> None:
            t0 = time.perf_counter()
            mj_step(m, d)
            inside[0] += time.perf_counter() - t0

        run = world.run

        def timed_run(q_targets: np.ndarray, v_targets: np.ndarray) -> None:
            t0 = time.perf_counter()
            run(q_targets, v_targets)
            in_run[0] += time.perf_counter() - t0

        mujoco.mj_step = timed_mj_step  # MujocoWorld.run looks it up at each call
        world.run = timed_run
    else:
        client = world.client
        step_simulation = client.stepSimulation

        def timed() -> None:
            t0 = time.perf_counter()
            step_simulation()
            inside[0] += time.perf_counter() - t0

        # An instance attribute wins over BulletClient.__getattr__: the world now calls the timer.
        client.stepSimulation = timed
        in_run[0] = float("nan")
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    try:
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                raise RuntimeError("the walk ended during the benchmark: use fewer --steps")
        total = time.perf_counter() - start
    finally:
        if engine == "mujoco":
            mujoco.mj_step = mj_step
        env.close()
    return total, inside[0], in_run[0]


def steps_per_s(controller: str | None, steps: int, engine: str) -> float:
    """Environment steps per second of one :func:`env_run` (for the process pool)."""
    return steps / env_run(controller, steps, engine)[0]


def parallel_run(controller: str | None, steps: int, engine: str, processes: int) -> float:
    """Summed steps/s of ``processes`` processes running :func:`steps_per_s` at once."""
    with ProcessPoolExecutor(processes) as pool:
        return float(
            sum(pool.map(steps_per_s, *zip(*[(controller, steps, engine)] * processes, strict=True)))
        )


def engine_table(args: argparse.Namespace) -> tuple[str, dict]:
    """Both engines side by side, alternating in each repeat: the section's table and the JSON."""
    runs: dict[str, list[tuple[float, float, float]]] = {}
    for _ in range(args.repeat):
        for engine in args.engines:
            for key, controller in SETUPS.items():
                runs.setdefault(f"{engine}: {key}", []).append(env_run(controller, args.steps, engine))
    rows, summary = [], {}
    pybullet_rate: dict[str, float] = {}
    for label, values in runs.items():
        engine, key = label.split(": ", 1)
        total = float(np.median([t for t, _, _ in values]))
        inside = float(np.median([s for _, s, _ in values]))
        rate = args.steps / total
        if engine == "pybullet":
            pybullet_rate[key] = rate
        ratio = float(np.median([t / s for t, s, _ in values]))
        world_ratio = float(np.median([r / s for _, s, r in values]))
        summary[label] = {
            "env_steps_per_s": rate,
            "engine_steps_per_s": args.steps / inside,
            "ratio_env_to_engine": ratio,
            "ratio_world_run_to_engine": world_ratio,
            "x_pybullet": rate / pybullet_rate[key] if key in pybullet_rate else None,
        }
        rows.append(
            [
                engine,
                key.removeprefix("env").strip(", +") or "bare",
                round(args.steps / inside, 1),
                round(rate, 1),
                round(rate / 200.0, 2),
                f"{rate / pybullet_rate[key]:.2f}" if key in pybullet_rate else "",
                round(ratio, 2),
                "" if engine == "pybullet" else round(world_ratio, 3),
            ]
        )
    if args.processes > 1:
        for engine in args.engines:
            one = float(np.median([args.steps / t for t, _, _ in runs[f"{engine}: env, bare playback"]]))
            rate = parallel_run(None, args.steps, engine, args.processes)
            summary[f"{engine}: {args.processes} processes, bare"] = {
                "env_steps_per_s": rate,
                "x_one": rate / one,
            }
            rows.append(
                [engine, f"bare, {args.processes} processes (sum)", "", round(rate, 1), "", "", "", ""]
            )
    header = [
        "engine",
        "controller",
        "engine steps alone, control steps/s",
        "env, control steps/s",
        "x real time",
        "x PyBullet env",
        "env / engine time",
        "world run / mj_step time",
    ]
    return table(header, rows), {"runs_s": runs, "median": summary}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000, help="environment steps per measurement")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default="out/bench_env.json")
    ap.add_argument("--no-doc", action="store_true")
    ap.add_argument(
        "--engines",
        nargs="+",
        choices=["pybullet", "mujoco"],
        default=["pybullet"],
        help="engines to measure",
    )
    ap.add_argument("--processes", type=int, default=1, help="with --engines: also N processes at once")
    args = ap.parse_args()
    if args.engines != ["pybullet"]:
        return engines_main(args)
    runs: dict[str, list[tuple[float, float]]] = {key: [] for key in SETUPS}
    for _ in range(args.repeat):
        for key, controller in SETUPS.items():
            runs[key].append(env_run(controller, args.steps)[:2])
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


def engines_main(args: argparse.Namespace) -> int:
    """``--engines``: the engines side by side, into the MuJoCo section of docs/benchmarks.md."""
    load = os.getloadavg()[0]
    text, data = engine_table(args)
    load = max(load, os.getloadavg()[0])
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"machine": machine(), "load_average": load, "steps": args.steps, **data}, indent=1)
    )
    if not args.no_doc:
        command = " ".join(["python scripts/bench_env.py", *sys.argv[1:]])
        update_section(
            DOC,
            "bench_engines",
            "\n".join(
                [
                    "### Throughput of the two engines",
                    "",
                    f"`{command}` on {machine()} (load average up to {load:.1f} from other work "
                    "during the run: absolute rates are low, the engines' ratios are from the same "
                    "minutes): H5Walk-v0, 1 kHz physics, 200 Hz control, zero "
                    "action, medians of the repeats (the engines alternate within each repeat). "
                    "'Engine steps alone' is the time of the episode's own `stepSimulation` or "
                    "`mj_step` calls, timed one by one; 'world run / mj_step' is MuJoCo's servo loop "
                    "(`MujocoWorld.run`: controls, push, the steps) over its `mj_step` calls.",
                    "",
                    text,
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
