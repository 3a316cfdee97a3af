"""Confidence intervals of the benchmark, and the summary of a set of episodes as one row."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from h5gym.eval.scenarios import Scenario

#: Two-sided confidence level of the intervals.
CONFIDENCE = 0.95
#: The episode figures (:meth:`h5gym.eval.EpisodeRecord.metrics`) averaged in a row.
ROW_METRICS = ("zmp_rms_mm", "support_margin_min_mm", "distance_m", "time_s")


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n ((0, 1) when n = 0)."""
    if n == 0:
        return (0.0, 1.0)
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(
    values: Sequence[float], confidence: float = CONFIDENCE
) -> tuple[float, float | None, float | None]:
    """Mean of the finite values and its t interval (None for fewer than two values; NaN mean if none)."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return (math.nan, None, None)
    m = float(x.mean())
    if len(x) < 2:
        return (m, None, None)
    half = float(stats.t.ppf(0.5 + confidence / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return (m, m - half, m + half)


def summarise(
    controller: str,
    motion: str,
    scenario: Scenario,
    seeds: list[int],
    episodes: Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    """One row of the benchmark: the episodes (metrics dicts) of one controller, motion and scenario.

    Falls with their Wilson interval; for each of :data:`ROW_METRICS` the mean over episodes and its
    t interval (``None`` where there is no mean or no interval). Episodes that failed to run
    (:func:`h5gym.eval.backends.failure` records) are left out of the figures and counted in
    ``failed``, with their ``errors`` (both keys only when some failed).
    """
    errors = [str(e["error"]) for e in episodes if e.get("failed")]
    episodes = [e for e in episodes if not e.get("failed")]
    n = len(episodes)
    falls = sum(bool(e["fell"]) for e in episodes)
    row: dict[str, Any] = {
        "controller": controller,
        "motion": motion,
        "scenario": scenario.name,
        "push_impulse_Ns": scenario.push_impulse_Ns,
        "push_direction": scenario.push_direction,
        "seeds": seeds,
        "episodes": n,
        "falls": falls,
        "fall_rate": falls / n if n else math.nan,
        "fall_rate_ci": list(wilson(falls, n)),
    }
    for key in ROW_METRICS:
        m, lo, hi = mean_ci([e[key] for e in episodes])
        row[key] = None if math.isnan(m) else m
        row[f"{key}_ci"] = None if lo is None else [lo, hi]
    if errors:
        row["failed"] = len(errors)
        row["errors"] = errors
    return row
