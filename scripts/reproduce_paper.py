"""Reproduce the paper's Table 1 and figs. 13-14 on H5.

Table 1: iterations until the mean ZMP error E < 5 mm for K = 0.1, 0.3, 0.5, 0.7 on the walk, the
squat and the stand-up with arms from sitting (built-in motions, default parameters; the stand-up
with the pelvis already off the seat as an extra row). Fig. 13: E against iteration for the walk.
Fig. 14: computation time against trajectory length (walks of 1 to 38 steps), which the paper shows
growing linearly: the process's CPU time of each equilibration (one thread), which waiting for a
core on a shared machine does not inflate, and the same in passes.

    python scripts/reproduce_paper.py [--out docs] [--table1-only | --fig14-only]

Writes docs/paper.md (tables) and docs/img/table1_convergence.png, docs/img/fig14_time_vs_length.png.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section
from _rnea_floor import rnea_pass_s

from h5gym.equilibrium.generator import equilibrate
from h5gym.errors import H5GymError
from h5gym.motion.registry import get_plugin
from h5gym.plots import plot_convergence
from h5gym.robots import load_robot

GAINS = (0.1, 0.3, 0.5, 0.7)
#: The paper's Table 1 by motion (None: a row the paper does not have).
PAPER: dict[str, tuple[int | None, ...] | None] = {
    "walk": (27, 9, 5, 26),
    "squat": (18, 6, 4, None),
    "stand_up_seated": (29, 9, 5, None),  # "stand up with arms from sitting posture"
    "stand_up_arms": None,  # the pelvis already off the seat: phases 3-4 of the above
}
#: The robot of a motion, where not H5's robot file (the seated stand-up sits on thigh patches).
ROBOTS = {"stand_up_seated": "h5_seated"}


def time_against_length(out: Path, max_length_steps: int) -> dict[str, object]:
    """Fig. 14: walks of 1 to ``max_length_steps`` steps equilibrated with K = 0.5 and the automatic
    gain, 5 runs each: the median CPU time (one thread) against the length, a line fitted to it, and
    the slope in passes per second of motion; writes the figure and the fig14 section of paper.md
    under ``out``, returns ``{"fig14": fits}``."""
    robot = load_robot("h5")
    # Time against length, fixed K = 0.5 and the automatic gain, in CPU ms and in CPU passes; every
    # run from a fresh copy of the input (its IK targets computed again), as h5gym generate does.
    plugin = get_plugin("walk")()
    gains14: dict[str, float | Literal["auto"]] = {"K = 0.5": 0.5, "auto": "auto"}
    fig14: dict[str, list[tuple[float, float, float, int]]] = {g: [] for g in gains14}
    clock = time.process_time
    for steps in np.unique(np.geomspace(1, max_length_steps, 8).astype(int)):
        wbt = plugin.build(
            plugin.Params.model_validate({"steps": int(steps), "settle_time": 0.5}), robot, [], 0.005
        )
        for label, gain in gains14.items():
            secs, passes = [], []
            for _ in range(5):
                start = clock()
                r = equilibrate(replace(wbt), gain=gain, progress=False)
                secs.append(clock() - start)
                passes.append(secs[-1] / rnea_pass_s(robot, r.q, wbt.dt, clock=clock))
            median_s = float(np.median(secs))
            fig14[label].append((wbt.duration, median_s, float(np.median(passes)), r.evaluations))
            print("length", wbt.duration, label, median_s, flush=True)
    fits = {}
    for label, rows14 in fig14.items():
        dur, sec, fit_passes, _ = (np.array(c, dtype=float) for c in zip(*rows14, strict=True))
        slope, intercept = np.polyfit(dur, sec, 1)
        # the slope in passes: seconds of equilibration per second of motion over a pass's
        pass_per_s = float(np.median(sec / fit_passes / dur))  # one pass, s per second of motion
        resid = float(np.max(np.abs(sec - (slope * dur + intercept)) / sec))
        fits[label] = {
            "duration_s": dur.tolist(),
            "elapsed_s": sec.tolist(),
            "passes": fit_passes.tolist(),
            "slope_s_per_s": slope,
            "intercept_s": intercept,
            "max_relative_residual": resid,
            "slope_passes": slope / pass_per_s,
        }
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for label, fit in fits.items():
        dur, sec = np.array(fit["duration_s"]), np.array(fit["elapsed_s"])
        (points,) = ax.plot(dur, sec * 1e3, "o", label=f"{label} (median of 5)")
        ax.plot(
            dur,
            (fit["slope_s_per_s"] * dur + fit["intercept_s"]) * 1e3,
            "-",
            color=points.get_color(),
            label=f"{label}: {fit['slope_s_per_s'] * 1e3:.2f} ms ({fit['slope_passes']:.2f} passes) "
            "per s of motion",
        )
    ax.set_xlabel("trajectory length (s)")
    ax.set_ylabel("equilibration CPU time, one thread (ms)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Computation time against walk length (fig. 14)")
    fig.tight_layout()
    (out / "img").mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "img" / "fig14_time_vs_length.png", dpi=110)
    update_section(
        out / "paper.md",
        "fig14",
        "\n".join(
            [
                "## Fig. 14: computation time against trajectory length",
                "",
                table(
                    ["walk (s)", *[f"{g} {c}" for g in fig14 for c in ("CPU ms", "passes", "evaluations")]],
                    [
                        [round(fig14["auto"][i][0], 1)]
                        + [
                            v
                            for g in fig14
                            for v in (
                                round(fig14[g][i][1] * 1e3, 1),
                                round(fig14[g][i][2], 2),
                                fig14[g][i][3],
                            )
                        ]
                        for i in range(len(fig14["auto"]))
                    ],
                ),
                "",
                f"`python scripts/reproduce_paper.py --fig14-only` on {machine()}: the process's CPU "
                "time of each equilibration (one thread, median of 5, every run from a fresh copy of "
                "the input), which waiting for a core on a shared machine does not inflate. A pass is "
                "one `pin.rneaInParallel` (one thread, full model) over the result trajectory, its CPU "
                "time measured in the same process after every run: the cost in passes does not grow "
                "with the length, so the time is linear in it.",
                "",
                *[
                    f"{g}: {f['slope_s_per_s'] * 1e3:.2f} CPU ms per second of motion "
                    f"{'+' if f['intercept_s'] >= 0 else '-'} {abs(f['intercept_s']) * 1e3:.1f} ms "
                    "(largest relative residual "
                    f"{f['max_relative_residual']:.1%}); slope {f['slope_passes']:.2f} passes."
                    for g, f in fits.items()
                ],
                "",
                "![time vs length](img/fig14_time_vs_length.png)",
            ]
        ),
    )
    return {"fig14": fits}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--max-length-steps", type=int, default=38)
    only = ap.add_mutually_exclusive_group()
    only.add_argument("--table1-only", action="store_true", help="Table 1 and fig. 13 only (no fig. 14)")
    only.add_argument("--fig14-only", action="store_true", help="fig. 14 only (Table 1 and fig. 13 kept)")
    args = ap.parse_args()
    out = Path(args.out)
    data: dict[str, object] = {"machine": machine()}
    if args.fig14_only:
        old = json.loads((out / "paper.json").read_text()) if (out / "paper.json").exists() else {}
        (out / "paper.json").write_text(
            json.dumps({**old, **time_against_length(out, args.max_length_steps)}, indent=1)
        )
        return 0
    table1: dict[str, dict[str, Any]] = {}
    curves = {}
    for motion in PAPER:
        plugin = get_plugin(motion)()
        params = plugin.Params()
        wbt = plugin.build(params, load_robot(ROBOTS.get(motion, "h5")), plugin.default_scene(params), 0.005)
        counts = []
        fine = []  # to 1 mm: iterations and the final error
        for gain in GAINS:
            try:
                r = equilibrate(wbt, gain=gain, tol_mm=5.0, max_iter=200, progress=False)
                counts.append(r.iterations if r.stop_reason == "tolerance" else f"— ({r.stop_reason})")
                r1 = equilibrate(wbt, gain=gain, tol_mm=1.0, max_iter=200, progress=False)
                fine.append(
                    f"{r1.iterations} → {r1.final_error_mm:.2f}" if r1.stop_reason == "tolerance" else "—"
                )
                if motion == "walk":
                    full = equilibrate(wbt, gain=gain, tol_mm=0.1, max_iter=60, progress=False)
                    curves[f"K = {gain}"] = full.error_history_mm
            except H5GymError as exc:
                counts.append(f"— ({type(exc).__name__})")
                fine.append("—")
            print(motion, gain, counts[-1], flush=True)
        if motion == "walk":
            curves["automatic gain"] = equilibrate(
                wbt, gain="auto", tol_mm=0.1, max_iter=60, progress=False
            ).error_history_mm
        table1[motion] = {
            "E0_mm": round(float(r.error_history_mm[0]), 1),
            "iterations": counts,
            "to_1mm": fine,
        }
    data["table1"] = table1
    rows = [
        [
            m,
            table1[m]["E0_mm"],
            *[
                f"{c} ({p if p is not None else '—'})" if PAPER[m] is not None else str(c)
                for c, p in zip(table1[m]["iterations"], PAPER[m] or (None,) * len(GAINS), strict=True)
            ],
        ]
        for m in PAPER
    ]
    t1 = table(["motion", "E_0 (mm)", *[f"K = {g}" for g in GAINS]], rows)
    t1_fine = table(
        ["motion", "E_0 (mm)", *[f"K = {g}" for g in GAINS]],
        [[m, table1[m]["E0_mm"], *table1[m]["to_1mm"]] for m in PAPER],
    )
    plot_convergence(
        curves,
        out / "img" / "fig13_convergence_walk.png",
        title="Walk: mean ZMP error against iteration (fig. 13)",
    )
    table1_text = "\n".join(
        [
            "## Table 1: iterations until E < 5 mm (ours, paper in parentheses)",
            "",
            f"`python scripts/reproduce_paper.py` on {machine()}; Δt = 5 ms, built-in motions "
            "with default parameters, stall rule C = 0.95. The paper's stand-up is "
            "`stand_up_seated` (from sitting); `stand_up_arms` starts with the pelvis off the seat "
            "and has no row in the paper.",
            "",
            t1,
            "",
            "The same to E < 1 mm (iterations → final E in mm): an input that starts near or below "
            "5 mm, as the quasi-static seated stand-up does, needs at most one iteration to 5 mm at "
            "any gain.",
            "",
            t1_fine,
            "",
            "![convergence](img/fig13_convergence_walk.png)",
        ]
    )
    if args.table1_only:
        old = json.loads((out / "paper.json").read_text()) if (out / "paper.json").exists() else {}
        (out / "paper.json").write_text(json.dumps({**old, **data}, indent=1))
        update_section(out / "paper.md", "table1", table1_text)
        print(t1)
        return 0
    data.update(time_against_length(out, args.max_length_steps))
    (out / "paper.json").write_text(json.dumps(data, indent=1))
    update_section(out / "paper.md", "table1", table1_text)
    print(t1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
