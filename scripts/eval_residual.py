"""The verdict on a trained residual: against its own base controller, on held-out seeds and scenarios.

Both arms play the policy's environment (:meth:`h5gym.rl.ResidualPolicy.make_env`: its base
controller with its recorded gains, its action space and observation): ``base`` with a zero
residual (the base alone, bit for bit), ``residual`` with the policy's deterministic action. Same
scenarios, same seeds. The seeds start at ``--seed`` (default 100000: training drew from seed 0 up
and evaluated on 10000 up), and the scenarios are outside the training distribution where it
matters: pushes of 0.2 s and of 0.05 s (training: 0.08-0.15 s), a floor friction of 0.4
(training: 0.5-1.2), each push at a time and in a direction drawn from the held-out seed.

Per scenario: falls with Wilson 95 % intervals; the nominal walk's ZMP RMS (mm); the largest push
survived (bisection to 1 N·s, random direction and time from the seed, ``--max-push-seeds``); and,
on one pushed episode, what the residual does around the push (``--trace``). Writes
``OUT/verdict.json`` and ``OUT/verdict.md``; with ``--doc`` also the block of ``--doc-name`` in
docs/benchmarks.md.

    python scripts/eval_residual.py --policy policies/walk_dcm_feet --engine pybullet --out out/verdict_pb
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit, machine, table, update_section

from h5gym.errors import H5GymError

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
#: The held-out scenarios: name -> H5MotionEnv kwargs (a push's time and direction from the seed).
SCENARIOS: dict[str, dict[str, Any]] = {
    "push 12 N·s, 0.2 s": {"push_impulse_Ns": 12.0, "push_duration_s": 0.2},
    "push 15 N·s, 0.2 s": {"push_impulse_Ns": 15.0, "push_duration_s": 0.2},
    "push 15 N·s, 0.05 s": {"push_impulse_Ns": 15.0, "push_duration_s": 0.05},
    "push 12 N·s, friction 0.4": {"push_impulse_Ns": 12.0, "push_duration_s": 0.1, "floor_friction": 0.4},
}
ARMS = ("base", "residual")

_POLICY: Any = None


def _policy(directory: str) -> Any:
    """The policy, loaded once per worker process (torch on one thread)."""
    global _POLICY
    if _POLICY is None:
        import torch

        from h5gym.rl import load_policy

        torch.set_num_threads(1)
        _POLICY = load_policy(directory)
    return _POLICY


def episode(task: tuple[str, str, str, dict[str, Any], int]) -> dict[str, Any]:
    """One episode (policy directory, engine, arm, kwargs, seed): fell, ZMP RMS, the largest |action|."""
    from h5gym.eval import rollout

    directory, engine, arm, kwargs, seed = task
    policy = _policy(directory)
    env = policy.make_env(engine=engine, **kwargs)
    try:
        record, _ = rollout(env, policy if arm == "residual" else None, seed=seed)
    finally:
        env.close()
    return {"fell": bool(record.fell), "zmp_rms_mm": float(record.zmp_rms_mm), "time_s": float(record.time_s)}


def largest_push(task: tuple[str, str, str, int]) -> float:
    """The largest push (N·s) the arm survives on the seed's episode (bisection)."""
    from h5gym.eval import max_push

    directory, engine, arm, seed = task
    policy = _policy(directory)
    return max_push(
        lambda kw: policy.make_env(engine=engine, **kw), seed, policy if arm == "residual" else None
    )


def trace(directory: str, engine: str, kwargs: dict[str, Any], seed: int) -> dict[str, Any]:
    """What the residual does around the push of one episode: its action (scaled: torso m, sole tilts
    rad) and the DCM margin, 0.1 s before to 0.6 s after the push, every 0.05 s."""
    policy = _policy(directory)
    env = policy.make_env(engine=engine, **kwargs)
    obs, info = env.reset(seed=seed)
    push = env.unwrapped.episode.pushes[0]
    cfg = env.unwrapped.config
    scales = np.r_[[cfg.action_scale_m] * 2, [cfg.foot_action_rad] * 4, [cfg.step_action_m] * 2]
    rows = []
    done = False
    while not done:
        action = policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        t = float(info["time_s"])
        if push.time_s - 0.1 <= t <= push.time_s + 0.6 and round(t * 200) % 10 == 0:
            n = len(action)
            rows.append(
                {
                    "t_from_push_s": round(t - push.time_s, 3),
                    "action_scaled": np.round(action * scales[:n], 4).tolist(),
                    "applied_torso_offset_mm": np.round(1e3 * info["torso_offset_m"], 1).tolist(),
                    "zmp_margin_mm": round(1e3 * float(info["zmp_margin_m"]), 1)
                    if math.isfinite(info["zmp_margin_m"])
                    else None,
                }
            )
    env.close()
    return {
        "push_force_N": push.force_N.tolist(),
        "push_time_s": push.time_s,
        "fell": bool(terminated),
        "rows": rows,
    }


