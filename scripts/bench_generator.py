"""Benchmark: the paper's generator (automatic and fixed gain) against one- and two-stage preview control.

Every method runs in one process on the same statically stable built-in motions (same IK, same
multibody ZMP evaluation). Speed is given in *passes*: the wall time divided by one pass of the
full model's ``pin.rneaInParallel`` on one thread over the result trajectory, measured in the same
process (scripts/_rnea_floor.py), beside milliseconds and the real-time factor; *CPU passes* divide
the process's CPU time by a pass's, which a machine shared with other jobs inflates less. The error is the
mean multibody ZMP error of the result, checked by a second, independent Pinocchio path (centroidal
momentum with finite differences).

    python scripts/bench_generator.py [--steps 1 3 7 15 31] [--repeat 5] [--out out/bench_generator.json]

Tables: the built-in motions by method; the 10.2 s walk by gain, estimator and thread count; an
equilibration of that walk by part (the main thread's CPU time); the reduced model's batched RNEA
alone on 1 and several threads; walks of several lengths (fixed K and auto); the start-up of
``h5gym generate``. Prints them, writes JSON, and updates the generator section of
docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as h5gym generate sets it (h5gym.cli.generate)

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section
from _rnea_floor import rnea_pass_s
from h5gym_plugins.walk import Walk

from h5gym.cli.generate import available_cores
from h5gym.dynamics.kinematics import LimbTargets
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import ZmpEvaluator, multibody_zmp
from h5gym.equilibrium import generator
from h5gym.equilibrium.generator import (
    EquilibrationResult,
    _evaluate_input,
    _evaluate_path,
    equilibrate,
    equilibrate_preview_control,
)
from h5gym.motion.builtin_files import builtin_motion_files
from h5gym.motion.loader import load_motion
from h5gym.motion.registry import build_motion
from h5gym.robots import load_robot

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
Run = Callable[[WholeBodyTrajectory], EquilibrationResult]
METHODS: dict[str, Run] = {
    "auto": lambda w: equilibrate(w, gain="auto", progress=False),
    "auto, 0.1 mm": lambda w: equilibrate(w, gain="auto", tol_mm=0.1, progress=False),
    "fixed K = 0.5": lambda w: equilibrate(w, gain=0.5, progress=False),
    "preview_control": lambda w: equilibrate_preview_control(w),
    "preview_control2": lambda w: equilibrate_preview_control(w, stages=2),
}


def independent_error_mm(result: EquilibrationResult) -> float:
    """Mean |p* - p| of a result by the centroidal-momentum path, mm (interior samples)."""
    wbt = result.wbt
    zmp, _ = multibody_zmp(wbt.robot, result.q, wbt.dt, wbt.zmp_ref, wbt.support_normal)
    return float(np.linalg.norm(wbt.zmp_ref - zmp, axis=1)[1:-1].mean() * 1e3)


def fixed_gain(k: float) -> Run:
    """An equilibration with the fixed gain K = ``k``, one thread."""
    return lambda w: equilibrate(w, gain=k, progress=False)


def measure(wbt: WholeBodyTrajectory, run: Run, repeat: int) -> dict[str, Any]:
    """Median time of ``repeat`` runs, in ms and in passes (each run divided by a pass measured
    right after it), with the result's figures. Every run gets a fresh copy of ``wbt`` (none of the
    IK targets or quaternions an earlier run computed), as ``h5gym generate`` does."""
    times, ratios, cpu_ratios = [], [], []
    for _ in range(repeat):
        fresh = replace(wbt)
        cpu = time.process_time()
        result = run(fresh)
        cpu = time.process_time() - cpu
        times.append(result.elapsed_s)
        ratios.append(result.elapsed_s / rnea_pass_s(wbt.robot, result.q, wbt.dt))
        cpu_ratios.append(cpu / rnea_pass_s(wbt.robot, result.q, wbt.dt, clock=time.process_time))
    return {
        "duration_s": round(wbt.duration, 3),
        "samples": len(wbt),
        "ms": round(statistics.median(times) * 1e3, 2),
        "passes": round(statistics.median(ratios), 3),
        "cpu_passes": round(statistics.median(cpu_ratios), 3),
        "realtime_factor": round(wbt.duration / statistics.median(times), 1),
        "evaluations": result.evaluations,
        "gain_mode": result.gain_mode,
        "E_mm": round(result.final_error_mm, 4),
        "independent_E_mm": round(independent_error_mm(result), 4),
        "history_mm": [round(e, 3) for e in result.error_history_mm],
    }


def evaluation_parts(wbt: WholeBodyTrajectory, repeat: int) -> dict[str, float]:
    """What one ZMP evaluation of ``wbt`` costs, in passes (best of ``repeat``, each run divided by
    a pass measured right after it): the contact wrench (the reduced model's batched RNEA with the
    finite differences and frame rotations), the limbs' IK (their angles for a torso path), a
    whole evaluation as the iteration makes it (IK, wrench, plane ZMP), and the start (reduced
    model and the input's evaluation, COG height included)."""
    evaluator, current = _evaluate_input(wbt)
    q = current.q
    limbs = [(wbt.robot.limbs[name].q_index, a) for name, a in wbt.limb_angles().items()]

    def best(run: Callable[[], object]) -> float:
        ratios = []
        for _ in range(repeat):
            start = time.perf_counter()
            run()
            elapsed = time.perf_counter() - start
            ratios.append(elapsed / rnea_pass_s(wbt.robot, q, wbt.dt))
        return round(min(ratios), 3)

    return {
        "wrench": best(lambda: evaluator.moved_wrench(wbt.torso_pos, limbs)),
        "ik": best(lambda: wbt.limb_angles(wbt.torso_pos)),
        "evaluation": best(lambda: _evaluate_path(wbt, evaluator, wbt.torso_pos, current.cog_height)),
        "start": best(lambda: _evaluate_input(replace(wbt))),
    }


def rnea_threads(wbt: WholeBodyTrajectory, threads: int, repeat: int) -> dict[str, float]:
    """The reduced model's batched RNEA alone over ``wbt``'s input on 1 and ``threads`` threads, ms:
    wall time (best and median of ``repeat`` calls, interleaved) and CPU time (median, every
    thread's), with the CPU time of the full model's one-thread pass (``pass_cpu_ms``)."""
    evaluator, _ = _evaluate_input(wbt, threads)
    q = wbt.configurations()
    qr, v, a = evaluator._qr.T, evaluator._v.T, evaluator._a.T
    tau = np.empty((evaluator.model.nv, len(q)), order="F")
    pools = {n: pin.ModelPool(evaluator.model, n) for n in (1, threads)}
    pin.rneaInParallel(threads, pools[threads], qr, v, a, tau)  # the OpenMP team is started once
    wall: dict[int, list[float]] = {1: [], threads: []}
    cpu: dict[int, list[float]] = {1: [], threads: []}
    for _ in range(repeat):
        for n in (1, threads):
            w, c = time.perf_counter(), time.process_time()
            pin.rneaInParallel(n, pools[n], qr, v, a, tau)
            wall[n].append(time.perf_counter() - w)
            cpu[n].append(time.process_time() - c)
    out = {"pass_cpu_ms": round(rnea_pass_s(wbt.robot, q, wbt.dt, clock=time.process_time) * 1e3, 3)}
    for n in (1, threads):
        out[f"wall_best_ms_{n}"] = round(min(wall[n]) * 1e3, 3)
        out[f"wall_median_ms_{n}"] = round(statistics.median(wall[n]) * 1e3, 3)
        out[f"cpu_ms_{n}"] = round(statistics.median(cpu[n]) * 1e3, 3)
    return out


#: The parts of an equilibration :func:`time_parts` times: label -> (owner, attribute) of the
#: function, each part's own time (the parts it calls are their own rows).
PARTS: dict[str, tuple[object, str]] = {
    "batched RNEA of the reduced model (`pin.rneaInParallel`)": (pin, "rneaInParallel"),
    "finite differences, frame rotations, columns written (`ZmpEvaluator` wrench)": (ZmpEvaluator, "_wrench"),
    "the same: the moved columns (`moved_wrench`)": (ZmpEvaluator, "moved_wrench"),
    "the same: the input's columns (`wrench`)": (ZmpEvaluator, "wrench"),
    "the limbs' closed-form IK (`LimbTargets.solve`)": (LimbTargets, "solve"),
    "the IK targets of a fresh input (`LimbTargets.closed_form_targets`)": (
        LimbTargets,
        "closed_form_targets",
    ),
    "q assembled, input and result (`configurations_from`)": (WholeBodyTrajectory, "configurations_from"),
    "the automatic gain's model: probes, COG and momentum (`auto_model`)": (generator, "auto_model"),
    "reduced model and work arrays (`ZmpEvaluator.__init__`)": (ZmpEvaluator, "__init__"),
    "COG heights every 50 ms (`_cog_height`)": (generator, "_cog_height"),
    "plane ZMP and error (`_evaluation`)": (generator, "_evaluation"),
    "tridiagonal solves (`cog_correction`)": (generator, "cog_correction"),
    "input checks (`validate`)": (WholeBodyTrajectory, "validate"),
}


def time_parts(wbt: WholeBodyTrajectory, repeat: int) -> dict[str, float]:
    """CPU time of the main thread in each part of one equilibration of ``wbt`` (automatic gain,
    one thread, a fresh input every run), in passes (the full model's one-thread RNEA pass, CPU
    time, measured after every run), median of ``repeat``; ``"total"`` and ``"the rest"`` (Python,
    the secant, checks, copies) included. Each part counts its own time only."""
    clock = time.thread_time
    own: dict[str, float] = {}
    stack: list[float] = []  # time spent in the parts the current one called
    active = [False]
    originals = {label: getattr(owner, name) for label, (owner, name) in PARTS.items()}

    def timed(label: str, f: Callable[..., object]) -> Callable[..., object]:
        def run(*args: object, **kwargs: object) -> object:
            if not active[0]:
                return f(*args, **kwargs)
            stack.append(0.0)
            start = clock()
            try:
                return f(*args, **kwargs)
            finally:
                spent = clock() - start
                inner = stack.pop()
                own[label] = own.get(label, 0.0) + spent - inner
                if stack:
                    stack[-1] += spent

        return run

    runs: list[dict[str, float]] = []
    try:
        for label, (owner, name) in PARTS.items():
            setattr(owner, name, timed(label, originals[label]))
        for _ in range(repeat + 1):
            fresh = replace(wbt)
            own.clear()
            active[0] = True
            start = clock()
            result = equilibrate(fresh, progress=False)
            total = clock() - start
            active[0] = False
            unit = rnea_pass_s(wbt.robot, result.q, wbt.dt, clock=clock)
            row = {label: own.get(label, 0.0) / unit for label in PARTS}
            row["the rest (Python, the secant, checks, copies)"] = (total - sum(own.values())) / unit
            row["total"] = total / unit
            runs.append(row)
    finally:
        for label, (owner, name) in PARTS.items():
            setattr(owner, name, originals[label])
    runs = runs[1:]  # the first run warms the caches of the process
    return {label: round(statistics.median(r[label] for r in runs), 3) for label in runs[0]}


def startup_s(repeat: int) -> dict[str, float]:
    """Median wall time of ``h5gym generate --help`` and of importing the generator, s."""
    exe = [str(Path(sys.executable).with_name("h5gym"))]

    def clock(cmd: list[str]) -> float:
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    return {
        "python_s": round(clock([sys.executable, "-c", "pass"]), 3),
        "generate_help_s": round(clock([*exe, "generate", "--help"]), 3),
        "import_pipeline_s": round(clock([sys.executable, "-c", "import h5gym.pipeline"]), 3),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[1, 3, 7, 15, 31])
    ap.add_argument("--gain-steps", type=int, default=7, help="steps of the walk of the gain table")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default="out/bench_generator.json")
    ap.add_argument("--no-doc", action="store_true", help="do not update docs/benchmarks.md")
    args = ap.parse_args()
    robot = load_robot("h5")
    plugin = Walk()
    cores = available_cores()
    load_start = os.getloadavg()[0]

    motions = {}
    for name, path in builtin_motion_files().items():
        loaded = load_motion(path)
        wbt = build_motion(loaded, loaded.generator.dt)
        motions[name] = {m: measure(wbt, run, args.repeat) for m, run in METHODS.items()}
        for m, row in motions[name].items():
            print(
                f"{name:14s} {m:17s} {row['ms']:8.1f} ms {row['passes']:6.2f} passes E {row['E_mm']} mm",
                flush=True,
            )
    motion_rows = [
        [
            name,
            m,
            row["ms"],
            row["passes"],
            row["cpu_passes"],
            row["realtime_factor"],
            row["evaluations"] if not m.startswith("preview") else "—",
            row["E_mm"],
            row["independent_E_mm"],
            round(float(row["E_mm"]) / float(by["auto"]["E_mm"]), 1),
            round(float(row["E_mm"]) / float(by["auto, 0.1 mm"]["E_mm"]), 1),
            round(float(row["passes"]) / float(by["auto, 0.1 mm"]["passes"]), 2),
        ]
        for name, by in motions.items()
        for m, row in by.items()
    ]
    motion_text = table(
        [
            "motion",
            "method",
            "ms",
            "passes",
            "CPU passes",
            "x real time",
            "ZMP evaluations",
            "E (mm)",
            "independent E (mm)",
            "E / auto's E",
            "E / auto 0.1 mm's E",
            "passes / auto 0.1 mm's",
        ],
        motion_rows,
    )

    wbt = plugin.build(plugin.Params(steps=args.gain_steps), robot, [], 0.005)
    variants: dict[str, Run] = {
        "auto (secant), 1 thread": lambda w: equilibrate(w, progress=False),
        "auto (anderson), 1 thread": lambda w: equilibrate(w, auto_method="anderson", progress=False),
        f"auto (secant), {cores} threads": lambda w: equilibrate(w, threads=cores, progress=False),
        **{f"K = {k}, 1 thread": fixed_gain(k) for k in (0.5, 0.7, 0.8)},
        f"K = 0.5, {cores} threads": lambda w: equilibrate(w, gain=0.5, threads=cores, progress=False),
        "auto, tolerance 0.05 mm": lambda w: equilibrate(w, tol_mm=0.05, progress=False),
    }
    walk = {v: measure(wbt, run, args.repeat) for v, run in variants.items()}
    for v, row in walk.items():
        print(f"walk {v:28s} {row['ms']:8.1f} ms {row['passes']:6.2f} passes E {row['E_mm']} mm", flush=True)
    walk_text = table(
        [
            "variant",
            "ms",
            "passes",
            "CPU passes",
            "x real time",
            "ZMP evaluations",
            "E (mm)",
            "E history (mm)",
        ],
        [
            [
                v,
                r["ms"],
                r["passes"],
                r["cpu_passes"],
                r["realtime_factor"],
                r["evaluations"],
                r["E_mm"],
                " → ".join(str(e) for e in r["history_mm"]),
            ]
            for v, r in walk.items()
        ],
    )

    parts = evaluation_parts(wbt, 3 * args.repeat)
    print("one evaluation of the walk, passes:", parts, flush=True)
    split = time_parts(wbt, 3 * args.repeat)
    print("an equilibration of the walk by part, CPU passes:", split, flush=True)
    split_text = table(
        ["part", "CPU passes", "share"],
        [[label, v, f"{v / split['total']:.0%}"] for label, v in split.items() if label != "total"]
        + [["total", split["total"], "100%"]],
    )
    nt = max(cores, 2)
    threads = rnea_threads(wbt, nt, 3 * args.repeat)
    print("the reduced model's RNEA alone by threads, ms:", threads, flush=True)

    lengths = []
    for steps in args.steps:
        w = plugin.build(plugin.Params(steps=steps), robot, [], 0.005)
        row = {"steps": steps, **{m: measure(w, METHODS[m], args.repeat) for m in ("auto", "fixed K = 0.5")}}
        lengths.append(row)
        print(
            f"length {w.duration:5.1f} s: auto {row['auto']['passes']}, "
            f"fixed {row['fixed K = 0.5']['passes']} passes",
            flush=True,
        )
    length_text = table(
        [
            "walk (s)",
            "samples",
            "auto ms",
            "auto passes",
            "auto evaluations",
            "auto E (mm)",
            "K = 0.5 ms",
            "K = 0.5 passes",
            "K = 0.5 evaluations",
            "K = 0.5 E (mm)",
        ],
        [
            [r["auto"]["duration_s"], r["auto"]["samples"]]
            + [r[m][k] for m in ("auto", "fixed K = 0.5") for k in ("ms", "passes", "evaluations", "E_mm")]
            for r in lengths
        ],
    )
    start = startup_s(args.repeat)
    load = (round(load_start, 2), round(os.getloadavg()[0], 2))
    print("load average (1 min) at the start and the end:", load)
    print(motion_text, walk_text, length_text, start, sep="\n\n")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "machine": machine(),
                "cores": cores,
                "motions": motions,
                "walk": walk,
                "evaluation_parts": parts,
                "parts_cpu_passes": split,
                "rnea_threads": threads,
                "lengths": lengths,
                "startup": start,
                "load_average": load,
            },
            indent=1,
        )
    )
    if not args.no_doc:
        update_section(
            DOC,
            "bench_generator",
            "\n".join(
                [
                    "## Generator: automatic and fixed gain against one- and two-stage preview control",
                    "",
                    f"`python scripts/bench_generator.py --steps {' '.join(map(str, args.steps))}` on "
                    f"{machine()}; Δt = 5 ms, tolerance 1 mm, median of {args.repeat}, one thread unless "
                    "said. A *pass* is one `pin.rneaInParallel` on one thread over the result trajectory "
                    "on the full model, measured in the same process after every run (*CPU passes*: the "
                    "process's CPU time over a pass's, which waiting for a busy core does not inflate; "
                    f"with {cores} threads it adds every thread's time); 1-minute load average "
                    f"{load[0]} at the start, {load[1]} at the end, on {cores} cores; idle OpenMP threads "
                    f"sleep (`OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}`, as `h5gym generate` sets "
                    "it); each run starts from a fresh copy of the input (no IK targets computed before); "
                    "E is the mean "
                    "multibody ZMP error of the result, 'independent' recomputes it through Pinocchio's "
                    "centroidal momentum.",
                    "",
                    "The built-in motion files (their own Δt and parameters):",
                    "",
                    motion_text,
                    "",
                    f"The {wbt.duration:.1f} s walk ({len(wbt)} samples, {args.gain_steps} steps) by gain, "
                    "estimator and threads:",
                    "",
                    walk_text,
                    "",
                    f"One ZMP evaluation of this walk, in passes (best of {3 * args.repeat}): the whole "
                    f"evaluation {parts['evaluation']}, of which the contact wrench (reduced model's "
                    f"batched RNEA, finite differences, frame rotations) {parts['wrench']} and the legs' "
                    f"IK {parts['ik']}; the start (reduced model, the input's evaluation) {parts['start']}.",
                    "",
                    f"An equilibration of this walk by part (automatic gain, one thread, fresh input; the "
                    f"main thread's CPU time over a CPU pass, median of {3 * args.repeat}; each part "
                    "counts its own time, not the parts it calls):",
                    "",
                    split_text,
                    "",
                    f"The reduced model's batched RNEA alone over this walk ({3 * args.repeat} calls "
                    "on each thread count, interleaved; CPU: every thread's time): 1 thread "
                    f"{threads['wall_best_ms_1']} ms at best, {threads['wall_median_ms_1']} ms median, "
                    f"{threads['cpu_ms_1']} ms CPU; {nt} threads {threads[f'wall_best_ms_{nt}']} ms at "
                    f"best, {threads[f'wall_median_ms_{nt}']} ms median, {threads[f'cpu_ms_{nt}']} ms "
                    f"CPU; a pass (full model, one thread) {threads['pass_cpu_ms']} ms CPU.",
                    "",
                    "Walks of several lengths (fig. 14's data, also in [paper.md](paper.md)):",
                    "",
                    length_text,
                    "",
                    f"Start-up, median of {args.repeat}: `h5gym generate --help` "
                    f"{start['generate_help_s']} s, "
                    f"`import h5gym.pipeline` {start['import_pipeline_s']} s, a bare Python "
                    f"{start['python_s']} s.",
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
