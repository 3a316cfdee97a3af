"""The automatic gain: the torso correction of each iteration scaled from the measured response.

The paper's iteration moves the torso by K · k_cog · r_err with a fixed gain K, and on H5 one
iteration leaves about 1 - 1.14 K of the error: the tridiagonal system of eqs. 14-16 under-predicts
how far the ZMP moves. Most of the difference is assumption 2 (the moment about the COG does not
change): moving the torso with the contact limbs held turns the limbs, which gives the body an
angular momentum L_G proportional to the torso velocity. With H the centroidal angular momentum per
unit torso velocity, measured on the model like k_cog (:func:`momentum_height`), the linearised ZMP
of eq. 12 keeps its form with a larger height per axis,

    p_err = r_err - z_eff r̈_err / (z̈ + g),    z_eff,x = z + k_cog,x H_yx / m,
                                               z_eff,y = z - k_cog,y H_xy / m,

so the first correction is the full step (gain 1) of that system. From then on the response is
measured on the iterations already done, per horizontal axis (:class:`SecantGain`: the scale that
cancels the error, from the last correction's measured ZMP change), or by Anderson acceleration of
the fixed-point iteration on the torso path (:class:`AndersonGain`). Either may give up
(:class:`EstimateRejected`); the generator then falls back to the fixed gain and says so.

Frames and units: world; m, s, kg; gains are dimensionless.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.dynamics.zmp import ZmpEvaluator

AutoMethod = Literal["secant", "anderson"]
#: The automatic methods, by name; the first is the default (chosen by measuring, docs/benchmarks.md).
AUTO_METHODS: tuple[AutoMethod, ...] = ("secant", "anderson")
#: The per-axis scale a secant may give; outside it the estimate is rejected, s = 1 / response.
#: Below 1 the step is shortened, the safe side: 0.25 takes a ZMP that moves up to 4 times as far
#: as the model predicts (the stand-up with arms pushed off in 0.2 s measured 2.9 on y, where 0.5
#: sent it to the fixed gain, which stalled at 2.6 mm); above 1 it is lengthened, bounded at 2.
SECANT_SCALE_RANGE = (0.25, 2.0)
#: Anderson's mixing coefficient γ may not exceed this in magnitude (1: no extrapolation past the
#: previous iterate's fixed-point image).
ANDERSON_MAX_MIX = 1.0


class EstimateRejected(Exception):
    """The automatic gain cannot trust its estimate of the response; says why."""


def momentum_height(
    sub: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    k_cog: np.ndarray,
    idx: np.ndarray,
    n_samples: int,
    probe_m: float,
) -> np.ndarray:
    """The height z_eff - z the limbs' angular momentum adds to eq. 12, per axis, m, (T, 2).

    Measured like k_cog on the samples ``idx`` of the motion (``sub`` is the motion at those
    samples): the torso is displaced by ``probe_m`` along x, then y, the IK limbs re-solved with
    their end effectors held, and the centroidal angular momentum of that displacement taken as a
    velocity (``pin.computeCentroidalMomentum`` of Δq / probe, kg·m²/s per m/s) gives H; then
    z_eff,x - z = k_cog,x H_yx / m and z_eff,y - z = -k_cog,y H_xy / m. Linearly interpolated to
    the T = ``n_samples`` samples.

    Args:
        sub: the motion at the probed samples.
        evaluator: the motion's ZMP evaluator (its reduced model).
        k_cog: k_cog at the probed samples, (m, 2).
        idx: the probed sample indices, increasing, (m,).
        n_samples: T.
        probe_m: the torso displacement, m.
    """
    model, cols = evaluator.model, evaluator.columns
    data = evaluator.data
    base = sub.configurations()[:, cols]
    out = np.empty((len(idx), 2))
    for axis, (component, sign) in enumerate(((1, 1.0), (0, -1.0))):  # H_yx, then -H_xy
        torso = sub.torso_pos.copy()
        torso[:, axis] += probe_m
        dv = _probe_velocity(sub, base, sub.configurations(torso)[:, cols], model.nv, axis, probe_m)
        for i in range(len(idx)):
            out[i, axis] = (
                sign * pin.computeCentroidalMomentum(model, data, base[i], dv[i]).angular[component]
            )
        out[:, axis] *= k_cog[:, axis] / evaluator.mass
    samples = np.arange(n_samples)
    return np.stack([np.interp(samples, idx, out[:, a]) for a in range(2)], axis=1)


def _probe_velocity(
    sub: WholeBodyTrajectory, base: np.ndarray, moved: np.ndarray, nv: int, axis: int, probe_m: float
) -> np.ndarray:
    """The velocity of a torso probe per unit torso speed, Δq / probe, (m, nv).

    ``base`` and ``moved`` are the configurations (reduced model) before and after displacing the
    torso of ``sub`` by ``probe_m`` along world ``axis``: the torso's unit velocity along the axis
    in the root frame, then the joints' rates.
    """
    dv = np.zeros((len(base), nv))
    dv[:, :3] = sub.torso_rot[:, axis, :]  # Rᵀ e_axis: the world axis in the root frame
    dv[:, 6:] = (moved[:, 7:] - base[:, 7:]) / probe_m
    return dv


def probe_model(
    sub: WholeBodyTrajectory,
    evaluator: ZmpEvaluator,
    idx: np.ndarray,
    n_samples: int,
    probe_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """k_cog and the momentum height of the automatic gain's model from one set of probes, (T, 2) each.

    The quantities of :func:`h5gym.dynamics.k_cog.k_cog_from_probes` and :func:`momentum_height`
    from the same two displaced torso paths (``probe_m`` along x, then y, the IK limbs re-solved):
    k_cog = probe / Δcog, and H from ``pin.computeCentroidalMomentum`` at the displaced
    configuration with the velocity Δq / probe (which also gives the displaced COG, so a sample
    costs three Pinocchio calls instead of five). The three torso paths are solved in one IK call
    per limb. Linearly interpolated to the T = ``n_samples`` samples.

    Args:
        sub: the motion at the probed samples, with the torso path the model is taken about.
        evaluator: the motion's ZMP evaluator (its reduced model).
        idx: the probed sample indices, increasing, (m,).
        n_samples: T.
        probe_m: the torso displacement, m.

    Returns:
        k_cog (dimensionless) and z_eff - z (m), per sample and horizontal axis (x, y).
    """
    model, cols, m = evaluator.model, evaluator.columns, len(idx)
    torso = np.tile(sub.torso_pos, (3, 1))  # the path, then moved along x, then along y
    torso[m : 2 * m, 0] += probe_m
    torso[2 * m :, 1] += probe_m
    q = sub.at(np.tile(np.arange(m), 3)).configurations(torso)[:, cols]
    base = q[:m]
    base_cog = evaluator.cog_reduced(base)
    data = evaluator.data
    k = np.empty((m, 2))
    extra = np.empty((m, 2))
    moved_cog = np.empty(m)
    momentum = np.empty(m)
    com = data.com  # bound once: the binding hands out views of the same vectors
    for axis, (component, sign) in enumerate(((4, 1.0), (3, -1.0))):  # H_yx, then -H_xy
        moved = q[(axis + 1) * m : (axis + 2) * m]
        dv = _probe_velocity(sub, base, moved, model.nv, axis, probe_m)
        for i in range(m):
            momentum[i] = pin.computeCentroidalMomentum(model, data, moved[i], dv[i]).vector[component]
            moved_cog[i] = com[0][axis]
        k[:, axis] = probe_m / (moved_cog - base_cog[:, axis])
        extra[:, axis] = sign * momentum * k[:, axis] / evaluator.mass
    samples = np.arange(n_samples)

    def spread(x: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(samples, idx, x[:, a]) for a in range(2)], axis=1)

    return spread(k), spread(extra)


#: A correction of the auto model: ZMP error (T, 2), m -> torso step (T, 2), m, at gain 1.
ModelStep = Callable[[np.ndarray], np.ndarray]


@dataclass
class SecantGain:
    """Per-axis secant: the scale of the model's step from the last correction's measured response.

    The model step at scale s is predicted to move the ZMP by s · e (the error it was solved for);
    the measured change Δe = e_prev - e_now gives the response β = ⟨Δe, s e⟩ / ⟨s e, s e⟩ per axis,
    and the next scale is 1 / β. The first correction uses s = 1.
    """

    scale: np.ndarray = field(default_factory=lambda: np.ones(2))
    _last_error: np.ndarray | None = None

    def step(self, error_xy: np.ndarray, torso_xy: np.ndarray, model_step: ModelStep) -> np.ndarray:
        """The torso step (T, 2), m, for the error ``error_xy`` (T, 2) of the iterate at ``torso_xy``."""
        if self._last_error is not None:
            predicted = self.scale * self._last_error
            change = self._last_error - error_xy
            power = np.einsum("ti,ti->i", predicted, predicted)
            response = np.einsum("ti,ti->i", change, predicted) / np.where(power > 0.0, power, 1.0)
            scale = np.where(power > 0.0, 1.0 / np.where(response != 0.0, response, np.inf), self.scale)
            low, high = SECANT_SCALE_RANGE
            if not np.all((scale >= low) & (scale <= high)):
                raise EstimateRejected(
                    f"the secant scale per axis is {np.round(scale, 3).tolist()}, outside [{low}, {high}]"
                )
            self.scale = scale
        self._last_error = error_xy
        return self.scale * model_step(error_xy)

    @property
    def gains(self) -> tuple[float, float]:
        """The scale applied to the model's step by the last correction, per axis (x, y)."""
        return float(self.scale[0]), float(self.scale[1])