def plot_curve(settings: dict[str, Any], path: Path) -> Path | None:
    """The learning curve of a policy's ``settings.json``: per row of its ``learning_curve``, the fall
    rate of the pushed training episodes, the curriculum's high end and the mean push; and the
    seeded evaluations' mean return against the base's. None without a curve."""
    import matplotlib.pyplot as plt

    from h5gym.plots import save_figure  # selects the Agg backend

    curve = settings.get("learning_curve") or []
    if not curve:
        return None
    steps = np.array([r["timesteps"] for r in curve]) / 1e3
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    rate = [r["pushed_falls"] / max(r["pushed_episodes"], 1) for r in curve]
    a.plot(steps, rate, "o-", label="falls / pushed training episodes")
    a.set_ylabel("fall rate")
    a.set_ylim(-0.02, 1.02)
    twin = a.twinx()
    twin.plot(steps, [r["curriculum_high_Ns"] for r in curve], "s--", color="C1", label="curriculum high end")
    twin.plot(steps, [r["mean_push_Ns"] for r in curve], "^:", color="C2", label="mean push")
    twin.set_ylabel("N·s")
    a.legend(loc="upper left")
    twin.legend(loc="upper right")
    evals = settings.get("eval_curve") or []
    if evals:
        b.plot(
            [e["timesteps"] / 1e3 for e in evals], [e["mean_reward"] for e in evals], "o-", label="residual"
        )
    if settings.get("eval_base"):
        b.axhline(settings["eval_base"]["mean_reward"], color="k", ls="--", label="base alone")
    b.plot(steps, [r["mean_return"] for r in curve], ".-", color="C3", label="training episodes")
    b.set_ylabel("return")
    b.set_xlabel("training steps (thousands)")
    b.legend()
    fig.suptitle(f"{settings.get('env_id')}: residual on {(settings.get('base') or {}).get('controller')}")
    save_figure(fig, path)
    plt.close(fig)
    return path


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", type=Path, required=True, help="the policy directory")
    p.add_argument("--engine", choices=("pybullet", "mujoco"), default="pybullet")
    p.add_argument("--episodes", type=int, default=12, help="seeds per pushed scenario")
    p.add_argument("--seed", type=int, default=100_000, help="first held-out seed")
    p.add_argument("--max-push-seeds", type=int, default=3)
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, default=Path("out/verdict"))
    p.add_argument("--doc", action="store_true", help="also write the block --doc-name of docs/benchmarks.md")
    p.add_argument("--doc-name", default="rl_verdict")
    return p.parse_args(argv)


def _falls(rows: list[dict[str, Any]]) -> tuple[int, int, tuple[float, float]]:
    from h5gym.eval import wilson

    k, n = sum(r["fell"] for r in rows), len(rows)
    return k, n, wilson(k, n)


def _cell(k: int, n: int, ci: tuple[float, float]) -> str:
    return f"{k}/{n} [{ci[0]:.2f}, {ci[1]:.2f}]"


