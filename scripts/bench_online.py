"""Benchmark: the online controller's replan cost, in milliseconds and in full-model RNEA passes, and
the environment's speed with it beside the other controllers.

1. **Replan cost.** For every built-in motion, horizons of ``--horizon`` s starting at random times,
   from random measured COG deviations (position ±1 cm, velocity ±0.1 m/s per axis), are
   re-equilibrated by :func:`h5gym.equilibrium.horizon.reequilibrate_horizon` (the multibody ZMP
   evaluator built for each, as the controller does). The floor, measured in the same process, is
   one pass of Pinocchio's batched RNEA on the full model over the horizon's samples
   (``scripts/_rnea_floor.py``).
2. **Environment speed.** The walk at zero action, ``--steps`` control steps, bare, with the DCM
   stabilizer and with ``controller="online"``: control steps/s, × real time, and the online
   controller's cost per step over the DCM's.

    python scripts/bench_online.py [--horizon 1.6] [--replans 40] [--steps 1000] [--out out/bench_online.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section
from _rnea_floor import rnea_pass_s

from h5gym.envs import make_env
from h5gym.envs.plan import load_plan
from h5gym.equilibrium.horizon import reequilibrate_horizon

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
MOTIONS = ("walk", "step_down", "squat", "stand_up_arms")


def replan_costs(motion: str, horizon_s: float, replans: int, seed: int) -> dict[str, float]:
    """Median replan time, its RNEA-pass ratio, iterations and errors over random horizons."""
    plan = load_plan(motion)
    n = round(horizon_s / plan.traj.dt) + 1
    rng = np.random.default_rng(seed)
    times, ratios, iterations, before, after = [], [], [], [], []
    for _ in range(replans):
        i0 = int(rng.integers(0, len(plan.t) - n))
        seg = plan.wbt.at(np.arange(i0, i0 + n))
        s = slice(i0, i0 + n)
        e0, v0 = rng.uniform(-0.01, 0.01, 2), rng.uniform(-0.1, 0.1, 2)
        start = time.perf_counter()
        out = reequilibrate_horizon(
            seg, plan.k_cog[s], plan.cog_height[s], e0, v0, zmp_residual=plan.zmp_residual[s]
        )
        elapsed = time.perf_counter() - start
        floor = rnea_pass_s(plan.robot, seg.configurations(out.torso_pos), seg.dt, repeat=5)
        times.append(elapsed)
        ratios.append(elapsed / floor)
        iterations.append(out.iterations)
        before.append(out.error_before_mm)
        after.append(out.error_after_mm)
    return {
        "replan_ms": statistics.median(times) * 1e3,
        "replan_ms_max": max(times) * 1e3,
        "rnea_passes": statistics.median(ratios),
        "iterations_mean": float(np.mean(iterations)),
        "error_before_mm": statistics.median(before),
        "error_after_mm": statistics.median(after),
        "error_after_max_mm": max(after),
    }


def env_speed(controller: str | None, steps: int) -> dict[str, float]:
    """Control steps/s of the walk at zero action with a controller (None: bare)."""
    env = make_env("walk", controller=controller)
    env.reset(seed=0)
    zero = np.zeros_like(env.action_space.sample())
    start = time.perf_counter()
    done = 0
    while done < steps:
        _, _, terminated, truncated, _ = env.step(zero)
        done += 1
        if terminated or truncated:
            env.reset(seed=0)
    elapsed = time.perf_counter() - start
    env.close()
    control_hz = 200.0
    return {
        "steps_per_s": steps / elapsed,
        "real_time": steps / elapsed / control_hz,
        "ms_per_step": elapsed / steps * 1e3,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--horizon", type=float, default=1.6, help="horizon H, s")
    parser.add_argument("--replans", type=int, default=40, help="random horizons per motion")
    parser.add_argument("--steps", type=int, default=1000, help="control steps per environment row")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/bench_online.json"))
    parser.add_argument("--no-doc", action="store_true", help="do not update docs/benchmarks.md")
    args = parser.parse_args()
    costs = {m: replan_costs(m, args.horizon, args.replans, args.seed) for m in MOTIONS}
    speed = {
        name: env_speed(ctrl, args.steps)
        for name, ctrl in (("bare", None), ("dcm", "dcm"), ("online", "online"))
    }
    rows = [
        [
            m,
            f"{c['replan_ms']:.2f}",
            f"{c['replan_ms_max']:.1f}",
            f"{c['rnea_passes']:.1f}",
            f"{c['iterations_mean']:.2f}",
            f"{c['error_before_mm']:.2f}",
            f"{c['error_after_mm']:.2f} (max {c['error_after_max_mm']:.2f})",
        ]
        for m, c in costs.items()
    ]
    header = [
        "motion",
        "replan ms (median)",
        "max ms",
        "RNEA passes",
        "iterations",
        "E linear mm",
        "E after mm",
    ]
    extra = speed["online"]["ms_per_step"] - speed["dcm"]["ms_per_step"]
    speed_rows = [
        [k, f"{v['steps_per_s']:.0f}", f"{v['real_time']:.2f}", f"{v['ms_per_step']:.2f}"]
        for k, v in speed.items()
    ]
    text = (
        f"`python scripts/bench_online.py --horizon {args.horizon} --replans {args.replans} "
        f"--steps {args.steps}` on {machine()}.\n\nReplans of a {args.horizon} s horizon from random "
        f"measured states (±1 cm, ±0.1 m/s), one thread:\n\n{table(header, rows)}\n\n"
        f"The walk at zero action, {args.steps} control steps:\n\n"
        f"{table(['controller', 'steps/s', '× real time', 'ms per step'], speed_rows)}\n\n"
        f"The online controller (10 Hz replans) costs {extra:.2f} ms per control step more than the DCM "
        f"stabilizer it runs on."
    )
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": machine(), "replans": costs, "env": speed}, indent=2))
    if not args.no_doc:
        update_section(DOC, "bench-online", text)


if __name__ == "__main__":
    main()
