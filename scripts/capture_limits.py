"""The LIPM capture limits of the walk's benchmark pushes: no step, one step, walking on; the plan's
step, a foothold moved within the online controller's bound, and the step re-timed and re-placed
within the legs' reach (:func:`h5gym.eval.push.step_capture_limits`). Figures of the plan, no
engine stepped: the pushes are those ``scripts/benchmark.py --max-push`` plays on each seed (their
time and direction drawn from the seed).

    python scripts/capture_limits.py [--seeds 0 1 2 3 4 5 6 7] [--min-swing 0.2 0.3 0.4]
        [--motion walk|FILE] [--out out/capture_limits.json]

Prints a table per seed (N·s) and the means; writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table

from h5gym.controllers import OnlineGains
from h5gym.envs import GENERIC_ENV
from h5gym.eval import capture_point_limit, setup_env
from h5gym.eval.push import MIN_SWING_S, step_capture_limits

COLUMNS = (
    ("capture_limit_Ns", "J_max"),
    ("one_step_limit_Ns", "one-step"),
    ("step_limit_Ns", "one-step moved"),
    ("walk_limit_Ns", "walk-on"),
    ("walk_step_limit_Ns", "walk-on moved"),
)


def limits(seed: int, min_swings: list[float], motion: str = "walk") -> dict[str, float]:
    """The limits of the push on ``seed`` of ``motion`` (the built-in walk, or a walk's motion
    file), re-timed for each minimum swing time (s)."""

    def make(kwargs: Mapping[str, Any]) -> Any:
        if motion == "walk":
            return setup_env("open_loop", "H5Walk-v0", kwargs, "")
        return setup_env("open_loop", GENERIC_ENV, {"motion": motion, **kwargs}, "")

    row = capture_point_limit(make, seed)
    env = make({})
    try:
        plan = env.unwrapped.plan
    finally:
        env.close()
    angle = row["push_angle_rad"]
    gains = OnlineGains()
    for t_min in min_swings:
        if t_min == MIN_SWING_S:
            continue
        timed = step_capture_limits(
            plan,
            row["push_time_s"],
            (math.cos(angle), math.sin(angle)),
            max_shift_m=gains.max_step_shift_m,
            min_width_m=gains.min_step_width_m,
            min_swing_s=t_min,
        )
        for key in ("timed_step_limit_Ns", "timed_walk_limit_Ns", "timed_touchdown_in_s"):
            row[f"{key}@{t_min:g}"] = timed[key]
    for key in ("timed_step_limit_Ns", "timed_walk_limit_Ns", "timed_touchdown_in_s"):
        row[f"{key}@{MIN_SWING_S:g}"] = row[key]
    return {"seed": seed, **row}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    parser.add_argument("--min-swing", type=float, nargs="+", default=[MIN_SWING_S], help="s")
    parser.add_argument("--motion", default="walk", help="the built-in walk or a walk's motion file")
    parser.add_argument("--out", type=Path, default=Path("out/capture_limits.json"))
    args = parser.parse_args()
    rows = [limits(seed, args.min_swing, args.motion) for seed in args.seeds]
    header = ["seed", "push t s", "angle °", *(label for _, label in COLUMNS)]
    for t_min in args.min_swing:
        header += [f"re-timed one-step ({t_min:g} s)", f"re-timed walk-on ({t_min:g} s)", "touchdown in s"]
    keys = [k for k, _ in COLUMNS] + [
        f"{k}@{t:g}" for t in args.min_swing for k in ("timed_step_limit_Ns", "timed_walk_limit_Ns")
    ]

    def cells(row: dict[str, float]) -> list[str]:
        out = [f"{row[k]:.1f}" for k, _ in COLUMNS]
        for t in args.min_swing:
            out += [
                f"{row[f'{k}@{t:g}']:.{2 if 'touchdown' in k else 1}f}"
                for k in ("timed_step_limit_Ns", "timed_walk_limit_Ns", "timed_touchdown_in_s")
            ]
        return out

    body: list[Sequence[object]] = [
        [r["seed"], f"{r['push_time_s']:.2f}", f"{math.degrees(r['push_angle_rad']):.0f}", *cells(r)]
        for r in rows
    ]
    mean = {k: float(np.mean([r[k] for r in rows])) for k in keys}
    body.append(
        ["**mean**", "", "", *(f"**{mean[k]:.1f}**" for k, _ in COLUMNS)]
        + [
            f"**{mean[f'{k}@{t:g}']:.1f}**" if "touchdown" not in k else ""
            for t in args.min_swing
            for k in ("timed_step_limit_Ns", "timed_walk_limit_Ns", "timed_touchdown_in_s")
        ]
    )
    print(f"`python scripts/capture_limits.py` on {machine()}; {args.motion}, N·s\n")
    print(table(header, body))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"rows": rows, "mean": mean}, indent=1))


if __name__ == "__main__":
    main()