@dataclass
class AndersonGain:
    """Anderson acceleration (memory 1, per axis) of the fixed-point iteration x ← x + f(x).

    f is the model's step at gain 1. With Δx and Δf the changes since the previous iterate,
    x_next = x + f - γ (Δx + Δf), γ = ⟨f, Δf⟩ / ⟨Δf, Δf⟩ per axis; the first correction is x + f.
    """

    mix: np.ndarray = field(default_factory=lambda: np.zeros(2))
    _last: tuple[np.ndarray, np.ndarray] | None = None

    def step(self, error_xy: np.ndarray, torso_xy: np.ndarray, model_step: ModelStep) -> np.ndarray:
        """The torso step (T, 2), m, for the error ``error_xy`` (T, 2) of the iterate at ``torso_xy``."""
        f = model_step(error_xy)
        step = f
        if self._last is not None:
            x_prev, f_prev = self._last
            df, dx = f - f_prev, torso_xy - x_prev
            power = np.einsum("ti,ti->i", df, df)
            mix = np.einsum("ti,ti->i", f, df) / np.where(power > 0.0, power, 1.0)
            if not np.all(np.abs(mix) <= ANDERSON_MAX_MIX):
                raise EstimateRejected(f"Anderson's mixing per axis is {np.round(mix, 3).tolist()}")
            self.mix = mix
            step = f - mix * (dx + df)
        self._last = (torso_xy, f)
        return step

    @property
    def gains(self) -> tuple[float, float]:
        """1 - γ per axis, the weight of this iterate's model step (x, y)."""
        return float(1.0 - self.mix[0]), float(1.0 - self.mix[1])


def auto_gain(method: AutoMethod) -> SecantGain | AndersonGain:
    """A fresh estimator of the automatic gain by name (``"secant"`` or ``"anderson"``)."""
    if method == "secant":
        return SecantGain()
    if method == "anderson":
        return AndersonGain()
    raise ValueError(f"unknown automatic-gain method {method!r} (known: {', '.join(AUTO_METHODS)})")
