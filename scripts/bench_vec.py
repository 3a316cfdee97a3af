"""Benchmark: the vectorised MuJoCo environment against its mj_step floor and the single environments.

In one process, for the walk at the default rates (1 kHz physics, 200 Hz control):
``gymnasium.make_vec("H5Walk-v0", num_envs=N, vectorization_mode="vector_entry_point",
engine="mujoco")`` for each N, in bare playback with zero actions and with random ones (one per
environment, uniform in ±0.3 of the action box, held: every step solves the legs' IK), and with
the torso compliance (``controller="torso_compliance"``) and random actions, against

- its floor, ``mj_step`` alone on the same model for the same N worlds and simulated time: the
  run's controls (recorded from the batch's calls) replayed by one ``mujoco.rollout`` over the N
  worlds per chunk of ``--chunk`` control steps, no Python between the steps and no outputs (the
  solver warm-started from step to step, as ``mj_step`` in a loop does);
- the same controls replayed by one rollout per control step (the environment's own physics:
  the warm start cleared at each control step), checked to end in the run's final states bit for
  bit: what the environment's Python adds is its time over this replay;
- the single environments (``gymnasium.make``, one world per Python call), PyBullet and MuJoCo,
  with the same kind of action and controller.

Every figure is this process's CPU time (``time.process_time``); the environment, its floor and
the replay are measured chunk by chunk in turn (a shared machine's load weighs on the three
alike), the configurations alternate within each repeat and the medians are reported.

    python scripts/bench_vec.py [--envs 1 8 16 32] [--steps 1000] [--repeat 3] [--chunk 50]
                                [--out out/bench_vec.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section

import h5gym  # noqa: F401  (registers the environments)

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
CLOCK = time.process_time
ENV_ID = "H5Walk-v0"


#: Largest entry of the constant random actions (white noise in the whole box makes the walk fall).
ACTION_SCALE = 0.3
#: The configurations measured: (actions, controller) by name.
CONFIGS: dict[str, tuple[str, str | None]] = {
    "zero action": ("zero", None),
    "random action": ("random", None),
    "random action, torso compliance": ("random", "torso_compliance"),
}


def actions_for(kind: str, num_envs: int, steps: int, dim: int) -> np.ndarray:
    """The actions of a run, (steps, N, dim) float32: zeros, or one action per environment drawn
    uniform in ±``ACTION_SCALE`` (seed 0) and held (a torso offset of up to 9 mm)."""
    if kind == "zero":
        return np.zeros((steps, num_envs, dim), dtype=np.float32)
    drawn = np.random.default_rng(0).uniform(-ACTION_SCALE, ACTION_SCALE, (1, num_envs, dim))
    return np.repeat(drawn, steps, axis=0).astype(np.float32)


def single_run(engine: str, kind: str, controller: str | None, steps: int) -> float:
    """CPU s per control step of the single environment of ``engine`` with ``controller``."""
    env = gym.make(ENV_ID, engine=engine, controller=controller)
    env.reset(seed=0)
    actions = actions_for(kind, 1, steps, len(env.action_space.sample()))[:, 0]
    try:
        start = CLOCK()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                raise RuntimeError(f"{engine} single env: the walk ended during the benchmark")
        return (CLOCK() - start) / steps
    finally:
        env.close()


def vector_run(num_envs: int, kind: str, controller: str | None, steps: int, chunk: int) -> dict[str, float]:
    """CPU s per environment and control step of the vectorised environment, of its floor (one
    rollout per chunk of ``chunk`` control steps) and of its physics replayed (one rollout per
    control step), the three measured chunk by chunk in turn (each chunk's floor and replay right
    after the environment's steps, from the chunk's first states), so that the machine's load
    weighs on the three alike."""
    import mujoco
    from mujoco import rollout

    venv = gym.make_vec(
        ENV_ID,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        engine="mujoco",
        controller=controller,
    )
    venv.reset(seed=0)
    batch = venv.unwrapped.batch  # type: ignore[attr-defined]
    recorded: list[np.ndarray] = []
    run = batch.run

    def recording_run(rows: np.ndarray, controls: np.ndarray, pushed: Any = None) -> None:
        if len(rows) != num_envs or pushed is not None:
            raise RuntimeError("an environment was reset or pushed during the benchmark")
        recorded.append(controls)  # a new array each step
        run(rows, controls, pushed)

    batch.run = recording_run
    actions = actions_for(kind, num_envs, steps, len(venv.single_action_space.sample()))
    model = batch.model
    data = mujoco.MjData(model)
    models = [model] * num_envs
    roller = rollout.Rollout(nthread=0)
    sub = venv.unwrapped.template.substeps  # type: ignore[attr-defined]
    states = np.empty((num_envs, sub, batch.nstate))
    sensordata = np.empty((num_envs, sub, model.nsensordata))
    total = floor = replay = 0.0
    identical = True
    try:
        for first in range(0, steps, chunk):
            initial = batch.state.copy()
            recorded.clear()
            start = CLOCK()
            for a in actions[first : first + chunk]:
                _, _, terminated, truncated, _ = venv.step(a)
                if terminated.any() or truncated.any():
                    raise RuntimeError("an episode ended during the benchmark: use fewer --steps")
            total += CLOCK() - start
            control = np.ascontiguousarray(np.concatenate(recorded, axis=1))
            # No outputs: a state per step of every world would be memory traffic mj_step does not make.
            start = CLOCK()
            roller.rollout(
                models,
                [data],
                initial,
                control,
                skip_checks=True,
                nstep=control.shape[1],
                state=None,
                sensordata=None,
            )
            floor += CLOCK() - start
            state = initial
            start = CLOCK()
            for controls in recorded:
                roller.rollout(
                    models,
                    [data],
                    state,
                    controls,
                    skip_checks=True,
                    nstep=sub,
                    state=states,
                    sensordata=sensordata,
                )
                state = np.ascontiguousarray(states[:, -1])
            replay += CLOCK() - start
            identical &= bool(np.array_equal(state, batch.state))
    finally:
        batch.run = run
    venv.close()
    n = num_envs * steps
    return {"env": total / n, "floor": floor / n, "replay": replay / n, "replay_identical": float(identical)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 8, 16, 32], help="numbers of environments N")
    ap.add_argument("--steps", type=int, default=1000, help="control steps per measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--chunk", type=int, default=50, help="control steps per chunk of the env, floor and replay in turn"
    )
    ap.add_argument("--out", default="out/bench_vec.json")
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    single: dict[str, list[float]] = {f"{e}/{c}": [] for e in ("pybullet", "mujoco") for c in CONFIGS}
    vector: dict[str, list[dict[str, float]]] = {f"{n}/{c}": [] for n in args.envs for c in CONFIGS}
    for _ in range(args.repeat):
        for config, (kind, controller) in CONFIGS.items():
            for engine in ("pybullet", "mujoco"):
                single[f"{engine}/{config}"].append(single_run(engine, kind, controller, args.steps))
            for n in args.envs:
                vector[f"{n}/{config}"].append(vector_run(n, kind, controller, args.steps, args.chunk))
            load = max(load, os.getloadavg()[0])
    med = {key: float(np.median(v)) for key, v in single.items()}
    rows, summary = [], {}
    for key, runs in vector.items():
        n, config = key.split("/")

        def median(name: str, runs: list[dict[str, float]] = runs) -> float:
            return float(np.median([r[name] for r in runs]))

        env, floor, replay = median("env"), median("floor"), median("replay")
        ratio = float(np.median([r["env"] / r["floor"] for r in runs]))
        summary[key] = {
            "env_s": env,
            "floor_s": floor,
            "replay_s": replay,
            "env_over_floor": ratio,
            "replay_identical": all(r["replay_identical"] == 1.0 for r in runs),
            "x_pybullet": med[f"pybullet/{config}"] / env,
            "x_mujoco": med[f"mujoco/{config}"] / env,
        }
        rows.append(
            [
                n,
                config,
                round(1.0 / floor, 1),
                round(1.0 / env, 1),
                round(ratio, 3),
                round(replay / floor, 3),
                round(med[f"pybullet/{config}"] / env, 2),
                round(med[f"mujoco/{config}"] / env, 2),
                f"{floor * 1e6:.0f} / {(replay - floor) * 1e6:.0f} / {(env - replay) * 1e6:.0f}",
            ]
        )
    singles = ", ".join(f"{key.replace('/', ', ')} {1.0 / value:.1f}" for key, value in med.items())
    text = table(
        [
            "N",
            "actions, controller",
            "mj_step floor, control steps per CPU s per env",
            "vector env, control steps per CPU s per env",
            "vector env / floor",
            "rollout per control step / floor",
            "x PyBullet single env",
            "x MuJoCo single env",
            "CPU µs per env and control step: floor / rollout per step's extra / env's Python",
        ],
        rows,
    )
    identical = all(s["replay_identical"] for s in summary.values())
    print(text)
    print(f"single envs, control steps per CPU s: {singles}; replays identical: {identical}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "machine": machine(),
                "load_average": load,
                "steps": args.steps,
                "single_s": single,
                "vector": vector,
                "median": summary,
            },
            indent=1,
        )
    )
    if not args.no_doc:
        command = " ".join(["python scripts/bench_vec.py", *sys.argv[1:]])
        update_section(
            DOC,
            "bench_vec",
            "\n".join(
                [
                    "### The vectorised MuJoCo environment",
                    "",
                    f"`{command}` on {machine()} (load average up to {load:.1f} during the run; "
                    "every figure is the process's CPU time): "
                    f'`gymnasium.make_vec("{ENV_ID}", num_envs=N, vectorization_mode="vector_entry_point", '
                    'engine="mujoco")`, 1 kHz physics, 200 Hz control, '
                    f"{args.steps} control steps per run, medians of {args.repeat} repeats (the "
                    "configurations alternate within each repeat): bare playback with zero actions or "
                    f"random ones (one per environment, uniform in ±{ACTION_SCALE} of the action box, held: "
                    "every step solves the legs' IK for a torso offset of up to "
                    f"{ACTION_SCALE * 30:.0f} mm), and the torso compliance (`controller="
                    '"torso_compliance"`) with the random ones. Floor: `mj_step` alone on the same model for '
                    "the same N worlds and simulated time, the run's controls replayed by one "
                    f"`mujoco.rollout` over the N worlds per chunk of {args.chunk} control steps, "
                    "without outputs, each chunk's floor and replay measured right after the "
                    "environment's steps of that chunk (the load weighs on the three alike). "
                    "'Rollout per control step': "
                    "the same "
                    "controls replayed by one rollout call per control step (the environment's "
                    "physics, warm start cleared at each call; it ends in the run's final states "
                    f"bit for bit: {'yes' if identical else 'NO'}). Single environments "
                    f"(`gymnasium.make`, the same controller), control steps per CPU s: {singles}.",
                    "",
                    text,
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
