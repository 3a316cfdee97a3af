"""Evaluation of the H5 environments: one episode and its figures, push bisection, statistics.

- :func:`~h5gym.eval.rollout.rollout` plays one episode of a built environment (zero action or a
  policy) and returns an :class:`~h5gym.eval.rollout.EpisodeRecord`, whose properties are the one
  definition of the figures ``h5gym play`` and ``scripts/benchmark.py`` report (fall, ZMP RMS
  error, minimum support margin, share of steps with the ZMP inside, distance walked);
- :func:`~h5gym.eval.push.max_push`: the largest push survived on one seed, by bisection;
- :mod:`~h5gym.eval.stats`: Wilson and t intervals, and a benchmark row from episodes;
- :mod:`~h5gym.eval.scenarios` and :mod:`~h5gym.eval.setups`: the benchmark's perturbations and
  the ways of playing a motion it compares (``input``, ``open_loop``, ``compensator``,
  ``residual``).

Nothing here imports stable-baselines3 until a residual policy is loaded.
"""

from h5gym.eval.push import bisect_survival, capture_point_limit, max_push
from h5gym.eval.rollout import EpisodeRecord, Policy, rollout
from h5gym.eval.scenarios import NOMINAL, Scenario, push_scenario, scenarios
from h5gym.eval.setups import DEFAULT_SETUPS, SETUPS, play_setup, setup_env, setup_policy
from h5gym.eval.stats import CONFIDENCE, mean_ci, summarise, wilson

__all__ = [
    "CONFIDENCE",
    "DEFAULT_SETUPS",
    "NOMINAL",
    "SETUPS",
    "EpisodeRecord",
    "Policy",
    "Scenario",
    "bisect_survival",
    "capture_point_limit",
    "max_push",
    "mean_ci",
    "play_setup",
    "push_scenario",
    "rollout",
    "scenarios",
    "setup_env",
    "setup_policy",
    "summarise",
    "wilson",
]
