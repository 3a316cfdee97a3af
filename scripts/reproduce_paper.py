"""Reproduce the paper's Table 1 and figs. 13-14 on H5.

Table 1: iterations until the mean ZMP error E < 5 mm for K = 0.1, 0.3, 0.5, 0.7 on the walk, the
squat and the stand-up with arms from sitting (built-in motions, default parameters; the stand-up
with the pelvis already off the seat as an extra row). Fig. 13: E against iteration for the walk.
Fig. 14: computation time against trajectory length (walks of 1 to 38 steps), which the paper shows
growing linearly.

    python scripts/reproduce_paper.py [--out docs] [--table1-only]

Writes docs/paper.md (tables) and docs/img/table1_convergence.png, docs/img/fig14_time_vs_length.png.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--max-length-steps", type=int, default=38)
    ap.add_argument("--table1-only", action="store_true", help="Table 1 and fig. 13 only (no fig. 14)")
    args = ap.parse_args()
    out = Path(args.out)
    data: dict[str, object] = {"machine": machine()}
    table1 = {}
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
    robot = load_robot("h5")
    # Fig. 14: time against length, fixed K = 0.5 and the automatic gain, in ms and in passes.
    plugin = get_plugin("walk")()
    gains14: dict[str, float | str] = {"K = 0.5": 0.5, "auto": "auto"}
    fig14: dict[str, list[tuple[float, float, float, int]]] = {g: [] for g in gains14}
    for steps in np.unique(np.geomspace(1, args.max_length_steps, 8).astype(int)):
        wbt = plugin.build(plugin.Params(steps=int(steps), settle_time=0.5), robot, [], 0.005)
        for label, gain in gains14.items():
            runs = [equilibrate(wbt, gain=gain, progress=False) for _ in range(5)]
            passes = [r.elapsed_s / rnea_pass_s(robot, r.q, wbt.dt) for r in runs]
            sec = float(np.median([r.elapsed_s for r in runs]))
            fig14[label].append((wbt.duration, sec, float(np.median(passes)), runs[0].evaluations))
            print("length", wbt.duration, label, sec, flush=True)
    fits = {}
    for label, rows14 in fig14.items():
        dur, sec, passes, _ = (np.array(c, dtype=float) for c in zip(*rows14, strict=True))
        slope, intercept = np.polyfit(dur, sec, 1)
        # the slope in passes: seconds of equilibration per second of motion over a pass's
        pass_per_s = float(np.median(sec / passes / dur))  # one pass, s per second of motion
        resid = float(np.max(np.abs(sec - (slope * dur + intercept)) / sec))
        fits[label] = {
            "duration_s": dur.tolist(),
            "elapsed_s": sec.tolist(),
            "passes": passes.tolist(),
            "slope_s_per_s": slope,
            "intercept_s": intercept,
            "max_relative_residual": resid,
            "slope_passes": slope / pass_per_s,
        }
    data["fig14"] = fits
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for label, fit in fits.items():
        dur, sec = np.array(fit["duration_s"]), np.array(fit["elapsed_s"])
        ax.plot(dur, sec * 1e3, "o", label=f"{label} (median of 5)")
        ax.plot(
            dur,
            (fit["slope_s_per_s"] * dur + fit["intercept_s"]) * 1e3,
            "-",
            label=f"{label}: {fit['slope_s_per_s'] * 1e3:.2f} ms per s",
        )
    ax.set_xlabel("trajectory length (s)")
    ax.set_ylabel("equilibration time (ms)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Computation time against walk length (fig. 14)")
    fig.tight_layout()
    (out / "img").mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "img" / "fig14_time_vs_length.png", dpi=110)
    (out / "paper.json").write_text(json.dumps(data, indent=1))
    update_section(out / "paper.md", "table1", table1_text)
    update_section(
        out / "paper.md",
        "fig14",
        "\n".join(
            [
                "## Fig. 14: computation time against trajectory length",
                "",
                table(
                    ["walk (s)", *[f"{g} {c}" for g in fig14 for c in ("ms", "passes", "evaluations")]],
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
                "A pass is one `pin.rneaInParallel` (one thread, full model) over the result trajectory, "
                "measured in the same process: the cost in passes does not grow with the length, so the "
                "time is linear in it.",
                "",
                *[
                    f"{g}: {f['slope_s_per_s'] * 1e3:.2f} ms per second of motion "
                    f"+ {f['intercept_s'] * 1e3:.1f} ms (largest relative residual "
                    f"{f['max_relative_residual']:.1%}); slope {f['slope_passes']:.2f} passes."
                    for g, f in fits.items()
                ],
                "",
                "![time vs length](img/fig14_time_vs_length.png)",
            ]
        ),
    )
    print(t1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
