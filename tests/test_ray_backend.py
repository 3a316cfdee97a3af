"""The sweep backends (:mod:`h5gym.eval.backends`): the same rows from Ray tasks as from local
processes, and a task that raises reported in its place, not lost."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from h5gym.eval import NOMINAL, push_scenario, summarise
from h5gym.eval.backends import ATTEMPTS, ProcessBackend, RayBackend, is_failure, play_task, run_tasks

needs_ray = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason="the Ray backend needs the optional extra h5gym[ray]: make setup-ray",
)


@pytest.fixture(scope="module")
def ray_cluster() -> Iterator[Any]:
    """``ray.init(num_cpus=2)``: a one-node cluster on 127.0.0.1 for this module's tests."""
    from h5gym.eval.backends import start_local_cluster

    ray = start_local_cluster(2)
    # This module is not importable in Ray's workers: ship its functions (_raising) by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray
    ray.shutdown()


def sweep(motion: Path) -> list[tuple[str, str, dict[str, Any], int, str]]:
    """Four episodes of the short walk: the compensator and the DCM, a sagittal push on two seeds."""
    push = push_scenario("sagittal", 8.0)
    kwargs = {"motion": str(motion), **push.kwargs}
    return [(c, "H5Motion-v0", kwargs, seed, "") for c in ("compensator", "dcm") for seed in (0, 1)]


@needs_ray
@pytest.mark.slow
def test_ray_rows_are_the_process_rows(short_walk: Path, ray_cluster: Any) -> None:
    tasks = sweep(short_walk)
    backend = ProcessBackend(2)
    try:
        local = run_tasks(backend, play_task, tasks, progress=False)
    finally:
        backend.close()
    remote = run_tasks(RayBackend(2), play_task, tasks, progress=False)
    assert not any(is_failure(r) for r in local + remote)
    # The episodes differ from each other (seeds and controllers), so equality is not vacuous.
    assert len({r["zmp_rms_mm"] for r in local}) == len(tasks)
    assert remote == local
    push = push_scenario("sagittal", 8.0)
    for c in ("compensator", "dcm"):
        eps_l = [r for r, t in zip(local, tasks, strict=True) if t[0] == c]
        eps_r = [r for r, t in zip(remote, tasks, strict=True) if t[0] == c]
        assert summarise(c, "short_walk", push, [0, 1], eps_r) == summarise(
            c, "short_walk", push, [0, 1], eps_l
        )


def _raising(task: int) -> dict[str, Any]:
    """A task function that raises on task 1."""
    if task == 1:
        raise ValueError("no episode for task 1")
    return {"task": task}


@pytest.mark.parametrize("name", ["process", pytest.param("ray", marks=pytest.mark.slow)])
def test_a_task_that_raises_is_reported(name: str, request: pytest.FixtureRequest, short_walk: Path) -> None:
    if name == "ray":
        if importlib.util.find_spec("ray") is None:
            pytest.skip("the Ray backend needs the optional extra h5gym[ray]: make setup-ray")
        request.getfixturevalue("ray_cluster")
        backend: Any = RayBackend(2)
    else:
        backend = ProcessBackend(2)
    try:
        results = run_tasks(backend, _raising, [0, 1, 2], progress=False)
        # An unknown setup raises inside play_setup, in the worker, after the environment is chosen.
        bad = ("no_such_setup", "H5Motion-v0", {"motion": str(short_walk)}, 0, "")
        (played,) = run_tasks(backend, play_task, [bad], progress=False)
    finally:
        backend.close()
    assert results[0] == {"task": 0} and results[2] == {"task": 2}
    assert is_failure(results[1])
    assert results[1]["task"] == 1
    assert results[1]["error"] == "ValueError: no episode for task 1"
    assert is_failure(played) and "unknown controller 'no_such_setup'" in played["error"]
    assert ATTEMPTS == 2


def test_a_failed_episode_is_counted_in_its_row() -> None:
    episodes = [
        {"fell": True, "zmp_rms_mm": 10.0, "support_margin_min_mm": 1.0, "distance_m": 0.1, "time_s": 1.0},
        {"failed": True, "error": "ValueError: boom", "task": [0]},
    ]
    row = summarise("compensator", "walk", NOMINAL, [0, 1], episodes)
    assert (row["episodes"], row["falls"], row["failed"], row["errors"]) == (1, 1, 1, ["ValueError: boom"])
    assert row["zmp_rms_mm"] == 10.0
    clean = summarise("compensator", "walk", NOMINAL, [0], episodes[:1])
    assert "failed" not in clean and "errors" not in clean


def test_without_ray_the_backend_is_one_line_naming_the_target(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from h5gym.eval.backends import BackendUnavailableError, make_backend

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(BackendUnavailableError, match=r"make setup-ray"):
        make_backend("ray", 1)
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "scripts"))
    import benchmark

    args = ["--backend", "ray", "--controllers", "input", "--motions", "walk", "--out", str(tmp_path)]
    assert benchmark.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "benchmark: the ray backend needs Ray: install it with `make setup-ray` (the extra h5gym[ray])"
    ]
    assert list(tmp_path.iterdir()) == []
