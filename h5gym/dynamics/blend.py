"""The quintic blend of the motions' keyframe paths, shared by the core and the motion authoring."""

from __future__ import annotations

import numpy as np


def smoothstep(tau: np.ndarray) -> np.ndarray:
    """Quintic blend 10τ³ - 15τ⁴ + 6τ⁵ on [0, 1] (zero velocity and acceleration at both ends);
    ``tau`` is clipped to [0, 1], dimensionless."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
