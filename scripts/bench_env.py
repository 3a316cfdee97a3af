"""Benchmark: environment steps per second against the engine's own steps inside them.

In one process, for the walk at the default rates (1 kHz physics, 200 Hz control, 5 physics steps
per environment step), ``H5Walk-v0`` in bare playback, with the torso compliance and with the DCM
stabilizer, zero action. The baseline is PyBullet itself on the very same states: every
``stepSimulation`` call of the episode is timed, so "bare" is what the same steps cost without the
environment around them. (Stepping the world alone after an episode is no baseline: without the
servo the robot collapses, and a robot lying on the floor has more contacts and costs more per step.)

Reports control steps per second, real-time factor and the ratio of the environment's time to its
``stepSimulation`` time; the overhead is that ratio minus 1.

``--engines pybullet mujoco`` measures both engines side by side and writes into the section "MuJoCo
backend and sim-to-sim" instead. MuJoCo's floor is ``mj_step`` alone on the same model for the same
simulated time: the episode's controls replayed by ``mujoco.rollout`` in C from its first state
(checked to end in the episode's final state, bit for bit). The world's methods (``run``, ``state``,
``sensing``) are timed too, so that the world's share of the overhead shows apart from the
environment's. ``--processes N`` adds rows of N processes running the same measurements at once
(steps/s summed, ratios each process's own).

    python scripts/bench_env.py [--steps 1000] [--repeat 7] [--out out/bench_env.json]
    python scripts/bench_env.py --engines pybullet mujoco --processes 2 --out out/bench_engines.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section

import h5gym  # noqa: F401  (registers the environments)

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


#: The clock of every figure: this process's CPU time, s. On a machine shared with other work the
#: wall clock also counts the time the process waits for a core, which is not the code's cost.
CLOCK = time.process_time
#: Replays of MuJoCo's floor per run (its fastest is the floor: the one least disturbed by others).
FLOOR_REPEATS = 3
#: The engines' labels in the table (``mujoco``: the compiled step).
ENGINE_LABELS = {"mujoco": "mujoco (compiled step)", "mujoco-python": "mujoco (Python step)"}
#: The rows: label -> controller (None: bare playback).
SETUPS: dict[str, str | None] = {
    "env, bare playback": None,
    "env + compensator": "torso_compliance",
    "env + dcm stabilizer": "dcm",
}


def env_run(controller: str | None, steps: int, engine: str = "pybullet") -> dict[str, float]:
    """``steps`` zero-action environment steps after reset, timed. ``engine``: ``pybullet``,
    ``mujoco`` (the compiled step, :mod:`h5gym.envs.mujoco_step`) or ``mujoco-python`` (MuJoCo,
    the Python path at every step: the same episode).

    Returns, in s of CPU time (:data:`CLOCK`): ``total`` (the steps; ``wall``: their wall time),
    ``engine`` (inside the engine's steps: PyBullet's
    ``stepSimulation`` calls timed one by one; MuJoCo's floor, :func:`mujoco_floor`), ``run``,
    ``state`` and ``sensing`` (inside the world's methods of those names, the engine's steps
    included in ``run``), ``controller`` (inside the controller's ``command``, its law; 0 bare);
    for MuJoCo also ``replay_identical`` (1.0 when the floor's replay ended in the episode's
    final state, bit for bit).
    """
    python_step = engine == "mujoco-python"
    engine = "mujoco" if python_step else engine
    env = gym.make("H5Walk-v0", controller=controller, engine=engine)
    env.unwrapped.use_compiled_step = not python_step  # type: ignore[attr-defined]
    env.reset(seed=0)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    spent = {"engine": 0.0, "run": 0.0, "state": 0.0, "sensing": 0.0, "controller": 0.0}
    for name in ("run", "state", "sensing"):
        setattr(world, name, _timed(getattr(world, name), spent, name))
    if controller is not None:  # the controller's law: ControlledEnv calls its command per step
        law = env.get_wrapper_attr("controller")
        law.command = _timed(law.command, spent, "controller")
    if engine == "pybullet":
        # An instance attribute wins over BulletClient.__getattr__: the world now calls the timer.
        world.client.stepSimulation = _timed(world.client.stepSimulation, spent, "engine")
    assert env.action_space.shape is not None
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    try:
        start, wall = CLOCK(), time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                raise RuntimeError("the walk ended during the benchmark: use fewer --steps")
        spent["total"] = CLOCK() - start
        spent["wall"] = time.perf_counter() - wall
        if engine == "mujoco":
            spent["engine"], spent["replay_identical"] = mujoco_floor(controller, steps, world)
    finally:
        env.close()
    return spent


def _timed(function: Callable[..., Any], spent: dict[str, float], key: str) -> Callable[..., Any]:
    """``function`` adding its CPU time to ``spent[key]`` (two clock reads, 1 µs a call: under 1 %
    of a MuJoCo control step's time for the three world calls)."""

    def timed(*args: Any) -> Any:
        t0 = CLOCK()
        out = function(*args)
        spent[key] += CLOCK() - t0
        return out

    return timed


def mujoco_floor(controller: str | None, steps: int, timed_world: Any) -> tuple[float, float]:
    """MuJoCo's own time for the same simulated time, s, and whether it replays the episode exactly.

    The same episode again (untimed) records the state before its first ``mj_step`` and the
    controls (``ctrl``, ``xfrc_applied``) of every ``mj_step``; ``mujoco.rollout`` then steps the
    same model through them in C, with no Python between the steps: what the physics alone costs
    (the fastest of ``FLOOR_REPEATS`` replays). Its final state is compared with the timed
    episode's (1.0: bit for bit).
    """
    import mujoco
    from mujoco import rollout

    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    model = timed_world.model
    final = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, timed_world.data, final, full)
    env = gym.make("H5Walk-v0", controller=controller, engine="mujoco")
    # The Python path, whose world.run calls mujoco.mj_step (the compiled step calls MuJoCo's C
    # function itself): the same episode, bit for bit, which the final states' comparison checks.
    env.unwrapped.use_compiled_step = False  # type: ignore[attr-defined]
    env.reset(seed=0)
    record: dict[str, Any] = {"ctrl": [], "xfrc": []}
    mj_step = mujoco.mj_step

    def recording_step(m: Any, d: Any) -> None:
        if not record["ctrl"]:
            record["initial"] = np.empty(mujoco.mj_stateSize(m, full))
            mujoco.mj_getState(m, d, record["initial"], full)
            record["warmstart"] = d.qacc_warmstart.copy()
        record["ctrl"].append(d.ctrl.copy())
        record["xfrc"].append(d.xfrc_applied.ravel().copy())
        mj_step(m, d)

    mujoco.mj_step = recording_step  # MujocoWorld.run looks it up at each call
    assert env.action_space.shape is not None
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    try:
        for _ in range(steps):
            env.step(action)
    finally:
        mujoco.mj_step = mj_step
        env.close()
    control = np.c_[np.array(record["ctrl"]), np.array(record["xfrc"])][None]
    spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    data = mujoco.MjData(model)
    elapsed = []
    for _ in range(FLOOR_REPEATS):
        start = CLOCK()
        states, _ = rollout.rollout(
            model,
            data,
            record["initial"][None],
            control,
            control_spec=spec,
            initial_warmstart=record["warmstart"][None],
        )
        elapsed.append(CLOCK() - start)
    return min(elapsed), float(np.array_equal(states[0, -1], final))


def step_pieces(warm_steps: int = 300, number: int = 2000, repeat: int = 7) -> dict[str, float]:
    """The compiled MuJoCo step's Python, piece by piece, µs of CPU time per step: ``timeit``
    minima over ``repeat`` runs of ``number`` calls at a fixed state of the bare walk (after
    ``warm_steps`` zero-action steps); no piece steps the world. The wrappers' and the hook's
    costs are the step's time with the call below them made a constant-returning stub, less that
    stub's own call.
    """
    import timeit

    from h5gym.envs import mujoco_step as ms

    env = gym.make("H5Walk-v0", controller=None, engine="mujoco")
    env.reset(seed=0)
    assert env.action_space.shape is not None
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(warm_steps):
        env.step(zero)
    base: Any = env.unwrapped
    compiled = base._compiled
    data = base.world.data
    result = env.step(zero)

    def best(function: Callable[[], Any]) -> float:
        timer = timeit.Timer(function, timer=CLOCK)
        return min(timer.repeat(repeat=repeat, number=number)) / number * 1e6

    def stub(*args: Any) -> Any:
        return result

    pieces: dict[str, float] = {}
    call = best(lambda: stub(zero))
    base.step = stub  # an instance attribute: the wrappers call it
    pieces["Gymnasium's wrappers (OrderEnforcing, PassiveEnvChecker)"] = best(lambda: env.step(zero)) - call
    del base.step
    compiled.step = stub
    pieces["H5MotionEnv.step up to the compiled step"] = best(lambda: base.step(zero)) - call
    del compiled.step
    contact = data.contact
    nan = np.full(env.action_space.shape, np.nan, dtype=np.float32)
    work, zeros = compiled.work.copy(), np.zeros(2)
    pieces["control_step's call (a NaN action: it returns at once)"] = best(
        lambda: ms.control_step(
            compiled.tables,
            compiled.ints,
            work,
            nan,
            zeros,
            zeros,
            False,
            compiled._no_feet,
            False,
            0,
            zeros,
            0,
            0.0,
        )
    )
    pieces["the contact list's arrays (MuJoCo's bindings)"] = best(
        lambda: (data.contact, contact.geom, contact.frame, contact.pos, contact.efc_address, data.efc_force)
    )
    # The compiled step's own Python: its kernels and info made stubs (their outputs a real step's).
    kernels = ms.control_step, ms.observe_step, compiled.info
    k = base._k
    ms.control_step = lambda *args: (0, False, base.substeps, 0, base.world.time_s)  # type: ignore[assignment]  # 0: OK
    values = (False, 0.01, 1.0, -0.01, -0.001, -0.0, 0.989, 0.7, 100)
    ms.observe_step = lambda *args: values  # type: ignore[assignment]
    compiled.info = lambda *args: result[4]
    try:
        pieces["the compiled step's own Python (checks, push schedule, counters, new arrays)"] = (
            best(lambda: compiled.step(zero))
            - 3 * call
            - pieces["the contact list's arrays (MuJoCo's bindings)"]
        )
    finally:
        ms.control_step, ms.observe_step = kernels[:2]
        del compiled.info
        base._k = k
    obs, info = np.empty(compiled.n_obs, dtype=np.float32), np.empty(compiled.n_info)
    end = min(base._k * base.substeps, base._last_step)
    arrays = (contact.geom, contact.frame, contact.pos, contact.efc_address, data.efc_force)
    pieces["observe_step (call and work: state, sensing, COG, margin, obs, reward)"] = best(
        lambda: ms.observe_step(compiled.tables, compiled.ints, work, *arrays, end, True, obs, info)
    )
    pieces["info: the dict of 27 entries, its views of one array"] = best(
        lambda: compiled.info(info, end, values)
    )
    env.close()
    # With the torso compliance, whose law the compiled step runs in observe_step: the kernel's
    # extra work, the law's info entries and ControlledEnv.step around the environment's step.
    env = gym.make("H5Walk-v0", controller="torso_compliance", engine="mujoco")
    env.reset(seed=0)
    for _ in range(warm_steps):
        result = env.step(zero)
    base, wrapper = env.unwrapped, env.get_wrapper_attr("step").__self__
    compiled, data = base._compiled, base.world.data
    assert compiled.law_name is not None, "the torso compliance's law is not in the compiled step"
    contact = data.contact
    arrays = (contact.geom, contact.frame, contact.pos, contact.efc_address, data.efc_force)
    end = min(base._k * base.substeps, base._last_step)
    on, off = compiled.work.copy(), compiled.work.copy()
    off[len(off) - ms.N_LAW + ms.L_ACTIVE] = 0.0
    law_on = best(lambda: ms.observe_step(compiled.tables, compiled.ints, on, *arrays, end, True, obs, info))
    law_off = best(
        lambda: ms.observe_step(compiled.tables, compiled.ints, off, *arrays, end, True, obs, info)
    )
    pieces["torso compliance: its law in observe_step"] = law_on - law_off
    step_info = dict(result[4])
    views = compiled._law_views

    def entries() -> None:
        step_info["zmp_filtered"] = info[views[0]]
        step_info["zmp_command"] = info[views[1]]
        step_info["compensation_next_m"] = info[views[2]]
        step_info["controller"] = compiled.law_name
        base.compensation_m = info[views[3]]
        compiled.law_ran = True

    pieces["torso compliance: the law's info entries and the next offset"] = best(entries)

    def inner(action: Any) -> Any:
        compiled.law_ran = True
        return result

    wrapped = wrapper.env
    wrapper.env = type("Stub", (), {"step": staticmethod(inner)})()
    try:
        pieces["torso compliance: ControlledEnv.step around the environment's"] = best(
            lambda: wrapper.step(zero)
        ) - best(lambda: inner(zero))
    finally:
        wrapper.env = wrapped
    env.close()
    return pieces


def parallel_run(controller: str | None, steps: int, engine: str, processes: int) -> list[dict[str, float]]:
    """:func:`env_run` in ``processes`` processes at once, one result each."""
    with ProcessPoolExecutor(processes) as pool:
        return list(pool.map(env_run, *zip(*[(controller, steps, engine)] * processes, strict=True)))


def engine_table(args: argparse.Namespace) -> tuple[str, dict]:
    """Both engines side by side, alternating in each repeat: the section's table and the JSON.

    Per engine and controller, one process (medians of ``--repeat`` runs) and, with
    ``--processes N``, N at once (the steps/s summed, the ratios the median of the processes').
    """
    runs: dict[str, list[dict[str, float]]] = {}
    # MuJoCo's Python path beside its compiled step, in the same repeats (the same episodes).
    variants = [
        e for engine in args.engines for e in ((engine, "mujoco-python") if engine == "mujoco" else (engine,))
    ]
    for _ in range(args.repeat):
        for engine in variants:
            for key, controller in SETUPS.items():
                runs.setdefault(f"{engine}, 1: {key}", []).append(env_run(controller, args.steps, engine))
    if args.processes > 1:
        for engine in args.engines:
            for key, controller in SETUPS.items():
                label = f"{engine}, {args.processes}: {key}"
                runs[label] = parallel_run(controller, args.steps, engine, args.processes)
    rows, summary = [], {}
    pybullet_rate: dict[tuple[str, str], float] = {}
    for label, values in runs.items():
        head, key = label.split(": ", 1)
        engine, processes = head.split(", ")

        def median(f: Callable[[dict[str, float]], float], values: list[dict[str, float]] = values) -> float:
            return float(np.median([f(v) for v in values]))

        # One process: the median run; N processes: their summed rates, their median ratios.
        count = 1 if processes == "1" else len(values)
        rate = count * median(lambda v: args.steps / v["total"])
        wall_rate = count * median(lambda v: args.steps / v["wall"])
        engine_rate = count * median(lambda v: args.steps / v["engine"])
        ratio = median(lambda v: v["total"] / v["engine"])
        world = median(lambda v: (v["run"] + v["state"] + v["sensing"]) / v["engine"])
        per_step = {
            name: median(lambda v, name=name: v[name] / args.steps * 1e6)  # type: ignore[misc]
            for name in ("total", "engine", "run", "state", "sensing")
        }
        world_us = per_step["run"] + per_step["state"] + per_step["sensing"]
        compiled = engine == "mujoco" and per_step["run"] == 0.0  # the world's methods not called
        if engine == "pybullet":
            pybullet_rate[(processes, key)] = rate
        x_pybullet = rate / pybullet_rate[(processes, key)] if (processes, key) in pybullet_rate else None
        summary[label] = {
            "env_steps_per_s": rate,
            "env_steps_per_wall_s": wall_rate,
            "engine_steps_per_s": engine_rate,
            "ratio_env_to_engine": ratio,
            "ratio_world_to_engine": world,
            "x_pybullet": x_pybullet,
            "us_per_step": per_step,
            "replay_identical": all(v.get("replay_identical", 1.0) == 1.0 for v in values),
        }
        split = (
            (per_step["engine"], None, per_step["total"] - per_step["engine"])
            if compiled
            else (per_step["engine"], world_us - per_step["engine"], per_step["total"] - world_us)
        )
        rows.append(
            [
                ENGINE_LABELS.get(engine, engine),
                key.removeprefix("env").strip(", +") or "bare",
                processes,
                round(engine_rate, 1),
                round(rate, 1),
                round(wall_rate, 1),
                round(rate / 200.0 / count, 2),
                f"{x_pybullet:.2f}" if x_pybullet is not None else "",
                round(ratio, 3 if engine.startswith("mujoco") else 2),
                "" if compiled else round(world, 2),
                " / ".join("-" if us is None else f"{us:.0f}" for us in split),
            ]
        )
    header = [
        "engine",
        "controller",
        "processes",
        "engine alone, control steps per CPU s",
        "env, control steps per CPU s",
        "env, control steps per wall-clock s",
        "x real time (per process)",
        "x PyBullet env",
        "env / engine time",
        "world / engine time",
        "CPU µs per control step: engine / world's own / env's own",
    ]
    identical = all(row["replay_identical"] for row in summary.values())
    return table(header, rows), {"runs_s": runs, "median": summary, "replay_identical": identical}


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
    load = os.getloadavg()[0]
    runs: dict[str, list[dict[str, float]]] = {key: [] for key in SETUPS}
    for _ in range(args.repeat):
        for key, controller in SETUPS.items():
            runs[key].append(env_run(controller, args.steps))
    load = max(load, os.getloadavg()[0])
    rows, summary = [], {}
    for key, values in runs.items():
        total = float(np.median([v["total"] for v in values]))
        inside = float(np.median([v["engine"] for v in values]))
        ratios = [v["total"] / v["engine"] for v in values]
        ratio = float(np.median(ratios))
        # CPU µs per control step: the engine, the world's own Python (run, state, sensing less
        # the engine), the environment's own (the rest of env.step: leg IK, observation, info,
        # the wrapper) and the controller's law (its command).
        us = {
            name: float(np.median([f(v) / args.steps * 1e6 for v in values]))
            for name, f in (
                ("engine", lambda v: v["engine"]),
                ("world", lambda v: v["run"] + v["state"] + v["sensing"] - v["engine"]),
                ("env", lambda v: v["total"] - v["run"] - v["state"] - v["sensing"] - v["controller"]),
                ("controller", lambda v: v["controller"]),
            )
        }
        summary[key] = {"env_steps_per_s": args.steps / total, "bare_steps_per_s": args.steps / inside}
        summary[key].update(ratio=ratio, ratio_min=min(ratios), ratio_max=max(ratios), us_per_step=us)
        rows.append(
            [
                key,
                round(args.steps / inside, 1),
                round(args.steps / total, 1),
                round(args.steps / total / 200.0, 2),
                round(ratio, 3),
                f"{min(ratios):.3f}-{max(ratios):.3f}",
                " / ".join(f"{us[name]:.0f}" for name in ("engine", "world", "env", "controller")),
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
            "CPU µs per control step: engine / world's own / env's own / controller",
        ],
        rows,
    )
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "machine": machine(),
                "load_average": load,
                "steps": args.steps,
                "runs_s": runs,
                "median": summary,
            },
            indent=1,
        )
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
                    f"on {machine()} (load average up to {load:.1f} during the run): H5Walk-v0, "
                    "1 kHz physics, 200 Hz control (5 physics steps per env step), zero action, "
                    "medians of the repeats, the process's CPU time. 'stepSimulation alone' is "
                    "the time of the episode's own `stepSimulation` calls, timed one by one: the "
                    "same states, contacts and all, without the environment around them. The "
                    "last column splits a control step: the engine, the world's own Python "
                    "(`run`, `state`, `sensing` less the engine: the servo's joint-state queries, "
                    "PD law and motor calls, the state, the sole sensing), the environment's "
                    "own (the rest of `env.step`: leg IK, observation, `info`, the controller's "
                    "wrapper) and the controller's law (its `command`, timed per call).",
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
    pieces_text = ""
    if "mujoco" in args.engines:
        data["compiled_step_pieces_us"] = pieces = step_pieces()
        bare = {name: us for name, us in pieces.items() if not name.startswith("torso compliance")}
        pieces_text = table(
            ["the compiled MuJoCo step's Python, per control step", "CPU µs"],
            [
                *([name, f"{us:.2f}"] for name, us in pieces.items()),
                ["sum in bare playback", f"{sum(bare.values()):.2f}"],
                ["sum with the torso compliance", f"{sum(pieces.values()):.2f}"],
            ],
        )
    load = max(load, os.getloadavg()[0])
    print(text, pieces_text, sep="\n\n")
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
                    "during the run; every figure but the wall-clock column is the process's CPU "
                    "time, which does not count the waits for a core): H5Walk-v0, 1 kHz physics, "
                    "200 Hz control, zero action, medians of the repeats (the engines alternate "
                    "within each repeat). "
                    "'Engine alone': PyBullet's own `stepSimulation` calls of the episode, timed "
                    "one by one; MuJoCo's floor, `mj_step` on the same model for the same "
                    "simulated time (the episode's controls replayed by `mujoco.rollout` in C, no "
                    "Python between the steps; it ends in the episode's final state bit for bit: "
                    f"{'yes' if data['replay_identical'] else 'NO'}). 'World': the world's `run` "
                    "(servo, push, the steps), `state` and `sensing`; 'env's own': the rest of "
                    "`env.step` (the leg IK, the observation and `info`, the controller). "
                    "MuJoCo runs twice per repeat: its compiled step (`h5gym.envs.mujoco_step`, "
                    "the default: the world's methods are not called, '-') and its Python path "
                    "(`use_compiled_step = False`), the same episodes but for rounding (the "
                    "compiled step's whole-body COG is not Pinocchio's order of operations). "
                    "N processes: steps/s summed, ratios the median of the processes'.",
                    "",
                    text,
                    *(
                        [
                            "",
                            "The compiled step's Python piece by piece (`step_pieces`: `timeit` minima "
                            "of each piece at a fixed state of the bare walk, CPU time; none steps the "
                            "world):",
                            "",
                            pieces_text,
                        ]
                        if pieces_text
                        else []
                    ),
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
