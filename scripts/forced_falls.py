"""Falls no foothold-keeping controller can avoid: every push episode of the benchmark against the
plan's LIPM capture limits (no step, one step and walking on, the plan's own footholds; the
0.1 s push's equivalent impulse), with and without what a hip strategy adds
(:mod:`h5gym.eval.forced`). Figures of the plan, no engine stepped.

With ``--episodes`` (a benchmark's ``OUT/episodes.jsonl``), also each controller's falls beside
the bound, how far above the limit the controllers survived, and the falls under pushes the bound
says are survivable (controller failures).

    python scripts/forced_falls.py [--episodes out/benchmark_tuned/episodes.jsonl]
        [--motions walk step_down squat stand_up_arms] [--seeds 0 1 2 3 4 5]
        [--pivot hips|torso|com] [--out out/forced_falls.json] [--no-doc]

Prints the tables; writes the rows as JSON and (unless ``--no-doc``) the ``forced-falls`` block of
docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit, machine, table, update_section

from h5gym.envs.plan import load_plan
from h5gym.eval.forced import (
    HIP_SWING_RAD,
    PIVOTS,
    PUSH_DIRECTIONS,
    PushLimit,
    forced_falls,
    push_limit,
)
from h5gym.eval.scenarios import PUSH_LEVELS_NS

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
#: The benchmark's bisection pushes (direction from the seed) are on its first seeds.
BISECTION_SEEDS = (0, 1, 2)


def load_episodes(
    path: Path,
) -> tuple[dict[tuple[str, str, str, float, int], bool], dict[tuple[str, str, int], float]]:
    """From a benchmark's episodes.jsonl: fell per (controller, motion, direction, impulse, seed)
    of its push episodes, and the bisection's largest push per (controller, motion, seed)."""
    fell: dict[tuple[str, str, str, float, int], bool] = {}
    largest: dict[tuple[str, str, int], float] = {}
    for line in path.read_text().splitlines():
        entry = json.loads(line)
        key, result = json.loads(entry["key"]), entry["result"]
        if not isinstance(result, dict) or "error" in result:
            continue
        if key[0] == "run_episode" and "push_impulse_Ns" in key[3] and len(key[3]) == 2:
            kwargs = key[3]
            fell[key[1], key[2], kwargs["push_direction"], float(kwargs["push_impulse_Ns"]), key[4]] = bool(
                result["fell"]
            )
        elif key[0] == "max_push":
            largest[key[1], key[2], key[3]] = float(result["max_push_Ns"])
    return fell, largest


def _key(controller: str, motion: str, limit: PushLimit, impulse: float) -> tuple[str, str, str, float, int]:
    """The :func:`load_episodes` key of the push episode of ``limit`` at ``impulse`` (N·s)."""
    return (controller, motion, limit.direction, impulse, limit.seed)


