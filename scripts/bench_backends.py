"""Throughput of the sweep backends: episodes/s on 1 and 2 workers, and the cost of a task.

For each backend (``process``, ``ray``; :mod:`h5gym.eval.backends`) and worker count: the wall time
of ``--episodes`` episodes of ``--motion`` (the compensator, a 10 N·s sagittal push on seeds 0,
1, ...; each worker builds the motion once, in a first warm-up task per worker that is not timed),
and of ``--noop`` tasks that do nothing (the backend's cost per task, ms). The floor is the same
episodes played in this process, one after the other, in the same run; the rows of every backend
are compared with it, bit for bit.

    python scripts/bench_backends.py --out out/bench_backends

Writes ``OUT/bench_backends.json`` and prints a Markdown table.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit, machine, table

from h5gym.eval import push_scenario
from h5gym.eval.backends import BACKENDS, make_backend, play_task, run_tasks
from h5gym.motion.builtin_files import motion_file_path


def noop(task: int) -> dict[str, Any]:
    """A task that does nothing."""
    return {"task": task}


def timed(
    backend_name: str, workers: int, tasks: list[Any], warmup: list[Any], n_noop: int
) -> dict[str, Any]:
    """Wall times of ``tasks`` and of ``n_noop`` no-op tasks on a fresh backend, after ``warmup``."""
    started = time.perf_counter()
    backend = make_backend(backend_name, workers)
    try:
        run_tasks(backend, noop, list(range(workers)), progress=False)  # start the workers
        start_s = time.perf_counter() - started
        run_tasks(backend, play_task, warmup, progress=False)  # each worker builds the motion
        t0 = time.perf_counter()
        rows = run_tasks(backend, play_task, tasks, desc=f"{backend_name} x{workers}")
        episodes_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_tasks(backend, noop, list(range(n_noop)), progress=False)
        noop_s = time.perf_counter() - t0
    finally:
        backend.close()
    return {"start_s": start_s, "episodes_s": episodes_s, "noop_s": noop_s, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    """Measure, print the table, write the JSON."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--motion", default="walk", help="built-in motion or motion file")
    p.add_argument("--episodes", type=int, default=4, help="episodes per measurement")
    p.add_argument("--noop", type=int, default=200, help="no-op tasks per measurement")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    p.add_argument("--out", type=Path, default=Path("out/bench_backends"))
    args = p.parse_args(argv)
    motion = str(motion_file_path(args.motion).resolve())
    kwargs = {"motion": motion, **push_scenario("sagittal", 10.0).kwargs}
    tasks = [("compensator", "H5Motion-v0", kwargs, seed, "") for seed in range(args.episodes)]
    warmup = [("compensator", "H5Motion-v0", {"motion": motion}, 0, "")] * max(args.workers)

    play_task(warmup[0])  # the floor: this process, motion built, one episode after the other
    t0 = time.perf_counter()
    floor_rows = [play_task(t) for t in tasks]
    floor_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(args.noop):
        noop(i)
    floor_noop_s = time.perf_counter() - t0

    results = []
    body = [["in this process (floor)", 1, f"{args.episodes / floor_s:.3f}", "1.00", "–", "–", "yes"]]
    for name in args.backends:
        for workers in args.workers:
            r = timed(name, workers, tasks, warmup[:workers], args.noop)
            same = r.pop("rows") == floor_rows
            rate = args.episodes / r["episodes_s"]
            per_task_ms = 1000.0 * (r["noop_s"] - floor_noop_s) / args.noop
            results.append({"backend": name, "workers": workers, **r, "same_rows": same})
            body.append(
                [
                    name,
                    workers,
                    f"{rate:.3f}",
                    f"{rate * floor_s / args.episodes:.2f}",
                    f"{per_task_ms:.2f}",
                    f"{r['start_s']:.1f}",
                    "yes" if same else "NO",
                ]
            )
    header = [
        "backend",
        "workers",
        "episodes/s",
        "× the floor",
        "cost per task, ms",
        "start, s",
        "rows = floor's",
    ]
    text = table(header, body)
    doc = {
        "results": results,
        "floor_s": floor_s,
        "floor_noop_s": floor_noop_s,
        "settings": {
            "motion": args.motion,
            "episodes": args.episodes,
            "noop": args.noop,
            "load_average": os.getloadavg(),
            "machine": machine(),
            "git_commit": git_commit(),
            "command": " ".join(
                ["python", "scripts/bench_backends.py", *(sys.argv[1:] if argv is None else argv)]
            ),
        },
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_backends.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(text)
    print(f"load average {os.getloadavg()[0]:.1f} at the end ({os.cpu_count()} cores)")
    return 0 if all(r["same_rows"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
