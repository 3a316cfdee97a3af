"""Where a sweep of episodes runs: local worker processes or the tasks of a Ray cluster.

A sweep is a function ``fn(task) -> dict`` (one episode, one bisection...) over a list of tasks;
each task builds its own environment in the worker that runs it (a PyBullet client cannot cross
processes), so the result of a task depends on the task alone and the two backends give the same
results, bit for bit, for the same tasks.

- ``process`` (:class:`ProcessBackend`): a :class:`multiprocessing.Pool` of ``jobs`` processes on
  this machine, the default;
- ``ray`` (:class:`RayBackend`): one Ray task per item, on a one-node cluster started here
  (:func:`start_local_cluster`: ``ray.init(num_cpus=jobs)`` listening on 127.0.0.1, no
  dashboard) or on an existing cluster (``address``, e.g. ``ray://head:10001`` or ``auto``).
  Ray is the optional extra ``h5gym[ray]`` (``make setup-ray``).

A task that raises is run once more (:data:`ATTEMPTS` in all); a task that fails every attempt
gives a failure record (:func:`failure`, ``{"failed": True, "error": ..., "task": ...}``) in its
place, so that a sweep always returns one result per task. Workers are reused from task to task,
so each builds the motions it plays (and the motion cache of :func:`h5gym.envs.plan.load_plan`)
once.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

from tqdm.auto import tqdm

from h5gym.errors import H5GymError
from h5gym.eval.setups import play_setup

#: Attempts per task: the first and one retry.
ATTEMPTS = 2
#: The backends by name.
BACKENDS = ("process", "ray")
#: Environment variables the Ray workers get from the driver (the motion cache, thread counts).
WORKER_ENV = ("H5GYM_CACHE", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: A task's function: the task (a tuple of plain values) -> its result (a JSON-able dict).
TaskFn = Callable[[Any], dict[str, Any]]


class BackendUnavailableError(H5GymError):
    """The chosen backend needs an optional extra that is not installed."""


def failure(task: Any, error: BaseException | str) -> dict[str, Any]:
    """The record that stands for a task that failed every attempt: its error as one line."""
    text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
    return {"failed": True, "error": text.strip().splitlines()[-1] if text.strip() else text, "task": task}


def is_failure(result: dict[str, Any]) -> bool:
    """Whether ``result`` is a :func:`failure` record."""
    return bool(result.get("failed"))


def play_task(task: tuple[str, str, dict[str, Any], int, str]) -> dict[str, Any]:
    """One episode of (setup, environment id, H5MotionEnv kwargs, seed, policy directory): its
    metrics (:func:`h5gym.eval.play_setup`). A task function both backends can ship by name."""
    setup, env_id, kwargs, seed, policy_dir = task
    return play_setup(setup, env_id, kwargs, seed, policy_dir)


def attempt(fn: TaskFn, task: Any) -> dict[str, Any]:
    """``fn(task)``, tried :data:`ATTEMPTS` times; the last error's :func:`failure` record."""
    error: BaseException | None = None
    for _ in range(ATTEMPTS):
        try:
            return fn(task)
        except Exception as exc:  # a task's error is reported in its row, not raised
            error = exc
    assert error is not None
    return failure(task, error)


class Backend(Protocol):
    """Runs a task function over tasks; results in task order, one per task."""

    #: The backend's name (:data:`BACKENDS`).
    name: str
    #: How many tasks run at once.
    workers: int

    def imap(self, fn: TaskFn, tasks: Sequence[Any]) -> Iterator[dict[str, Any]]:
        """The results of ``fn`` over ``tasks``, in task order, as they come."""
        ...

    def close(self) -> None:
        """Release the workers (and the Ray cluster this backend started)."""
        ...


class ProcessBackend:
    """``jobs`` local worker processes (:class:`multiprocessing.Pool`), started on first use."""

    name = "process"

    def __init__(self, jobs: int) -> None:
        self.workers = max(1, int(jobs))
        self._pool: Any = None

    def imap(self, fn: TaskFn, tasks: Sequence[Any]) -> Iterator[dict[str, Any]]:
        """``fn`` over ``tasks`` in the pool, each task retried once in its worker."""
        if self._pool is None:
            self._pool = multiprocessing.Pool(self.workers)
        yield from self._pool.imap(functools.partial(attempt, fn), tasks)

    def close(self) -> None:
        """Stop the worker processes."""
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None


