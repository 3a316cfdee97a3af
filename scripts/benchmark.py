"""Benchmark: the controllers of the H5 environments on the same seeds and perturbations.

Controllers (``--controllers``, default all; each a way of playing a built-in motion in its
registered environment, :mod:`h5gym.eval.setups`):

- ``input``: the statically stable input motion played at speed, bare (``equilibrate=False``,
  ``controller=None``);
- ``open_loop``: the equilibrated motion, bare (``controller=None``);
- ``compensator``: the equilibrated motion with the paper's torso compliance
  (``controller="torso_compliance"``, the default);
- ``residual``: the compensator plus the committed RL residual (``--policy``, deterministic, with its
  ``VecNormalize`` statistics and its training's compensator gains).

Scenarios: nominal; lateral and sagittal pushes on the torso of increasing impulse (time and sign
from the seed); an early touchdown (a box of ``--floor-error-mm`` under one landing); link-mass error
(every link's mass × U(1 ± e)); sensor noise. Every controller plays the same seeds, so the same
pushes, landings and mass draws. A nominal episode has no randomness and is played once.

Per row: episodes, falls (Wilson 95 % interval), and over episodes (t 95 % intervals) the RMS of the
horizontal distance between the measured and the desired ZMP (mm), the minimum support margin of the
measured ZMP (mm; 0 is on the edge of the support polygon) and the distance walked (m, torso
displacement along the planned one; :class:`h5gym.eval.EpisodeRecord` defines them all).
``--max-push`` adds the largest push each controller survives, by bisection over the impulse
(direction and time from the seed).

    python scripts/benchmark.py                      # full set: OUT and docs/benchmarks.md, docs/img
    python scripts/benchmark.py --quick --out DIR    # a few minutes: OUT only
    python scripts/benchmark.py --max-push           # also the maximum survived push

Writes ``OUT/controllers.json`` (``{"rows": [...], "max_push": [...], "settings": {...}}``),
``OUT/controllers.md`` and ``OUT/falls_vs_push.png``; the full run also updates the ``controllers``
section of docs/benchmarks.md and ``docs/img/benchmark_falls_vs_push.png``. Episodes run in
``--jobs`` processes (default: the CPU count), or as the tasks of a Ray cluster with ``--backend
ray`` (a one-node cluster of ``--jobs`` CPUs, or the one at ``--address``; the same rows,
docs/scaling.md). A task that fails twice is a failed episode of its row, never dropped.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit, machine, table, update_section

from h5gym.controllers import OnlineGains
from h5gym.envs import BUILTIN_ENVS
from h5gym.eval import (
    CONFIDENCE,
    DEFAULT_SETUPS,
    NOMINAL,
    SETUPS,
    capture_point_limit,
    play_setup,
    push_scenario,
    scenarios,
    setup_env,
    setup_policy,
    summarise,
)
from h5gym.eval import max_push as max_push_of
from h5gym.eval.backends import BACKENDS, Backend, BackendUnavailableError, is_failure, make_backend
from h5gym.eval.push import MAX_PUSH_NS, MAX_PUSH_TOL_NS, MIN_SWING_S
from h5gym.eval.scenarios import PUSH_LEVELS_NS

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
DOC_IMG = ROOT / "docs" / "img" / "benchmark_falls_vs_push.png"
DEFAULT_POLICY = ROOT / "policies" / "walk_residual"
MOTIONS = {motion: env_id for env_id, motion in BUILTIN_ENVS.items()}
#: Horizontal spacing of the controllers' points at one impulse in the plot, N·s, and their markers.
PLOT_DODGE_NS = 0.6
PLOT_MARKERS = ("s", "^", "o", "D", "v", "P", "X", "*")
#: The setup (row label) of each base controller a residual is trained on.
BASE_SETUPS = {"torso_compliance": "compensator", "dcm": "dcm", "online": "online", "none": "open_loop"}


# --------------------------------------------------------------------------------------------------
# tasks of the worker processes (their function names and tuples are the keys of OUT/episodes.jsonl)


def run_episode(task: tuple[str, str, dict[str, Any], int, str]) -> dict[str, Any]:
    """One episode of (controller, motion, scenario kwargs, seed, policy directory); its metrics."""
    controller, motion, kwargs, seed, policy_dir = task
    return play_setup(controller, MOTIONS[motion], kwargs, seed, policy_dir)


def max_push(task: tuple[str, str, int, str]) -> dict[str, Any]:
    """Largest impulse (N·s, direction ``any``) the controller survives on one seed, by bisection."""
    controller, motion, seed, policy_dir = task
    impulse = max_push_of(
        lambda kwargs: setup_env(controller, MOTIONS[motion], kwargs, policy_dir),
        seed,
        setup_policy(controller, policy_dir),
    )
    limit = capture_point_limit(
        lambda kwargs: setup_env("open_loop", MOTIONS[motion], kwargs, policy_dir), seed
    )
    return {"controller": controller, "motion": motion, "seed": seed, "max_push_Ns": impulse, **limit}


def run_logged(
    backend: Backend, fn: Any, tasks: list[tuple[Any, ...]], log: Path, desc: str
) -> tuple[list[dict[str, Any]], int]:
    """``fn`` over ``tasks`` on ``backend`` (:mod:`h5gym.eval.backends`), results in task order.

    Each result is appended to ``log`` (JSON lines) as it arrives; tasks whose result is already
    there (an interrupted run, ``--resume``) are not run again, except those that had failed. The
    policy directory (the last element of a task) is not part of a task's key. Returns the
    results and how many of them were run now (the others came from the log).
    """
    done: dict[str, dict[str, Any]] = {}
    if log.exists():
        for line in log.read_text().splitlines():
            record = json.loads(line)
            if not is_failure(record["result"]):
                done[record["key"]] = record["result"]
    keys = [json.dumps([fn.__name__, *task[:-1]], sort_keys=True) for task in tasks]
    todo = [(k, t) for k, t in zip(keys, tasks, strict=True) if k not in done]
    with log.open("a") as f:
        results = backend.imap(fn, [t for _, t in todo])
        for (key, _), result in tqdm(
            zip(todo, results, strict=True), total=len(todo), desc=desc, mininterval=10
        ):
            done[key] = result
            f.write(json.dumps({"key": key, "result": result}) + "\n")
            f.flush()
    return [done[k] for k in keys], len(todo)


# --------------------------------------------------------------------------------------------------
# report


def _fmt(value: float | None, ci: list[float] | None, digits: int) -> str:
    if value is None:
        return "–"
    if ci is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    header = [
        "motion",
        "scenario",
        "controller",
        "episodes",
        "falls",
        "fall rate [95 % CI]",
        "ZMP RMS error, mm",
        "min support margin, mm",
        "distance, m",
    ]
    body = [
        [
            r["motion"],
            r["scenario"],
            r["controller"],
            r["episodes"] if not r.get("failed") else f"{r['episodes']} (+{r['failed']} failed)",
            r["falls"],
            f"{r['fall_rate']:.2f} [{r['fall_rate_ci'][0]:.2f}, {r['fall_rate_ci'][1]:.2f}]",
            _fmt(r["zmp_rms_mm"], r["zmp_rms_mm_ci"], 1),
            _fmt(r["support_margin_min_mm"], r["support_margin_min_mm_ci"], 1),
            _fmt(r["distance_m"], r["distance_m_ci"], 2),
        ]
        for r in rows
    ]
    return table(header, body)


def max_push_table(
    results: list[dict[str, Any]], motions: list[str]
) -> tuple[str, dict[str, dict[str, float]]]:
    """Mean (over seeds) maximum survived push per controller and motion, N·s, as Markdown; and the
    mean of each survived push over its no-step limit J_max (:func:`h5gym.eval.capture_point_limit`),
    over the pushes whose J_max is positive (the DCM inside the support polygon at the push)."""
    means: dict[str, dict[str, float]] = {}
    for c in SETUPS:
        for m in motions:
            values = [r["max_push_Ns"] for r in results if r["controller"] == c and r["motion"] == m]
            if values:
                means.setdefault(c, {})[m] = float(np.mean(values))
    header = ["controller", *motions, "mean over motions", "share of the no-step limit J_max"]
    body = []
    for c in SETUPS:
        if c not in means:
            continue
        shares = [
            r["max_push_Ns"] / r["capture_limit_Ns"]
            for r in results
            if r["controller"] == c and r.get("capture_limit_Ns", 0.0) > 0.0
        ]
        share = f"{np.mean(shares):.2f} ({len(shares)} pushes with J_max > 0)" if shares else "–"
        body.append(
            [c, *(f"{means[c][m]:.1f}" for m in motions), f"{np.mean(list(means[c].values())):.1f}", share]
        )
    # Figures of the plan (LIPM, h5gym.eval.push): the same for every controller of a seed.
    for key, label in (
        ("capture_limit_Ns", "no-step limit J_max (the plan)"),
        ("one_step_limit_Ns", "one-step limit, the plan's step"),
        ("step_limit_Ns", f"one-step limit, foothold moved ≤ {OnlineGains().max_step_shift_m:g} m"),
        ("walk_limit_Ns", "walk-on limit, the plan's steps"),
        ("walk_step_limit_Ns", f"walk-on limit, footholds moved ≤ {OnlineGains().max_step_shift_m:g} m"),
        (
            "timed_step_limit_Ns",
            f"one-step limit, re-timed (swing ≥ {MIN_SWING_S:g} s) within the legs' reach",
        ),
        (
            "timed_walk_limit_Ns",
            f"walk-on limit, steps re-timed (≥ {MIN_SWING_S:g} s) within the legs' reach",
        ),
    ):
        limits = {m: {r["seed"]: r[key] for r in results if r["motion"] == m and key in r} for m in motions}
        if all(limits.values()):
            per_motion = [float(np.mean(list(limits[m].values()))) for m in motions]
            body.append([label, *(f"{v:.1f}" for v in per_motion), f"{np.mean(per_motion):.1f}", ""])
    return table(header, body), means


def _compare(res: dict[str, Any], comp: dict[str, Any]) -> str:
    """One row's residual against compensator: falls (and whether the intervals are disjoint)."""
    disjoint = (
        res["fall_rate_ci"][1] < comp["fall_rate_ci"][0] or comp["fall_rate_ci"][1] < res["fall_rate_ci"][0]
    )
    return (
        f"{res['motion']}/{res['scenario']} ({comp['falls']}/{comp['episodes']} → "
        f"{res['falls']}/{res['episodes']}{', intervals disjoint' if disjoint else ''})"
    )


