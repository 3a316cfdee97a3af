"""The paper's online torso-position compliance (Kagami et al., section 4.4; Nagasaka et al. 1999).

The measured ZMP is made to track the desired one by moving the torso horizontally. Two parts,
per control step Δt, for each horizontal axis:

1. **Inverted pendulum about the desired ZMP**: the ZMP to command is
   ``p_cmd = p* + k_p (c − c*) + k_d (ċ − ċ*)``, where c, ċ are the COG and its velocity as the
   robot's sensors give them (the model's COG on the IMU's base pose and the joint encoders:
   ``info["cog"]``, ``info["cog_velocity"]``) and c*, ċ* the plan's. For a linear inverted
   pendulum on this ZMP, e = c − c* obeys ë = ω₀² ((1 − k_p) e − k_d ė), ω₀² = g / z_c.
2. **ZMP tracking**: one step of eq. 14. With e = p_cmd − p̄ (p̄: the measured ZMP low-passed with
   time constant ``zmp_filter_s``; the contact forces at 1 kHz are noisy), the COG correction
   that moves the ZMP by e within one step solves a r₋₁ + b r₀ + c r₁ = e with r₋₁ = r₀ = 0 and
   c = −z_c / (g Δt²): r₁ = −(g Δt² / z_c) e, a COG acceleration −(g / z_c) e. Scaled by the gain
   ``k_zmp`` (the paper's K) and by k_cog = Δtorso/Δcog of the plan (``info["k_cog"]``), it drives
   the torso offset δ, which leaks back to zero:

   ``δ̈ = −k_zmp k_cog (g / z_c) e − 2 ζ ω δ̇ − ω² δ``

   integrated by semi-implicit Euler at the control rate (δ̇ += Δt δ̈, δ += Δt δ̇), δ clipped to
   ±``max_offset_m`` per axis.

What it does: the ZMP responds at once to the torso's acceleration (the cart-table relation of
eq. 14, p = c − (z_c / g) c̈), so the tracking term unloads a sole edge the ZMP has run onto (a
push, an early touchdown) before the foot tips; the leak (ω, ζ) and the pendulum term keep the
offset bounded. The ZMP's response to the COG *position* has the opposite sign (a zero of
1 − s²/ω₀² at s = +ω₀), so the law does not remove a steady ZMP offset (a sustained push, a mass
error): with k_p = 1 the COG deviation is not fed back, and the leak returns the torso to the plan
within about 1/ω. Larger k_p or k_d stiffen the COG towards the plan, which with the ZMP on a sole
edge drives the torso back into the fall. How the defaults were chosen, and what they achieve, is
in docs/benchmarks.md. With ``k_zmp = 0`` the offset stays exactly zero: bare playback.
"""

from __future__ import annotations

import math
from collections.abc import MutableMapping
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from h5gym.controllers.base import Command, Gains
from h5gym.dynamics.zmp import GRAVITY


@dataclass(frozen=True)
class TorsoComplianceGains(Gains):
    """The gains of :class:`TorsoComplianceController`.

    Attributes:
        k_zmp: ZMP-tracking gain K, dimensionless: the share of the ZMP error the torso
            acceleration corrects per step by the eq. 14 relation (default 0.7).
        k_p: COG position gain of the inverted-pendulum term, m of ZMP per m of COG (default 1).
        k_d: COG velocity gain of the inverted-pendulum term, s (default 0).
        zmp_filter_s: time constant of the low-pass on the measured ZMP, s (default 0.01).
        leak_rad_s: natural frequency ω of the leak that returns the offset to zero, rad/s
            (default 4).
        leak_damping: damping ratio ζ of that leak (default 1: critically damped).
        max_offset_m: bound on the offset per horizontal axis, m (default 0.05).
    """

    controller: ClassVar[str] = "torso_compliance"

    k_zmp: float = 0.7
    k_p: float = 1.0
    k_d: float = 0.0
    zmp_filter_s: float = 0.01
    leak_rad_s: float = 4.0
    leak_damping: float = 1.0
    max_offset_m: float = 0.05


#: Default gains (see :class:`TorsoComplianceGains` for their meaning and units).
DEFAULT_GAINS: dict[str, float] = asdict(TorsoComplianceGains())
#: The tuning ranges (low, high) of the gains ``scripts/tune_controller.py`` searches, in the units
#: of :class:`TorsoComplianceGains` (the others keep their defaults): around the ranges of
#: docs/benchmarks.md's "Torso-compliance gains" (k_zmp 0.2-1, ω 1-4 rad/s, k_p up to 1.2, k_d up to
#: 0.05 s), widened on each side.
TUNABLE: dict[str, tuple[float, float]] = {
    "k_zmp": (0.1, 1.5),
    "k_p": (0.6, 1.5),
    "k_d": (0.0, 0.1),
    "leak_rad_s": (1.0, 8.0),
    "leak_damping": (0.5, 2.0),
}


