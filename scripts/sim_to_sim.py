"""Sim-to-sim: every built-in motion, bare and with each controller, in PyBullet and in MuJoCo.

The same episodes in both engines (:mod:`h5gym.eval`: the benchmark's setups, scenarios, seeds and
rollout): ``open_loop`` (bare playback), ``compensator`` (torso compliance) and ``dcm`` on the four
built-in motions, nominal and under lateral and sagittal pushes of the benchmark's impulses (time
and sign from the seed). Per row and engine: falls, ZMP RMS error (mm) and distance walked (m),
means over the seeds with their t 95 % intervals. A row's engines *disagree* where their falls differ
beyond their Wilson intervals or a mean differs by more than the two intervals' half-widths together
(the seed spread); a nominal episode has no randomness, so there any difference above
``--nominal-tol-mm`` counts. ``--diagnose`` runs instead the checks that explain the disagreements
(the DCM's force-difference gain in both engines; MuJoCo's contact softness, rotor inertia, cone).

    python scripts/sim_to_sim.py                       # the default set (~15 min on one core)
    python scripts/sim_to_sim.py --quick --no-doc      # walk only, one push level, 2 seeds

Writes ``OUT/sim_to_sim.json``, ``OUT/sim_to_sim.md`` and ``OUT/sim_to_sim.png`` (``--diagnose``:
``OUT/diagnosis.json``); without ``--no-doc`` also the ``sim_to_sim`` (``sim_to_sim_diagnosis``)
block of docs/benchmarks.md and ``docs/img/sim_to_sim.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit, machine, table, update_section

from h5gym.envs import BUILTIN_ENVS
from h5gym.eval import NOMINAL, play_setup, push_scenario, summarise
from h5gym.eval.scenarios import Scenario
from h5gym.sim import ENGINES, engine_available

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
DOC_IMG = ROOT / "docs" / "img" / "sim_to_sim.png"
MOTIONS = {motion: env_id for env_id, motion in BUILTIN_ENVS.items()}
SETUPS = ("open_loop", "compensator", "dcm")
#: CPU time of the episodes by engine, s (the cost on one core, whatever the machine's load).
CPU_S = dict.fromkeys(ENGINES, 0.0)
#: Metrics compared, with their row keys and digits.
METRICS = (("zmp_rms_mm", 1), ("distance_m", 3))


def run_episode(task: tuple[str, str, str, dict[str, Any], int]) -> dict[str, Any]:
    """One episode of (engine, setup, motion, scenario kwargs, seed); its metrics."""
    engine, setup, motion, kwargs, seed = task
    cpu = time.process_time()
    metrics = play_setup(setup, MOTIONS[motion], {**kwargs, "engine": engine}, seed, "")
    return {**metrics, "cpu_s": time.process_time() - cpu}


def disagreement(a: dict[str, Any], b: dict[str, Any], nominal_tol_mm: float) -> list[str]:
    """What differs between the rows of two engines beyond the seed spread (empty: they agree)."""
    out = []
    if a["falls"] != b["falls"]:
        lo_a, hi_a = a["fall_rate_ci"]
        lo_b, hi_b = b["fall_rate_ci"]
        if a["episodes"] == 1 or hi_a < lo_b or hi_b < lo_a:
            out.append("falls")
    for key, _ in METRICS:
        va, vb = a[key], b[key]
        if va is None or vb is None or not (math.isfinite(va) and math.isfinite(vb)):
            continue
        ca, cb = a.get(f"{key}_ci"), b.get(f"{key}_ci")
        if ca is None or cb is None:  # one episode: no spread
            tol = nominal_tol_mm if key == "zmp_rms_mm" else nominal_tol_mm / 1000.0
        else:
            tol = 0.5 * (ca[1] - ca[0]) + 0.5 * (cb[1] - cb[0])
        if abs(va - vb) > tol:
            out.append(key)
    return out


def scenario_list(levels: list[float]) -> list[Scenario]:
    return [NOMINAL, *(push_scenario(d, j) for d in ("lateral", "sagittal") for j in levels)]


def run_rows(
    pool: Any, motions: list[str], scenarios: list[Scenario], seeds: list[int], extra: dict[str, Any]
) -> list[dict[str, Any]]:
    """The rows of both engines for every (motion, setup, scenario), with ``extra`` env kwargs."""
    keys, tasks = [], []
    for motion in motions:
        for setup in SETUPS:
            for scenario in scenarios:
                for seed in seeds if scenario.seeded else [0]:
                    for engine in ENGINES:
                        keys.append((motion, setup, scenario.name, engine))
                        tasks.append((engine, setup, motion, {**scenario.kwargs, **extra}, seed))
    results = pool.map(run_episode, tasks, chunksize=1)
    for engine in ENGINES:
        CPU_S[engine] += sum(r["cpu_s"] for k, r in zip(keys, results, strict=True) if k[3] == engine)
    rows = []
    for motion in motions:
        for setup in SETUPS:
            for scenario in scenarios:
                pair = {}
                for engine in ENGINES:
                    episodes = [
                        r
                        for k, r in zip(keys, results, strict=True)
                        if k == (motion, setup, scenario.name, engine)
                    ]
                    pair[engine] = summarise(
                        setup, motion, scenario, seeds if scenario.seeded else [0], episodes
                    )
                rows.append({"motion": motion, "setup": setup, "scenario": scenario.name, **pair})
    return rows


def _cell(row: dict[str, Any], key: str, digits: int) -> str:
    value, ci = row[key], row.get(f"{key}_ci")
    if value is None or not math.isfinite(value):
        return "–"
    if ci is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} ± {0.5 * (ci[1] - ci[0]):.{digits}f}"


def markdown(rows: list[dict[str, Any]], nominal_tol_mm: float) -> str:
    header = [
        "motion",
        "scenario",
        "controller",
        "falls PyBullet",
        "falls MuJoCo",
        "ZMP RMS PyBullet, mm",
        "ZMP RMS MuJoCo, mm",
        "distance PyBullet, m",
        "distance MuJoCo, m",
        "disagree",
    ]
    body = []
    for r in rows:
        pb, mj = r["pybullet"], r["mujoco"]
        body.append(
            [
                r["motion"],
                r["scenario"],
                r["setup"],
                f"{pb['falls']}/{pb['episodes']}",
                f"{mj['falls']}/{mj['episodes']}",
                _cell(pb, "zmp_rms_mm", 1),
                _cell(mj, "zmp_rms_mm", 1),
                _cell(pb, "distance_m", 3),
                _cell(mj, "distance_m", 3),
                ", ".join(disagreement(pb, mj, nominal_tol_mm)) or "",
            ]
        )
    return table(header, body)


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """ZMP RMS error, MuJoCo against PyBullet, one point per row (log axes), by controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    markers = {"open_loop": "o", "compensator": "s", "dcm": "^"}
    for setup, marker in markers.items():
        xs = [r["pybullet"]["zmp_rms_mm"] for r in rows if r["setup"] == setup]
        ys = [r["mujoco"]["zmp_rms_mm"] for r in rows if r["setup"] == setup]
        fell = [r["pybullet"]["falls"] + r["mujoco"]["falls"] > 0 for r in rows if r["setup"] == setup]
        ax.scatter(
            xs,
            ys,
            marker=marker,
            label=setup,
            facecolors=["none" if f else "C0" for f in fell],
            edgecolors="k",
        )
    finite = [v for r in rows for e in ENGINES if math.isfinite(v := r[e]["zmp_rms_mm"])]
    lo, hi = min(finite) * 0.8, max(finite) * 1.25
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
    ax.set(xscale="log", yscale="log", xlim=(lo, hi), ylim=(lo, hi))
    ax.set_xlabel("ZMP RMS error in PyBullet, mm")
    ax.set_ylabel("ZMP RMS error in MuJoCo, mm")
    ax.set_title(
        "Sim-to-sim: the same episodes in both engines\n(hollow: a fall in either engine)", fontsize=10
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: The checks behind the disagreements (``--diagnose``): label, setup, env kwargs, engines.
DIAGNOSIS: tuple[tuple[str, str, dict[str, Any], tuple[str, ...]], ...] = (
    ("dcm, default (force_gain 2e-4 m/s/N)", "dcm", {}, ENGINES),
    ("dcm, force_gain 0", "dcm", {"controller_gains": {"force_gain": 0.0}}, ENGINES),
    ("dcm, force_gain 1e-4", "dcm", {"controller_gains": {"force_gain": 1e-4}}, ENGINES),
    ("dcm, force_gain 4e-4", "dcm", {"controller_gains": {"force_gain": 4e-4}}, ENGINES),
    ("open_loop, MuJoCo default", "open_loop", {}, ("mujoco",)),
    ("open_loop, MuJoCo solref 20 ms", "open_loop", {"world_options": {"solref": [0.02, 1.0]}}, ("mujoco",)),
    ("open_loop, MuJoCo solref 4 ms", "open_loop", {"world_options": {"solref": [0.004, 1.0]}}, ("mujoco",)),
    ("open_loop, MuJoCo no armature", "open_loop", {"world_options": {"armature": 0.0}}, ("mujoco",)),
    (
        "open_loop, MuJoCo armature 0.003 kg·m²",
        "open_loop",
        {"world_options": {"armature": 0.003}},
        ("mujoco",),
    ),
    (
        "open_loop, MuJoCo armature 0.01 kg·m²",
        "open_loop",
        {"world_options": {"armature": 0.01}},
        ("mujoco",),
    ),
    ("open_loop, MuJoCo pyramidal cone", "open_loop", {"world_options": {"cone": "pyramidal"}}, ("mujoco",)),
    (
        "open_loop, MuJoCo solimp d0 0.95",
        "open_loop",
        {"world_options": {"solimp": [0.95, 0.99, 0.001, 0.5, 2.0]}},
        ("mujoco",),
    ),
    (
        "open_loop, MuJoCo 10 solver iterations",
        "open_loop",
        {"world_options": {"solver_iterations": 10}},
        ("mujoco",),
    ),
)


def diagnose(pool: Any) -> tuple[str, list[dict[str, Any]]]:
    """The nominal walk under :data:`DIAGNOSIS`'s variants: falls, ZMP RMS, airborne steps."""
    tasks = [(e, setup, "walk", kwargs, 0) for _, setup, kwargs, engines in DIAGNOSIS for e in engines]
    results = iter(pool.map(run_episode, tasks, chunksize=1))
    rows, body = [], []
    for label, _, _, engines in DIAGNOSIS:
        row: dict[str, Any] = {"variant": label, **{e: next(results) for e in engines}}
        rows.append(row)
        cells = [
            f"{'fell' if row[e]['fell'] else 'stands'}, {row[e]['zmp_rms_mm']:.1f}" if e in row else "–"
            for e in ENGINES
        ]
        body.append([label, *cells])
    return table(["nominal walk, variant", "PyBullet: ZMP RMS mm", "MuJoCo: ZMP RMS mm"], body), rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", nargs="+", choices=list(MOTIONS), default=list(MOTIONS))
    ap.add_argument("--push-levels", type=float, nargs="+", default=[10.0], help="N·s")
    ap.add_argument("--seeds", type=int, default=3, help="seeds per pushed scenario")
    ap.add_argument("--nominal-tol-mm", type=float, default=1.0, help="ZMP RMS tolerance of nominal rows")
    ap.add_argument(
        "--diagnose", action="store_true", help="only the checks behind the disagreements (their own block)"
    )
    ap.add_argument("--quick", action="store_true", help="walk only, one push level (10 N·s), 2 seeds")
    ap.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--out", default="out/sim_to_sim")
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args()
    if not engine_available("mujoco"):
        print("sim_to_sim needs the mujoco extra: run `make setup-mujoco`", file=sys.stderr)
        return 2
    if args.quick:
        args.motions, args.push_levels, args.seeds = ["walk"], [10.0], 2
    seeds = list(range(args.seeds))
    start = time.perf_counter()
    if args.diagnose:
        return diagnosis_main(args, start)
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        rows = run_rows(pool, args.motions, scenario_list(args.push_levels), seeds, {})
    elapsed = time.perf_counter() - start
    text = markdown(rows, args.nominal_tol_mm)
    print(text)
    agree = sum(not disagreement(r["pybullet"], r["mujoco"], args.nominal_tol_mm) for r in rows)
    cpu_s = sum(CPU_S.values())
    print(f"{agree}/{len(rows)} rows agree within the seed spread; {elapsed:.0f} s, CPU {cpu_s:.0f} s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {
        **vars(args),
        "seeds": seeds,
        "machine": machine(),
        "commit": git_commit(),
        "elapsed_s": elapsed,
    }
    (out / "sim_to_sim.json").write_text(json.dumps({"rows": rows, "settings": settings}, indent=1))
    (out / "sim_to_sim.md").write_text(text + "\n")
    plot(rows, out / "sim_to_sim.png")
    if not args.no_doc:
        plot(rows, DOC_IMG)
        command = " ".join(["python scripts/sim_to_sim.py", *sys.argv[1:]])
        update_section(
            DOC,
            "sim_to_sim",
            "\n".join(
                [
                    "### The same episodes in both engines",
                    "",
                    f"`{command}` on {machine()}: {cpu_s / 60:.0f} min of CPU for the episodes "
                    f"(PyBullet {CPU_S['pybullet'] / 60:.0f}, MuJoCo {CPU_S['mujoco'] / 60:.0f}), the "
                    f"built-in motions {', '.join(args.motions)}, bare playback (`open_loop`), the torso "
                    f"compliance (`compensator`) and the DCM stabilizer (`dcm`), nominal and under "
                    f"lateral and sagittal pushes of {', '.join(f'{j:g}' for j in args.push_levels)} N·s "
                    f"on seeds {seeds} (means ± the half-width of their t 95 % intervals). 'disagree' "
                    f"names what differs beyond the seed spread (nominal rows, one episode: "
                    f"{args.nominal_tol_mm:g} mm of ZMP RMS, 1 mm of distance). {agree} of {len(rows)} "
                    "rows agree.",
                    "",
                    text,
                    "",
                    "![ZMP RMS error, MuJoCo against PyBullet](img/sim_to_sim.png)",
                ]
            ),
        )
    return 0


def diagnosis_main(args: argparse.Namespace, start: float) -> int:
    """``--diagnose``: :data:`DIAGNOSIS` on the nominal walk, into its own block."""
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        text, rows = diagnose(pool)
    elapsed = time.perf_counter() - start
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "diagnosis.json").write_text(json.dumps({"rows": rows, "machine": machine()}, indent=1))
    if not args.no_doc:
        update_section(
            DOC,
            "sim_to_sim_diagnosis",
            "\n".join(
                [
                    "### The checks behind the disagreements",
                    "",
                    f"`python scripts/sim_to_sim.py --diagnose` on {machine()}, {elapsed / 60:.0f} min: "
                    "the nominal walk with one setting changed at a time.",
                    "",
                    text,
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