#: Set before Ray is imported, this makes a cluster started here take the loopback address as its
#: node address, so that its servers listen on 127.0.0.1 only (Ray's single-machine mode, by default
#: on macOS and Windows; on Linux Ray would bind to the machine's network address).
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def import_ray(local: bool = True) -> Any:
    """The ``ray`` module; with ``local`` (a cluster to start here), in single-machine mode
    (:data:`LOOPBACK_ENV`) unless Ray was imported before.

    Raises:
        BackendUnavailableError: Ray is not installed (one line naming ``make setup-ray``).
    """
    if local and "ray" not in sys.modules:
        for key, value in LOOPBACK_ENV.items():
            os.environ.setdefault(key, value)
    try:
        import ray
    except ImportError:
        raise BackendUnavailableError(
            "the ray backend needs Ray: install it with `make setup-ray` (the extra h5gym[ray])"
        ) from None
    return ray


def start_local_cluster(num_cpus: int) -> Any:
    """``ray.init(num_cpus=num_cpus)``: a one-node cluster on 127.0.0.1, without the dashboard,
    its workers given :data:`WORKER_ENV` from this process. Returns the ``ray`` module."""
    ray = import_ray(local=True)
    env = {k: os.environ[k] for k in WORKER_ENV if k in os.environ}
    ray.init(
        num_cpus=num_cpus,
        include_dashboard=False,
        runtime_env={"env_vars": env} if env else None,
        log_to_driver=False,
    )
    return ray


class RayBackend:
    """One Ray task per item, retried once by Ray (``max_retries=1, retry_exceptions=True``: an
    exception or a lost worker).

    Args:
        jobs: CPUs of the one-node cluster started here (ignored with ``address``).
        address: an existing cluster (``auto``, ``HOST:PORT`` or ``ray://HOST:10001``); None
            starts a one-node cluster on this machine, on 127.0.0.1 without the dashboard.

    A cluster already initialised in this process (``ray.is_initialized()``, e.g. by a test) is
    used as it is and left running.
    """

    name = "ray"

    def __init__(self, jobs: int, address: str | None = None) -> None:
        ray = self.ray = import_ray(local=address is None)
        self._started = False
        if not ray.is_initialized():
            if address is None:
                start_local_cluster(max(1, int(jobs)))
            else:
                env = {k: os.environ[k] for k in WORKER_ENV if k in os.environ}
                ray.init(address=address, runtime_env={"env_vars": env} if env else None, log_to_driver=False)
            self._started = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def imap(self, fn: TaskFn, tasks: Sequence[Any]) -> Iterator[dict[str, Any]]:
        """``fn`` over ``tasks`` as Ray tasks of one CPU each; results in task order."""
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=ATTEMPTS - 1, retry_exceptions=True)(fn)
        refs = [remote.remote(task) for task in tasks]
        for task, ref in zip(tasks, refs, strict=True):
            try:
                yield ray.get(ref)
            except ray.exceptions.RayTaskError as exc:
                yield failure(task, exc.cause if exc.cause is not None else str(exc))
            except ray.exceptions.RayError as exc:  # the worker or its node was lost twice
                yield failure(task, exc)

    def close(self) -> None:
        """Shut down the cluster if this backend started it."""
        if self._started:
            self.ray.shutdown()
            self._started = False


def make_backend(name: str, jobs: int, address: str | None = None) -> Backend:
    """The backend ``name`` (:data:`BACKENDS`) with ``jobs`` workers (Ray: or the cluster at ``address``).

    Raises:
        BackendUnavailableError: ``ray`` without Ray installed.
        H5GymError: an unknown backend, or ``address`` with the process backend.
    """
    if name == "process":
        if address is not None:
            raise H5GymError("--address goes with --backend ray, not the process backend")
        return ProcessBackend(jobs)
    if name == "ray":
        return RayBackend(jobs, address)
    raise H5GymError(f"unknown backend {name!r} (known: {', '.join(BACKENDS)})")


def run_tasks(
    backend: Backend, fn: TaskFn, tasks: Sequence[Any], desc: str = "tasks", progress: bool = True
) -> list[dict[str, Any]]:
    """``fn`` over ``tasks`` on ``backend``, with a progress bar of the tasks done; results in task
    order, a :func:`failure` record for a task that failed twice."""
    results = []
    for result in tqdm(
        backend.imap(fn, tasks), total=len(tasks), desc=desc, disable=not progress, mininterval=5
    ):
        results.append(result)
    return results