def main(argv: list[str] | None = None) -> int:
    """Play both arms, write the verdict; the exit status."""
    args = parse_args(argv)
    try:
        import stable_baselines3  # noqa: F401
    except ModuleNotFoundError:
        print(
            "eval_residual: stable-baselines3 is not installed: install the rl extra with `make setup-rl`",
            file=sys.stderr,
        )
        return 2
    directory = str(args.policy)
    try:
        settings = _policy(directory).settings
        _policy(directory).make_env(engine=args.engine).close()
    except H5GymError as exc:
        print(f"eval_residual: {exc}", file=sys.stderr)
        return 2
    seeds = list(range(args.seed, args.seed + args.episodes))
    tasks: list[tuple[str, str, str, dict[str, Any], int]] = [
        (directory, args.engine, arm, {}, args.seed) for arm in ARMS
    ]
    keys = [("nominal", arm) for arm in ARMS]
    for name, kwargs in SCENARIOS.items():
        for seed in seeds:
            for arm in ARMS:
                tasks.append((directory, args.engine, arm, kwargs, seed))
                keys.append((name, arm))
    push_seeds = list(range(args.seed, args.seed + args.max_push_seeds))
    push_tasks = [(directory, args.engine, arm, seed) for seed in push_seeds for arm in ARMS]
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(episode, tasks))
        pushes = list(pool.map(largest_push, push_tasks))
    wall = time.perf_counter() - start
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for key, result in zip(keys, results, strict=True):
        by.setdefault(key, []).append(result)
    rows: list[list[object]] = []
    summary: dict[str, dict[str, dict[str, Any]]] = {}
    for name in ["nominal", *SCENARIOS]:
        cells = {arm: _falls(by[(name, arm)]) for arm in ARMS}
        zmp = {
            arm: float(np.mean([r["zmp_rms_mm"] for r in by[(name, arm)] if not r["fell"]] or [math.nan]))
            for arm in ARMS
        }
        summary[name] = {
            arm: {
                "falls": cells[arm][0],
                "episodes": cells[arm][1],
                "wilson95": cells[arm][2],
                "zmp_rms_mm": zmp[arm],
            }
            for arm in ARMS
        }
        rows.append([name, *(_cell(*cells[arm]) for arm in ARMS), *(f"{zmp[arm]:.1f}" for arm in ARMS)])
    pushed = {arm: [r for name in SCENARIOS for r in by[(name, arm)]] for arm in ARMS}
    pooled = {arm: _falls(pushed[arm]) for arm in ARMS}
    rows.append(["**all pushes**", *(_cell(*pooled[arm]) for arm in ARMS), "", ""])
    largest = {
        arm: [p for p, (_, _, a, _) in zip(pushes, push_tasks, strict=True) if a == arm] for arm in ARMS
    }
    kb, _, cib = pooled["base"]
    kr, _, cir = pooled["residual"]
    cut = 1.0 - kr / kb if kb else math.nan
    disjoint = cir[1] < cib[0]
    nominal_change = summary["nominal"]["residual"]["zmp_rms_mm"] - summary["nominal"]["base"]["zmp_rms_mm"]
    holds = cut >= 0.25 and disjoint and nominal_change <= 1.0
    first = next(iter(SCENARIOS))
    example = trace(directory, args.engine, SCENARIOS[first], seeds[0])
    verdict = {
        "policy": directory,
        "base": settings.get("base"),
        "actions": settings["env_kwargs"].get("actions", "torso"),
        "trained_engine": settings["env_kwargs"].get("engine", "pybullet"),
        "engine": args.engine,
        "seeds": seeds,
        "scenarios": SCENARIOS,
        "summary": summary,
        "pooled_pushes": {
            arm: {"falls": pooled[arm][0], "episodes": pooled[arm][1], "wilson95": pooled[arm][2]}
            for arm in ARMS
        },
        "fall_cut": cut,
        "intervals_disjoint": disjoint,
        "nominal_zmp_rms_change_mm": nominal_change,
        "target_holds": holds,
        "largest_push_Ns": {
            arm: {"seeds": push_seeds, "values": largest[arm], "mean": float(np.mean(largest[arm]))}
            for arm in ARMS
        },
        "trace": example,
        "wall_s": round(wall, 1),
        "command": "python scripts/eval_residual.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "git_commit": git_commit(),
        "machine": machine(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "verdict.json").write_text(json.dumps(verdict, indent=1) + "\n")
    body = "\n".join(
        [
            f"`{verdict['command']}` on {machine()}: policy trained on {verdict['trained_engine']}, "
            f"played on {args.engine}; base `{(settings.get('base') or {}).get('controller')}`, actions "
            f"`{verdict['actions']}`; held-out seeds {seeds[0]}-{seeds[-1]}; {len(tasks) + 0} episodes and "
            f"{len(push_tasks)} bisections in {wall / 60:.1f} min.",
            "",
            table(
                ["scenario", "falls, base [Wilson 95 %]", "falls, residual", "ZMP RMS mm, base", "residual"],
                rows,
            ),
            "",
            f"Largest push survived (N·s, seeds {push_seeds}): base {largest['base']} (mean "
            f"{np.mean(largest['base']):.1f}), residual {largest['residual']} "
            f"(mean {np.mean(largest['residual']):.1f}).",
            "",
            f"Falls under pushes cut by {100 * cut:.0f} % (target >= 25 %), intervals "
            f"{'disjoint' if disjoint else 'overlapping'}; nominal ZMP RMS change {nominal_change:+.1f} mm "
            f"(target <= +1 mm): target {'holds' if holds else 'does not hold'}.",
        ]
    )
    curve = plot_curve(settings, args.out / "learning_curve.png")
    if curve is not None and args.doc:
        import shutil

        image = ROOT / "docs" / "img" / f"rl_learning_curve_{args.policy.name}.png"
        shutil.copyfile(curve, image)
        body += f"\n\n![learning curve](img/{image.name})"
    (args.out / "verdict.md").write_text(body + "\n")
    print(body)
    if args.doc:
        update_section(DOC, args.doc_name, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
