"""Benchmark: PPO training steps per second with each physics engine.

``--suite residual`` (the default): the residual's training as ``scripts/train_residual.py``
builds it (:mod:`h5gym.rl.training`: the residual environment of ``H5Walk-v0`` over the torso
compliance, ``VecNormalize``, the same PPO and hyperparameters, CPU), with ``engine=`` each
engine, one environment in this process and N in subprocesses.

``--suite vector``: the same PPO and hyperparameters on the walk (``H5Walk-v0``), bare
(``--controller none``, the default) or over the torso compliance (``--controller
torso_compliance``, the residual's base; the vectorised MuJoCo environment runs no other
controller), side by side in one run: the single PyBullet and the single MuJoCo environment
(SB3's ``DummyVecEnv`` in this process) and the vectorised MuJoCo environment of N worlds
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point", engine="mujoco")`` through
:class:`~h5gym.rl.sb3_vector.SB3VecEnv` and ``VecMonitor``), each under ``VecNormalize``.

Per run, the floor is the same vectorised environment stepped with zero actions for the same
number of steps, in the same minutes, without the learner: the PPO steps/s over it shows what the
learner costs, and the rollouts' share (collecting, the policy's forward passes included) against
the updates (the gradient epochs).

    python scripts/bench_ppo.py [--steps 8192] [--n-envs 1 2] [--out out/bench_ppo.json]
    python scripts/bench_ppo.py --suite vector [--steps 16384] [--vector-envs 8 16]
    python scripts/bench_ppo.py --suite vector --controller torso_compliance

Needs the ``rl`` extra (``make setup-rl``) and, for MuJoCo, ``make setup-mujoco``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
#: The environment of the vector suite.
WALK_ID = "H5Walk-v0"
#: The vector suite's ``--controller`` choices -> the environments' ``controller``.
VECTOR_CONTROLLERS = {"none": None, "torso_compliance": "torso_compliance"}


def ppo_run(engine: str, n_envs: int, steps: int, seed: int = 0) -> dict[str, float]:
    """One PPO run of the residual's training, ``steps`` environment steps, and its floor
    (:func:`measure`)."""
    from h5gym.rl.training import Hyperparameters, TrainingRun, make_vec_env

    with tempfile.TemporaryDirectory() as tmp:
        hyper = Hyperparameters(n_envs=n_envs, n_steps=max(256, 2048 // n_envs))
        run = TrainingRun(
            env_id="H5Walk-v0",
            env_kwargs={"engine": engine},
            randomization=None,
            out=Path(tmp),
            work=Path(tmp),
            timesteps=steps,
            seed=seed,
            hyper=hyper,
            progress_bar=False,
        )
        return measure(run, lambda: make_vec_env(run, n_envs, seed), n_envs, steps)


def walk_run(
    kind: str, n_envs: int, steps: int, seed: int = 0, controller: str | None = None
) -> dict[str, float]:
    """One PPO run on the walk with ``controller`` (None: bare playback), ``steps`` environment
    steps, and its floor (:func:`measure`): ``kind`` ``"pybullet"`` or ``"mujoco"``, ``n_envs``
    single environments in a ``DummyVecEnv``; ``"vector"``, the vectorised MuJoCo environment of
    ``n_envs`` worlds through ``SB3VecEnv``."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

    from h5gym.rl.sb3_vector import SB3VecEnv
    from h5gym.rl.training import Hyperparameters, TrainingRun

    def make() -> VecEnv:
        venv: VecEnv
        if kind == "vector":
            vector = gym.make_vec(
                WALK_ID,
                num_envs=n_envs,
                vectorization_mode="vector_entry_point",
                engine="mujoco",
                controller=controller,
            )
            venv = VecMonitor(SB3VecEnv(vector))
        else:
            factories = [
                lambda: Monitor(gym.make(WALK_ID, engine=kind, controller=controller)) for _ in range(n_envs)
            ]
            venv = DummyVecEnv(factories)  # type: ignore[arg-type]
        venv.seed(seed)
        return venv

    with tempfile.TemporaryDirectory() as tmp:
        run = TrainingRun(
            env_id=WALK_ID,
            env_kwargs={"controller": controller},
            randomization=None,
            out=Path(tmp),
            work=Path(tmp),
            timesteps=steps,
            seed=seed,
            hyper=Hyperparameters(n_envs=n_envs, n_steps=max(128, 2048 // n_envs)),
            progress_bar=False,
        )
        return measure(run, make, n_envs, steps)


def measure(run: Any, make_venv: Any, n_envs: int, steps: int) -> dict[str, float]:
    """PPO of ``run`` for ``steps`` environment steps on ``make_venv()`` under ``VecNormalize``,
    then the zero-action floor on a fresh one.

    Returns, in s of wall-clock time: ``learn`` (``model.learn``), ``rollouts`` (inside its
    rollouts), ``floor`` (the same number of zero-action steps of a fresh vectorised environment);
    ``learn_cpu`` and ``floor_cpu``, the same in CPU time of this process and the environments'
    workers; the steps done.
    """
    import numpy as np
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from h5gym.rl.training import build_model

    class RolloutClock(BaseCallback):
        """Wall time inside the rollouts (collection) of a run, s."""

        def __init__(self) -> None:
            super().__init__()
            self.spent = 0.0
            self._start = 0.0

        def _on_rollout_start(self) -> None:
            self._start = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.spent += time.perf_counter() - self._start

        def _on_step(self) -> bool:
            return True

    norm_reward = run.hyper.norm_reward
    venv = VecNormalize(make_venv(), norm_reward=norm_reward)
    model = build_model(run, venv)
    model.verbose = 0
    clock = RolloutClock()
    start, cpu = time.perf_counter(), cpu_time() + workers_cpu_time(venv)
    model.learn(total_timesteps=steps, callback=clock)
    learn = time.perf_counter() - start
    learn_cpu = cpu_time() + workers_cpu_time(venv) - cpu
    done = int(model.num_timesteps)
    venv.close()
    floor_env = VecNormalize(make_venv(), norm_reward=norm_reward)
    floor_env.reset()
    action_shape = floor_env.action_space.shape
    assert action_shape is not None, "the env's action space is a Box"
    zero = np.zeros((n_envs, *action_shape), dtype=np.float32)
    start, cpu = time.perf_counter(), cpu_time() + workers_cpu_time(floor_env)
    for _ in range(done // n_envs):
        floor_env.step(zero)
    floor = time.perf_counter() - start
    floor_cpu = cpu_time() + workers_cpu_time(floor_env) - cpu
    floor_env.close()
    return {
        "learn": learn,
        "learn_cpu": learn_cpu,
        "rollouts": clock.spent,
        "floor": floor,
        "floor_cpu": floor_cpu,
        "steps": float(done),
    }


def cpu_time() -> float:
    """CPU time of this process, s."""
    return time.process_time()


def workers_cpu_time(venv: Any) -> float:
    """CPU time of a ``SubprocVecEnv``'s worker processes so far (Linux ``/proc``), s; 0 for
    environments in this process. The workers are the forkserver's children, not this process's,
    so ``getrusage(RUSAGE_CHILDREN)`` would not see them."""
    while hasattr(venv, "venv"):
        venv = venv.venv
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for process in getattr(venv, "processes", []):
        fields = Path(f"/proc/{process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
    return total


def publish(
    args: argparse.Namespace,
    load: float,
    text: str,
    figures: dict[str, Any],
    section: tuple[str, str],
    setup: str,
) -> int:
    """Print a suite's table, write its JSON (``--out``, else ``out/<section>.json``: the machine,
    the load, torch's threads and ``figures``) and, unless ``--no-doc``, its docs/benchmarks.md
    section ``section`` = (name, heading), the command, machine and load before ``setup``."""
    name, heading = section
    print(text)
    out = Path(args.out or f"out/{name}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"machine": machine(), "load_average": load, "threads": args.threads, **figures}, indent=1)
    )
    if not args.no_doc:
        command = " ".join(["python scripts/bench_ppo.py", *sys.argv[1:]])
        intro = f"`{command}` on {machine()} (load average up to {load:.1f} during the run), {setup}"
        update_section(DOC, name, "\n".join([f"### {heading}", "", intro, "", text]))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=8192, help="PPO environment steps per run")
    ap.add_argument("--n-envs", type=int, nargs="+", default=[1, 2], help="environments per run")
    ap.add_argument("--engines", nargs="+", choices=["pybullet", "mujoco"], default=["pybullet", "mujoco"])
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1: a shared machine)")
    ap.add_argument(
        "--suite", choices=["residual", "vector"], default="residual", help="see the module docstring"
    )
    ap.add_argument(
        "--vector-envs",
        type=int,
        nargs="+",
        default=[8, 16],
        help="vector suite: worlds of the vectorised env",
    )
    ap.add_argument("--repeat", type=int, default=1, help="vector suite: runs per configuration (medians)")
    ap.add_argument(
        "--controller",
        choices=sorted(VECTOR_CONTROLLERS),
        default="none",
        help="vector suite: the environments' controller (none: bare playback)",
    )
    ap.add_argument("--out", default=None, help="JSON (default out/bench_ppo.json, out/bench_ppo_vec.json)")
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args()
    if args.suite == "vector":
        args.engines = ["pybullet", "mujoco"]
    try:
        import stable_baselines3  # noqa: F401
        import torch
    except ImportError:
        print("bench_ppo needs the rl extra: run `make setup-rl`", file=sys.stderr)
        return 2
    from h5gym.sim import engine_available

    missing = [e for e in args.engines if not engine_available(e)]
    if missing:
        print(f"engine {missing[0]} needs its extra: run `make setup-{missing[0]}`", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    load = os.getloadavg()[0]
    if args.suite == "vector":
        return vector_suite(args, load)
    results: dict[str, dict[str, float]] = {}
    for n_envs in args.n_envs:
        for engine in args.engines:
            results[f"{engine}, {n_envs}"] = ppo_run(engine, n_envs, args.steps)
    load = max(load, os.getloadavg()[0])
    rows: list[list[Any]] = []
    pybullet: dict[int, float] = {}
    for label, r in results.items():
        engine, n = label.split(", ")
        rate = r["steps"] / r["learn"]
        if engine == "pybullet":
            pybullet[int(n)] = rate
        r["ppo_steps_per_s"] = rate
        r["ppo_steps_per_cpu_s"] = r["steps"] / r["learn_cpu"]
        r["floor_steps_per_s"] = r["steps"] / r["floor"]
        r["x_pybullet"] = rate / pybullet[int(n)] if int(n) in pybullet else float("nan")
        rows.append(
            [
                engine,
                n,
                int(r["steps"]),
                round(r["floor_steps_per_s"], 1),
                round(rate, 1),
                round(r["ppo_steps_per_cpu_s"], 1),
                f"{r['x_pybullet']:.2f}" if int(n) in pybullet else "",
                round(r["learn"] / r["floor"], 2),
                round(r["learn_cpu"] / r["floor_cpu"], 2),
                f"{r['rollouts'] / r['learn']:.0%}",
            ]
        )
    header = [
        "engine",
        "envs",
        "PPO steps",
        "envs alone (zero action), steps/s",
        "PPO, steps/s",
        "PPO, steps per CPU s",
        "x PyBullet (steps/s)",
        "PPO / envs alone, wall time",
        "PPO / envs alone, CPU time",
        "rollouts' share of PPO wall time",
    ]
    return publish(
        args,
        load,
        table(header, rows),
        {"runs": results},
        ("bench_ppo", "PPO training speed with each engine"),
        f"torch on {args.threads} thread(s): the residual's PPO of "
        "`scripts/train_residual.py` (H5Walk-v0 over the torso compliance, "
        "VecNormalize, 64-64 MLP, 10 epochs, batch 256, 2048 steps per rollout over "
        "all environments), N environments in subprocesses when N > 1. 'Envs alone': "
        "the same vectorised environments stepped with zero actions for as many steps, "
        "right after the run, no learner. Steps/s are wall-clock; CPU s count this "
        "process and the environments' subprocesses.",
    )


def vector_suite(args: argparse.Namespace, load: float) -> int:
    """The walk's PPO (bare, or over ``--controller``) on the single PyBullet and MuJoCo
    environments and the vectorised MuJoCo one, side by side (the configurations alternate within
    each repeat; medians)."""
    import numpy as np

    controller = VECTOR_CONTROLLERS[args.controller]

    configs = [("pybullet", 1), ("mujoco", 1), *(("vector", n) for n in args.vector_envs)]
    runs: dict[str, list[dict[str, float]]] = {f"{kind}, {n}": [] for kind, n in configs}
    for _ in range(args.repeat):
        for kind, n in configs:
            runs[f"{kind}, {n}"].append(walk_run(kind, n, args.steps, controller=controller))
            load = max(load, os.getloadavg()[0])
    med: dict[str, dict[str, float]] = {}
    for label, rs in runs.items():
        m = {key: float(np.median([r[key] for r in rs])) for key in rs[0]}
        m["ppo_steps_per_s"] = float(np.median([r["steps"] / r["learn"] for r in rs]))
        m["ppo_steps_per_cpu_s"] = float(np.median([r["steps"] / r["learn_cpu"] for r in rs]))
        m["floor_steps_per_s"] = float(np.median([r["steps"] / r["floor"] for r in rs]))
        m["floor_steps_per_cpu_s"] = float(np.median([r["steps"] / r["floor_cpu"] for r in rs]))
        m["ppo_over_floor_cpu"] = float(np.median([r["learn_cpu"] / r["floor_cpu"] for r in rs]))
        m["rollouts_share"] = float(np.median([r["rollouts"] / r["learn"] for r in rs]))
        med[label] = m
    pybullet, mujoco = med["pybullet, 1"], med["mujoco, 1"]
    rows: list[list[Any]] = []
    names = {"pybullet": "PyBullet single env", "mujoco": "MuJoCo single env", "vector": "MuJoCo vector env"}
    for label, m in med.items():
        kind, n = label.split(", ")
        m["x_pybullet_cpu"] = m["ppo_steps_per_cpu_s"] / pybullet["ppo_steps_per_cpu_s"]
        m["x_mujoco_cpu"] = m["ppo_steps_per_cpu_s"] / mujoco["ppo_steps_per_cpu_s"]
        m["x_pybullet_wall"] = m["ppo_steps_per_s"] / pybullet["ppo_steps_per_s"]
        rows.append(
            [
                names[kind],
                n,
                int(m["steps"]),
                round(m["floor_steps_per_cpu_s"], 1),
                round(m["ppo_steps_per_cpu_s"], 1),
                round(m["ppo_steps_per_s"], 1),
                f"{m['x_pybullet_cpu']:.2f}",
                f"{m['x_mujoco_cpu']:.2f}",
                f"{m['x_pybullet_wall']:.2f}",
                round(m["ppo_over_floor_cpu"], 2),
                f"{m['rollouts_share']:.0%}",
            ]
        )
    header = [
        "environment",
        "envs / worlds",
        "PPO steps",
        "envs alone (zero action), steps per CPU s",
        "PPO, steps per CPU s",
        "PPO, steps/s (wall)",
        "PPO x PyBullet (CPU)",
        "PPO x MuJoCo single (CPU)",
        "PPO x PyBullet (wall)",
        "PPO / envs alone, CPU time",
        "rollouts' share of PPO wall time",
    ]
    bare = controller is None
    section = (
        ("bench_ppo_vec", "PPO on the vectorised MuJoCo environment")
        if bare
        else (
            f"bench_ppo_vec_{args.controller}",
            f"PPO on the vectorised MuJoCo environment, over the {args.controller.replace('_', ' ')}",
        )
    )
    walk = (
        "the bare walk (`H5Walk-v0`, `controller=None`)"
        if bare
        else (
            f"the walk over the {args.controller.replace('_', ' ')} (`H5Walk-v0`, "
            f"`controller=\"{controller}\"`, the motion file's gains; the residual's base)"
        )
    )
    return publish(
        args,
        load,
        table(header, rows),
        {"controller": args.controller, "runs": runs, "median": med},
        section,
        f"torch on {args.threads} thread(s), medians of {args.repeat} run(s) per "
        f"configuration (alternating): PPO on {walk}, VecNormalize, 64-64 MLP, 10 epochs, "
        "batch 256, 2048 steps per rollout over all environments, all in this process: the single "
        "environments in SB3's `DummyVecEnv`, the vectorised MuJoCo environment "
        '(`gymnasium.make_vec(..., vectorization_mode="vector_entry_point", engine="mujoco")`) '
        "through `h5gym.rl.sb3_vector.SB3VecEnv` and `VecMonitor`. 'Envs alone': the "
        "same vectorised environments stepped with zero actions for as many steps right "
        "after each run, no learner. The ratios are of steps per CPU second of this "
        "process (all the work is in it).",
    )


if __name__ == "__main__":
    raise SystemExit(main())
