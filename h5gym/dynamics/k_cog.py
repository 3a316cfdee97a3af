"""k_cog = Δtorso/Δcog: how far the torso must move to move the COG by one unit (eqs. 19-20).

Moving the torso horizontally with the contact limbs' end effectors held moves the COG by less
than the torso (the legs stay behind), so the generator scales its COG correction, and the torso
compliance its ZMP tracking, by this ratio per sample and horizontal axis. It is measured on the
model by a small torso probe, every ``K_COG_STRIDE_S`` seconds, and interpolated between; the
generator and the environments share this one definition.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from h5gym.errors import InfeasibleMotionError

#: Torso displacement used to measure k_cog, m.
K_COG_PROBE_M = 0.01
#: The probes tried in turn, as multiples of the probe, where a limb cannot follow the one before
#: (a motion authored within a probe of a limb's reach): the other way, then a tenth of it.
K_COG_PROBE_STEPS = (1.0, -1.0, 0.1, -0.1)
#: k_cog is measured every this many seconds and interpolated between.
K_COG_STRIDE_S = 0.05


def stride_index(n_samples: int, dt: float, stride_s: float = K_COG_STRIDE_S) -> np.ndarray:
    """Sample indices every ``stride_s`` seconds (grid Δt = ``dt``, s), the last sample included."""
    stride = max(1, round(stride_s / dt))
    return np.unique(np.r_[np.arange(0, n_samples, stride), n_samples - 1])


def k_cog_from_probes(
    base_cog: np.ndarray,
    moved_cog: Callable[[int, float], np.ndarray],
    idx: np.ndarray,
    n_samples: int,
    probe_m: float = K_COG_PROBE_M,
) -> np.ndarray:
    """k_cog per sample and horizontal axis, dimensionless, (T, 2).

    Args:
        base_cog: COG at the probed samples ``idx`` on the planned torso path, world, m, (m, 3).
        moved_cog: ``(axis, probe_m) ->`` COG at the same samples with the torso moved by
            ``probe_m`` along world ``axis`` (0: x, 1: y) and the contact limbs re-solved, m, (m, 3).
        idx: the probed sample indices, increasing, (m,) (:func:`stride_index`).
        n_samples: T, the number of samples to interpolate to.
        probe_m: the torso displacement, m; where a limb cannot follow it along an axis, the
            probes of :data:`K_COG_PROBE_STEPS` are tried in turn.

    Raises:
        InfeasibleMotionError: a limb follows none of the probes (its limb and time, and the probes).
    """
    k = np.empty((len(idx), 2))
    for axis in range(2):
        k[:, axis] = _probe_ratio(base_cog, moved_cog, axis, probe_m)
    return np.stack([np.interp(np.arange(n_samples), idx, k[:, a]) for a in range(2)], axis=1)


def _probe_ratio(
    base_cog: np.ndarray, moved_cog: Callable[[int, float], np.ndarray], axis: int, probe_m: float
) -> np.ndarray:
    """probe / Δcog along ``axis`` at the probed samples, with the first probe of
    :data:`K_COG_PROBE_STEPS` (times ``probe_m``, m) every limb can follow."""
    failed: InfeasibleMotionError | None = None
    for step in K_COG_PROBE_STEPS:
        probe = step * probe_m
        try:
            return probe / (moved_cog(axis, probe)[:, axis] - base_cog[:, axis])
        except InfeasibleMotionError as exc:
            failed = exc
    assert failed is not None
    probes = ", ".join(f"{step * probe_m * 1e3:+g}" for step in K_COG_PROBE_STEPS)
    raise InfeasibleMotionError(
        f"{failed.reason} (measuring k_cog: the torso moved {probes} mm along {'xy'[axis]}, "
        "the limbs' ends held)",
        time_s=failed.time_s,
        limb=failed.limb,
    ) from failed
