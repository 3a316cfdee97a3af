"""The largest push a controller survives, by bisection over the impulse."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from h5gym.eval.rollout import Policy, rollout

#: Largest impulse the bisection tries, N·s, and its resolution.
MAX_PUSH_NS, MAX_PUSH_TOL_NS = 40.0, 1.0


def bisect_survival(
    survives: Callable[[float], bool], hi: float = MAX_PUSH_NS, tol: float = MAX_PUSH_TOL_NS
) -> float:
    """Largest impulse in [0, ``hi``] (N·s) for which ``survives`` holds, to within ``tol``.

    Assumes that survival is monotone in the impulse (survives up to a threshold, falls above).
    Returns 0 when it does not survive 0, ``hi`` when it survives ``hi``, else a survived impulse
    less than ``tol`` below the first fallen one found.
    """
    lo = 0.0
    if not survives(lo):
        return 0.0
    if survives(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survives(mid) else (lo, mid)
    return lo


def max_push(
    make_env: Callable[[Mapping[str, Any]], Any],
    seed: int,
    policy: Policy | None = None,
    *,
    hi: float = MAX_PUSH_NS,
    tol: float = MAX_PUSH_TOL_NS,
) -> float:
    """Largest push (N·s, ``push_direction="any"``) survived on the episode of ``seed``.

    ``make_env(kwargs)`` builds the environment with the push's extra H5MotionEnv kwargs (none for
    the unpushed episode); each try is a :func:`rollout` with ``policy``. The push's time and
    direction come from the seed, so that survival is taken as monotone in the impulse alone
    (:func:`bisect_survival`).
    """

    def survives(impulse: float) -> bool:
        kwargs = {"push_impulse_Ns": impulse, "push_direction": "any"} if impulse > 0 else {}
        env = make_env(kwargs)
        try:
            record, _ = rollout(env, policy, seed=seed)
        finally:
            env.close()
        return not record.fell

    return bisect_survival(survives, hi, tol)