def verdict(rows: list[dict[str, Any]], trained_motion: str | None, base: str = "compensator") -> str:
    """Sentences comparing the residual with its base controller's rows (``base``, a setup name:
    the compensator by default), generated from the rows.

    Motions on which every controller falls at the start of the nominal episode are left out
    (their rows say nothing about the controllers); the motion the residual was trained on and
    the others (a transfer it was not trained for) are counted apart.
    """
    key = {(r["controller"], r["motion"], r["scenario"]): r for r in rows}
    motions = list(dict.fromkeys(r["motion"] for r in rows))
    broken = [
        m
        for m in motions
        if all((key[(c, m, "nominal")]["time_s"] or 0.0) < 0.1 for c in SETUPS if (c, m, "nominal") in key)
    ]
    lines = []
    if broken:
        lines.append(
            f"Every controller falls within 0.1 s of the start of the nominal {', '.join(broken)}: the robot "
            "does not settle in the first posture, so those rows say nothing about the controllers and are "
            "left out below."
        )
    groups = [
        ("the motion it was trained on", [m for m in motions if m == trained_motion]),
        ("the other motions (not trained on)", [m for m in motions if m != trained_motion]),
    ]
    for title, group in groups:
        pairs = [
            (key[("residual", m, sc)], key[(base, m, sc)])
            for (c, m, sc) in key
            if c == "residual" and m in group and m not in broken and (base, m, sc) in key
        ]
        if not pairs:
            continue
        better = sorted(
            (r["fall_rate"] - c["fall_rate"], _compare(r, c))
            for r, c in pairs
            if r["falls"] * c["episodes"] < c["falls"] * r["episodes"]
        )
        worse = sorted(
            (
                (r["fall_rate"] - c["fall_rate"], _compare(r, c))
                for r, c in pairs
                if r["falls"] * c["episodes"] > c["falls"] * r["episodes"]
            ),
            reverse=True,
        )
        falls_r, falls_c = sum(r["falls"] for r, _ in pairs), sum(c["falls"] for _, c in pairs)
        episodes = sum(r["episodes"] for r, _ in pairs)
        standing = [
            (r["zmp_rms_mm"] - c["zmp_rms_mm"], r, c)
            for r, c in pairs
            if not (r["falls"] or c["falls"]) and r["zmp_rms_mm"] is not None and c["zmp_rms_mm"] is not None
        ]
        lines += [
            "",
            f"Residual against {base} on {title} ({', '.join(group)}), {len(pairs)} scenarios, "
            f"{episodes} episodes per controller: {falls_r} falls against {falls_c}.",
            f"- Fewer falls in {len(better)}: " + ("; ".join(t for _, t in better) or "none") + ".",
            f"- More falls in {len(worse)}: " + ("; ".join(t for _, t in worse) or "none") + ".",
            f"- As many in {len(pairs) - len(better) - len(worse)}.",
        ]
        if standing:
            lower = sum(x[0] < 0 for x in standing)
            _, r, c = max(standing, key=lambda x: abs(x[0]))
            changes = [x[0] for x in standing]
            lines.append(
                f"- Where neither fell ({len(standing)} scenarios) the ZMP RMS error is lower with the "
                f"residual in {lower} and higher in {len(standing) - lower}: residual minus compensator "
                f"{float(np.median(changes)):+.1f} mm in the median scenario, "
                f"{float(np.mean(changes)):+.1f} mm on average (largest change: "
                f"{r['motion']}/{r['scenario']}, {c['zmp_rms_mm']:.1f} → {r['zmp_rms_mm']:.1f} mm)."
            )
    return "\n".join(lines).strip() or "No residual rows."