def _range(values: list[float]) -> str:
    """``mean (min–max)`` of ``values``, one decimal."""
    return f"{np.mean(values):.1f} ({min(values):.1f}–{max(values):.1f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=Path, default=Path("out/benchmark_tuned/episodes.jsonl"))
    parser.add_argument("--motions", nargs="+", default=["walk", "step_down", "squat", "stand_up_arms"])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(6)))
    parser.add_argument("--swing", type=float, default=HIP_SWING_RAD, help="hip strategy's swing, rad")
    parser.add_argument(
        "--pivot",
        choices=PIVOTS,
        default="hips",
        help="what the hip strategy turns about (push_limit's pivot)",
    )
    parser.add_argument("--out", type=Path, default=Path("out/forced_falls.json"))
    parser.add_argument("--no-doc", action="store_true", help="do not update docs/benchmarks.md")
    args = parser.parse_args()
    if args.episodes.is_file():
        fell, largest = load_episodes(args.episodes)
    else:
        print(f"{args.episodes}: no such file; the bound alone", file=sys.stderr)
        fell, largest = {}, {}
    controllers = sorted({k[0] for k in fell})
    levels = list(PUSH_LEVELS_NS)
    bounds = {
        "plan's times": {"timing": False, "hip": False},
        "plan's times + hip": {"timing": False, "hip": True},
        "times free": {"timing": True, "hip": False},
        "times free + hip": {"timing": True, "hip": True},
    }
    out: dict[str, Any] = {"settings": {**vars(args), "episodes": str(args.episodes), "out": str(args.out)}}
    out["motions"] = {}
    rows, detail, failures, bisection, above = [], [], [], [], []
    for motion in args.motions:
        plan = load_plan(motion)
        limits = [
            push_limit(plan, d, s, swing_rad=args.swing, pivot=args.pivot)
            for d in PUSH_DIRECTIONS
            for s in args.seeds
        ]
        episodes = [(lim, j) for lim in limits for j in levels]

        forced = {name: forced_falls(limits, levels, **kw) for name, kw in bounds.items()}
        falls = {c: sum(fell.get(_key(c, motion, lim, j), False) for lim, j in episodes) for c in controllers}
        played = {c: sum(_key(c, motion, lim, j) in fell for lim, j in episodes) for c in controllers}
        within = {
            c: [(lim, j) for lim, j in episodes if fell.get(_key(c, motion, lim, j)) and j <= lim.planned_Ns]
            for c in controllers
        }
        within_hip = {
            c: sum(
                1
                for lim, j in episodes
                if fell.get(_key(c, motion, lim, j)) and j <= lim.limit_Ns(timing=False, hip=True)
            )
            for c in controllers
        }
        # How far above its limit (the plan's times, point mass) each controller survived, N·s.
        excess = {
            c: max(
                (j - lim.planned_Ns for lim, j in episodes if fell.get(_key(c, motion, lim, j)) is False),
                default=-math.inf,
            )
            for c in controllers
        }
        rows.append(
            [
                motion,
                len(episodes),
                _range([lim.planned_Ns for lim in limits]),
                _range([lim.held_Ns for lim in limits]),
                f"{np.mean([lim.hip_Ns for lim in limits]):.1f}",
                *(str(forced[name]) for name in bounds),
                *(f"{falls[c]}/{played[c]}" if played[c] else "–" for c in controllers),
            ]
        )
        above.append(
            [
                motion,
                *(
                    f"{len(within[c])} / {within_hip[c]} ({excess[c]:+.1f})" if played[c] else "–"
                    for c in controllers
                ),
            ]
        )
        for c in controllers:
            if within[c]:
                failures.append(
                    [
                        motion,
                        c,
                        len(within[c]),
                        ", ".join(
                            f"{lim.direction[:3]} {j:g} s{lim.seed} ({lim.planned_Ns:.1f})"
                            for lim, j in within[c]
                        ),
                    ]
                )
        for lim in limits:
            detail.append(
                [
                    motion,
                    lim.direction,
                    lim.seed,
                    f"{lim.time_s:.2f}",
                    f"{math.degrees(lim.angle_rad):.0f}",
                    f"{lim.no_step_Ns:.1f}",
                    f"{lim.one_step_Ns:.1f}",
                    f"{lim.walk_on_Ns:.1f}",
                    f"{lim.kappa:.3f}",
                    f"{lim.planned_Ns:.1f}",
                    f"{lim.held_Ns:.1f}",
                    f"{lim.hip_Ns:.1f}",
                ]
            )
        any_limits = [
            push_limit(plan, "any", s, swing_rad=args.swing, pivot=args.pivot) for s in BISECTION_SEEDS
        ]

        def seeds_of(values: list[float]) -> str:
            return f"{np.mean(values):.1f} ({', '.join(f'{v:.1f}' for v in values)})"

        cells = []
        for c in controllers:
            values = [largest[c, motion, s] for s in BISECTION_SEEDS if (c, motion, s) in largest]
            cells.append(seeds_of(values) if len(values) == len(BISECTION_SEEDS) else "–")
        bisection.append(
            [
                motion,
                seeds_of([lim.planned_Ns for lim in any_limits]),
                f"{np.mean([lim.limit_Ns(timing=False, hip=True) for lim in any_limits]):.1f}",
                seeds_of([lim.held_Ns for lim in any_limits]),
                f"{np.mean([lim.limit_Ns(timing=True, hip=True) for lim in any_limits]):.1f}",
                *cells,
            ]
        )
        out["motions"][motion] = {
            "limits": [lim.as_dict() for lim in limits],
            "bisection_limits": [lim.as_dict() for lim in any_limits],
            "forced_falls": forced,
            "falls": falls,
            "episodes": played,
            "falls_within_planned_limit": {c: len(v) for c, v in within.items()},
            "falls_within_planned_limit_and_hip": within_hip,
            "largest_survived_above_planned_Ns": excess,
        }
    out["failures"] = failures
    header = [
        "motion",
        "push episodes",
        "limit, plan's times, N·s: mean (range)",
        "limit, times free",
        "hip margin, mean",
        *(f"forced falls, {name}" for name in bounds),
        *(f"falls, {c}" for c in controllers),
    ]
    text = [
        f"`python scripts/forced_falls.py --episodes {args.episodes}` on {machine()} (commit "
        f"{git_commit()}); seeds {', '.join(map(str, args.seeds))}, pushes of "
        f"{', '.join(f'{j:g}' for j in levels)} N·s, lateral and sagittal; hip swing {args.swing:g} rad "
        f"about {args.pivot}.",
        "",
        table(header, rows),
        "",
        "Falls under pushes within the limit with the plan's times (point mass) / within it plus the hip "
        "margin, and (in brackets) the largest impulse survived above that limit, N·s:",
        "",
        table(["motion", *controllers], above),
        "",
        "Largest push (the bisection's pushes: direction and time from the seed), N·s: the limits of the "
        "same pushes and the controllers' bisection results (mean, seeds 0, 1, 2):",
        "",
        table(
            ["motion", "limit, plan's times", "+ hip", "limit, times free", "+ hip", *controllers], bisection
        ),
        "",
        "The falls under pushes within the limit with the plan's times (point mass): direction, impulse, "
        "seed (limit N·s):",
        "",
        table(["motion", "controller", "falls", "episodes"], failures) if failures else "(none)",
    ]
    report = "\n".join(text)
    print(report)
    print()
    print(
        table(
            [
                "motion",
                "direction",
                "seed",
                "push t s",
                "angle °",
                "no step",
                "one step",
                "walk on",
                "κ",
                "plan's times",
                "times free",
                "hip",
            ],
            detail,
        )
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=float))
    if not args.no_doc:
        update_section(DOC, "forced-falls", report)


if __name__ == "__main__":
    main()
