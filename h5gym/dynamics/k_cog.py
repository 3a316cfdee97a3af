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

#: Torso displacement used to measure k_cog, m.
K_COG_PROBE_M = 0.01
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
        probe_m: the torso displacement, m.
    """
    k = np.empty((len(idx), 2))
    for axis in range(2):
        k[:, axis] = probe_m / (moved_cog(axis, probe_m)[:, axis] - base_cog[:, axis])
    return np.stack([np.interp(np.arange(n_samples), idx, k[:, a]) for a in range(2)], axis=1)