def gains_note(residual_gains: dict[str, float] | None, policy_settings: dict[str, Any]) -> str:
    """Which policy the residual rows play, and whether its compensator is the one of the
    ``compensator`` rows of its motion (the defaults, or the motion file's ``controller:`` block)."""
    from h5gym.envs import motion_controller_gains
    from h5gym.wrappers import DEFAULT_GAINS

    motion = BUILTIN_ENVS.get(policy_settings.get("env_id", ""), "walk")
    compensator = {**DEFAULT_GAINS, **motion_controller_gains(motion, "torso_compliance")}
    same = residual_gains is None or residual_gains == compensator
    return (
        f"Residual: `{policy_settings.get('command')}` ({policy_settings.get('timesteps')} steps), "
        "deterministic, on the compensator gains it was trained with"
        + (
            ", which are those of the `compensator` rows."
            if same
            else f" ({residual_gains}); the `compensator` rows of {motion} use {compensator}."
        )
    )


def plot(rows: list[dict[str, Any]], motions: list[str], paths: list[Path]) -> None:
    """Fall rate against push impulse, per motion (rows) and direction (columns), one line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directions = ["lateral", "sagittal"]
    controllers = [c for c in SETUPS if any(r["controller"] == c for r in rows)]
    fig, axes = plt.subplots(
        len(motions), 2, figsize=(9, 2.6 * len(motions)), squeeze=False, sharex=True, sharey=True
    )
    for i, motion in enumerate(motions):
        for j, direction in enumerate(directions):
            ax = axes[i][j]
            for k, c in enumerate(controllers):
                pts = sorted(
                    (r["push_impulse_Ns"], r["fall_rate"], r["fall_rate_ci"])
                    for r in rows
                    if r["controller"] == c
                    and r["motion"] == motion
                    and (r["push_direction"] == direction or r["scenario"] == "nominal")
                )
                if not pts:
                    continue
                # Side by side around each impulse, so that equal fall rates do not hide each other.
                x = np.array([p[0] for p in pts]) + PLOT_DODGE_NS * (k - 0.5 * (len(controllers) - 1))
                y = np.array([p[1] for p in pts])
                err = np.array([[p[1] - p[2][0], p[2][1] - p[1]] for p in pts]).T
                ax.errorbar(
                    x,
                    y,
                    yerr=err,
                    marker=PLOT_MARKERS[SETUPS.index(c) % len(PLOT_MARKERS)],
                    capsize=2,
                    label=c,
                    alpha=0.85,
                )
            ax.set_title(f"{motion}, {direction} push", fontsize=9)
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
            if i == len(motions) - 1:
                ax.set_xlabel("push impulse, N·s")
            if j == 0:
                ax.set_ylabel("fall rate")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------------------------------
# main


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="walk only, nominal and one push level, a few episodes; writes OUT only",
    )
    p.add_argument("--out", type=Path, default=Path("out/benchmark"))
    p.add_argument(
        "--controllers",
        nargs="+",
        choices=SETUPS,
        default=list(DEFAULT_SETUPS),
        help="the setups compared (h5gym.eval.setups), in this order",
    )
    p.add_argument("--policy", type=Path, default=DEFAULT_POLICY, help="the residual policy's directory")
    p.add_argument(
        "--motions",
        nargs="+",
        choices=sorted(MOTIONS),
        default=None,
        help="motions (default: all; quick: walk)",
    )
    p.add_argument("--episodes", type=int, default=None, help="seeds per scenario (default 6; quick: 3)")
    p.add_argument("--seed", type=int, default=0, help="first seed")
    p.add_argument(
        "--push-levels",
        type=float,
        nargs="+",
        default=None,
        help=f"push impulses, N·s (default {list(PUSH_LEVELS_NS)}; quick: 10 sagittal)",
    )
    p.add_argument("--floor-error-mm", type=float, default=10.0, help="height of the early-touchdown box, mm")
    p.add_argument("--mass-error", type=float, default=0.1, help="link-mass error e (masses × U(1 ± e))")
    p.add_argument("--max-push", action="store_true", help="also the maximum survived push, by bisection")
    p.add_argument(
        "--max-push-seeds",
        type=int,
        default=3,
        help="seeds per motion of --max-push (from --seed on, whatever --episodes)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (ray: CPUs of its local cluster)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="process",
        help="where episodes run: local processes, or Ray tasks (make setup-ray; docs/scaling.md)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="with --backend ray: an existing cluster (auto, HOST:PORT, ray://HOST:10001); "
        "default: a one-node cluster on 127.0.0.1",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the episodes of OUT/episodes.jsonl from an interrupted run",
    )
    p.add_argument("--no-doc", action="store_true", help="do not update docs/ (full run)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and write its files; return the exit status."""
    args = parse_args(argv)
    controllers = [c for c in SETUPS if c in args.controllers]
    residual = "residual" in controllers
    if residual and not (args.policy / "model.zip").is_file():
        print(
            f"benchmark: no residual policy in {args.policy} (train one with scripts/train_residual.py)",
            file=sys.stderr,
        )
        return 2
    base_setup = "compensator"
    if residual:
        from h5gym.rl.policy import policy_base

        trained_base = policy_base(json.loads((args.policy / "settings.json").read_text()))
        base_setup = BASE_SETUPS.get(trained_base, trained_base)
        if base_setup not in controllers:
            print(
                f"benchmark: the policy {args.policy} was trained on base {trained_base!r}: compare it with "
                f"its base (--controllers {base_setup} residual), not with {', '.join(controllers)}",
                file=sys.stderr,
            )
            return 2
    motions = args.motions or (["walk"] if args.quick else list(MOTIONS))
    n_seeds = args.episodes or (3 if args.quick else 6)
    seeds = list(range(args.seed, args.seed + n_seeds))
    if args.quick:
        levels = args.push_levels or [10.0]
        chosen = [NOMINAL, *(push_scenario("sagittal", j) for j in levels)]
    else:
        chosen = scenarios(args.push_levels or PUSH_LEVELS_NS, args.floor_error_mm, args.mass_error)
    policy = str(args.policy)
    tasks, index = [], []
    for motion in motions:
        for scenario in chosen:
            for controller in controllers:
                for seed in seeds if scenario.seeded else seeds[:1]:
                    tasks.append((controller, motion, scenario.kwargs, seed, policy))
                    index.append((controller, motion, scenario.name))
    if args.address is not None and args.backend != "ray":
        print("benchmark: --address goes with --backend ray", file=sys.stderr)
        return 2
    try:
        backend = make_backend(args.backend, args.jobs, args.address)
    except BackendUnavailableError as exc:
        print(f"benchmark: {exc}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    commit = git_commit()  # the code the episodes run, not what HEAD is when they end
    where = "processes" if args.backend == "process" else "Ray CPUs"
    print(f"benchmark: {len(tasks)} episodes on {backend.workers} {where}", flush=True)
    # The --max-push seeds are their own range (the episodes' seeds and then more when asked for).
    push_seeds = range(args.seed, args.seed + args.max_push_seeds)
    push_tasks = [(c, m, s, policy) for m in motions for c in controllers for s in push_seeds]
    args.out.mkdir(parents=True, exist_ok=True)
    log = args.out / "episodes.jsonl"
    if not args.resume:
        log.unlink(missing_ok=True)
    try:
        results, ran = run_logged(backend, run_episode, tasks, log, "episodes")
        push_results, _ = (
            run_logged(backend, max_push, push_tasks, log, "max push") if args.max_push else ([], 0)
        )
    finally:
        backend.close()
    wall_s = time.perf_counter() - started
    failed_pushes = [r for r in push_results if is_failure(r)]
    push_results = [r for r in push_results if not is_failure(r)]

    rows = []
    for motion in motions:
        for scenario in chosen:
            for controller in controllers:
                eps = [
                    r for r, k in zip(results, index, strict=True) if k == (controller, motion, scenario.name)
                ]
                rows.append(
                    summarise(controller, motion, scenario, seeds if scenario.seeded else seeds[:1], eps)
                )
    policy_settings = json.loads((args.policy / "settings.json").read_text()) if residual else {}
    trained_motion = BUILTIN_ENVS.get(policy_settings.get("env_id", ""))
    settings = {
        "quick": args.quick,
        "controllers": controllers,
        "motions": motions,
        "seeds": seeds,
        "scenarios": {s.name: s.kwargs for s in chosen},
        "policy": policy_settings.get("command"),
        "policy_timesteps": policy_settings.get("timesteps"),
        "residual_compensator_gains": policy_settings.get("env_kwargs", {}).get("compensator_gains"),
        "confidence": CONFIDENCE,
        "episodes_total": len(tasks),
        "wall_time_s": round(wall_s, 1),
        "episodes_run_now": ran,
        "jobs": args.jobs,
        "backend": args.backend,
        "machine": machine(),
        "git_commit": commit,
        "command": " ".join(["python", "scripts/benchmark.py", *(sys.argv[1:] if argv is None else argv)]),
    }
    doc = {"rows": rows, "max_push": push_results, "settings": settings}
    (args.out / "controllers.json").write_text(json.dumps(doc, indent=1) + "\n")

    text = [
        f"`{settings['command']}` on {settings['machine']}: {len(tasks)} episodes"
        + (f" ({len(tasks) - ran} of them from the log of an earlier run)" if ran < len(tasks) else "")
        + f", {wall_s / 60:.1f} min; "
        f"seeds {seeds[0]}–{seeds[-1]} (nominal: one episode, it has no randomness); intervals "
        f"{100 * CONFIDENCE:g} % (Wilson for the fall rate, t for the means over episodes).",
        "",
        *([gains_note(settings["residual_compensator_gains"], policy_settings), ""] if residual else []),
        markdown_table(rows),
        "",
        verdict(rows, trained_motion, base_setup),
    ]
    failed = [(r, e) for r in rows for e in r.get("errors", [])]
    if failed or failed_pushes:
        text += ["", "Failed twice (not in the figures above):"]
        text += [f"- {r['controller']}/{r['motion']}/{r['scenario']}: {e}" for r, e in failed]
        text += [f"- max push {f['task'][:3]}: {f['error']}" for f in failed_pushes]
    if push_results:
        push_md, _ = max_push_table(push_results, motions)
        text += [
            "",
            f"Largest push survived (N·s, direction and time from the seed, bisection to "
            f"{MAX_PUSH_TOL_NS:g} N·s in [0, {MAX_PUSH_NS:g}], mean over {len(push_seeds)} seeds):",
            "",
            push_md,
        ]
    body = "\n".join(text)
    (args.out / "controllers.md").write_text(body + "\n")
    images = [args.out / "falls_vs_push.png"]
    if not args.quick and not args.no_doc:
        images.append(DOC_IMG)
        update_section(
            DOC,
            "controllers",
            "## Controllers: input, open loop, compensator, RL residual\n\n"
            + body
            + f"\n\n![falls against push impulse](img/{DOC_IMG.name})",
        )
    plot(rows, motions, images)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