class ZmpTracker:
    """The torso (COM) admittance: the torso offset δ that makes the measured ZMP track a command.

    Per horizontal axis, with p̄ the measured ZMP low-passed with time constant ``zmp_filter_s``:
    ``δ̈ = −k_zmp k_cog (g / z_c) (p_cmd − p̄) − 2 ζ ω δ̇ − ω² δ``, semi-implicit Euler at the
    control rate, δ clipped to ±``max_offset_m`` (its rate zeroed at the bound). The second part of
    the paper's torso compliance, shared by the controllers that command a ZMP.

    Args:
        k_zmp, zmp_filter_s, leak_rad_s, leak_damping, max_offset_m: as in
            :class:`TorsoComplianceGains`.
    """

    def __init__(
        self, k_zmp: float, zmp_filter_s: float, leak_rad_s: float, leak_damping: float, max_offset_m: float
    ) -> None:
        self.k_zmp = k_zmp
        self.zmp_filter_s = zmp_filter_s
        self.leak_rad_s = leak_rad_s
        self.leak_damping = leak_damping
        self.max_offset_m = max_offset_m
        self.dt = 0.0
        #: Offset δ (m), its rate (m/s) and the filtered ZMP p̄ (world, m), per horizontal axis.
        self.offset: list[float] = [0.0, 0.0]
        self.rate: list[float] = [0.0, 0.0]
        self.zmp: list[float] = [0.0, 0.0]

    def reset(self, info: MutableMapping[str, Any], control_dt_s: float) -> None:
        """Zero offset and rate; the filter starts at the measured ZMP (the desired one if airborne)."""
        self.dt = float(control_dt_s)
        self.offset = [0.0, 0.0]
        self.rate = [0.0, 0.0]
        measured = info["zmp_measured"][:2].tolist()
        self.zmp = measured if all(map(math.isfinite, measured)) else info["zmp_desired"][:2].tolist()

    def filter(self, info: MutableMapping[str, Any]) -> list[float]:
        """Low-pass the step's measured ZMP (kept while airborne); p̄, world x, y, m."""
        mx, my = info["zmp_measured"][:2].tolist()
        if math.isfinite(mx) and math.isfinite(my):
            alpha = self.dt / (self.zmp_filter_s + self.dt)
            zx, zy = self.zmp
            self.zmp = [zx + alpha * (mx - zx), zy + alpha * (my - zy)]
        return self.zmp

    def track(self, command: list[float], info: MutableMapping[str, Any]) -> list[float]:
        """The next offset δ (world x, y, m) from the commanded ZMP and the filtered one.

        Per axis in floats: on two numbers, numpy's per-call overhead costs more than the law.
        """
        dt, w, zeta, bound = self.dt, self.leak_rad_s, self.leak_damping, self.max_offset_m
        omega0_sq = GRAVITY / max(float(info["cog_height_m"]), 1e-3)
        offset, rate = [0.0, 0.0], [0.0, 0.0]
        for axis, k_cog in enumerate(np.asarray(info["k_cog"]).tolist()):
            error = command[axis] - self.zmp[axis]
            acc = (
                -self.k_zmp * k_cog * omega0_sq * error
                - 2.0 * zeta * w * self.rate[axis]
                - w * w * self.offset[axis]
            )
            r = self.rate[axis] + dt * acc
            x = self.offset[axis] + dt * r
            offset[axis] = min(max(x, -bound), bound)
            rate[axis] = 0.0 if offset[axis] != x else r
        self.rate, self.offset = rate, offset
        return offset


class TorsoComplianceController:
    """The paper's online torso-position compliance as a :class:`~h5gym.controllers.Controller`.

    Reads ``zmp_measured``, ``zmp_desired``, ``cog``, ``cog_desired``, ``cog_velocity``,
    ``cog_velocity_desired``, ``cog_height_m`` and ``k_cog`` from ``info``; adds ``zmp_filtered``
    (p̄, m, (2,)), ``zmp_command`` (p_cmd, m, (2,)) and ``compensation_next_m`` (the offset of the
    next step, m, (2,)). See the module docstring for the law.
    """

    name = "torso_compliance"

    def __init__(self, **gains: float) -> None:
        self.params = g = TorsoComplianceGains.from_mapping(gains)
        self.tracker = ZmpTracker(g.k_zmp, g.zmp_filter_s, g.leak_rad_s, g.leak_damping, g.max_offset_m)

    def gains(self) -> dict[str, float]:
        """The gains by name."""
        return asdict(self.params)

    def reset(self, info: MutableMapping[str, Any], control_dt_s: float) -> Command:
        """Zero offset and rate; the ZMP filter starts at the measured ZMP (the desired one if airborne)."""
        self.tracker.reset(info, control_dt_s)
        return self.command(info)

    def command(self, info: MutableMapping[str, Any]) -> Command:
        """The offset of the next step from a step's ``info``: the pendulum term's ZMP, tracked."""
        g = self.params
        zmp = self.tracker.filter(info)
        rows = zip(
            info["zmp_desired"][:2].tolist(),
            info["cog"][:2].tolist(),
            info["cog_desired"][:2].tolist(),
            info["cog_velocity"][:2].tolist(),
            info["cog_velocity_desired"][:2].tolist(),
            strict=True,
        )
        command = [
            zmp_d + g.k_p * (cog - cog_d) + g.k_d * (cog_v - cog_v_d)
            for zmp_d, cog, cog_d, cog_v, cog_v_d in rows
        ]
        offset = self.tracker.track(command, info)
        return Command(
            np.array(offset),
            {
                "zmp_filtered": np.array(zmp),
                "zmp_command": np.array(command),
                "compensation_next_m": np.array(offset),
            },
        )
