"""A LIPM stabilizer: DCM feedback, ZMP distribution between the soles, foot damping, foot force
difference control and the torso (COM) admittance (Caron et al. 2019, arXiv 1809.07073).

Per control step Δt, from the step's ``info``:

1. **DCM feedback.** With ω = √(g / z_c), the measured DCM ξ = c + ċ/ω (the COG and its velocity
   as the sensors give them) and the plan's ξ*, the ZMP to command is
   ``p_cmd = p* + (1 + k_p/ω)(ξ − ξ*) + (k_i/ω) ∫(ξ − ξ*) dt``
   (:func:`~h5gym.dynamics.stabilizer.dcm_feedback_zmp`): the DCM error decays at rate k_p.
   p_cmd is kept ``zmp_margin_m`` inside the support polygon of the contacts the plan loads.
2. **Torso (COM) admittance.** The torso moves so that the measured ZMP tracks p_cmd: the paper's
   ZMP tracking (:class:`~h5gym.controllers.torso_compliance.ZmpTracker`). Where the clamp moved
   p_cmd, the tracked ZMP is the point of the segment from the clamped to the unclamped p_cmd
   nearest to the measured ZMP: a measured ZMP at the sole's edge, beyond the margin towards where
   the DCM feedback wants it, is left there. Tracking the clamped p_cmd alone would pull it back by
   the margin, by moving the COM the way the DCM diverges (the step-down's lateral pushes fell so).
3. **ZMP distribution.** In double support p_cmd is split into each sole's share of the normal
   force and its CoP (:func:`~h5gym.dynamics.stabilizer.distribute_zmp`); in single support the
   stance sole takes all of it and the swing sole none. (While hands or other contacts are loaded
   by the plan, steps 3-5 are off: the split is over the soles only.)
4. **Foot damping (CoP admittance).** Each loaded sole is tilted so that its measured CoP tracks
   its commanded one: with d the CoP error in the sole frame, pitch rate −A d_x and roll rate
   +A d_y (a toe-loaded sole lifts its toe), each tilt leaking back to zero with time constant
   ``tilt_leak_s`` and bounded by ``max_tilt_rad``.
5. **Foot force difference control.** The soles' heights move apart to make the measured force
   difference f_A − f_B track the commanded one: the split the plan's feed-forward torques assume
   (:func:`~h5gym.dynamics.feedforward.contact_split`) at the commanded ZMP. In single support the
   swing sole's commanded force is 0, so a swing foot that touches down early is raised:
   ``ż = k_f (Δf* − Δf) − z / T``, sole A at −z/2 and sole B at +z/2 (bounded by
   ``max_height_m``). k_f is ``force_gain`` while the plan loads both soles and
   ``swing_force_gain`` while it loads one. In double support the loop closes through both
   soles' contact, where a fraction of a millimetre moves the whole weight from one sole to the
   other: 2e-4 m/s per N there let the weight swing between the soles at every touchdown
   (PyBullet) or all through the double supports (MuJoCo), so the default is 5e-5; the swing
   sole's loop is one-sided (it only ever unloads the sole) and keeps 2e-4, which the early
   touchdown needs.

6. **Hip strategy** (:class:`HipStrategy`). Where the clamp moved p_cmd, the excess
   e = p_feedback − p_cmd is a moment m g e the ankles cannot give: the torso tilts about its
   origin or, with ``tilt_about_hips``, about the hips' midpoint
   (:attr:`~h5gym.controllers.base.Command.torso_tilt_rad`, ``torso_tilt_pivot``) with the
   angular acceleration whose torque is ``hip_gain`` of it, leaning towards where the ZMP could
   not go (the reaction moves the CMP out there: Pratt et al. 2006's flywheel, Stephens 2007's
   hip strategy). A PD
   returns the tilt to zero, the ankles making up its torque's CMP shift, and the torso moves
   back by the COG shift of the upper body's turn (``upper_body_cog_lever_m`` of the reset's
   info, times k_cog), so that the tilt is angular momentum and not a COG move. On by default
   (``hip_gain = 4``: the torque is four times the missing moment, so it reaches its bound at
   about 46 mm of excess on H5 and the flywheel's bounded swing is spent at once, while the DCM
   error is small, instead of building up with the error); an episode in which the clamp never
   moves the ZMP has no tilt and is the same, bit for bit, as with ``hip_gain = 0`` (the episodes
   of before the hip strategy).

Foot damping is off by default (``cop_gain = 0``): at every gain tried (0.3 to 3 rad/s per m) it
made the walk worse on this rigid-contact simulation. The defaults were chosen on the walk, nominal
and with a 10 mm early touchdown, the hip strategy's bounds on the walk's pushes and its gain on
the step-down's and the squat's (tuning seeds; docs/benchmarks.md gives the figures).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np

from h5gym.controllers.base import Command, Gains
from h5gym.controllers.torso_compliance import ZmpTracker
from h5gym.dynamics.feedforward import contact_split
from h5gym.dynamics.stabilizer import (
    capture_point,
    clamp_to_polygon,
    dcm_feedback_zmp,
    floats,
    nearest_on_segment,
    patch_hull,
    split_zmp,
)
from h5gym.dynamics.zmp import GRAVITY
from h5gym.envs.commands import FootAdjustment
from h5gym.errors import H5GymError

#: A sole carrying less normal force than this is not loaded (no damping, no force control), N.
LOADED_FORCE_N = 15.0
#: The limbs (robot-file roles) whose contacts are the soles the stabilizer distributes over.
SOLE_LIMBS = ("left_leg", "right_leg")
#: What the hip strategy reads from the reset's info (:class:`~h5gym.envs.actuation.UpperBody`), by
#: the tilt's pivot: the mass, the upper body's inertia and its COG lever.
HIP_INFO = {
    "torso": ("mass_kg", "upper_body_inertia_kgm2", "upper_body_cog_lever_m"),
    "hips": ("mass_kg", "upper_body_hips_inertia_kgm2", "upper_body_hips_cog_lever_m"),
}


@dataclass(frozen=True)
class DcmGains(Gains):
    """The gains of :class:`DcmStabilizer` (every one finite and non-negative).

    Attributes:
        k_p: DCM proportional gain, 1/s: the DCM error decays at this rate (default 3).
        k_i: DCM integral gain, 1/s² (default 0).
        integral_max_m_s: bound on each axis of ∫(ξ − ξ*) dt, m·s (default 0.05).
        zmp_margin_m: the commanded ZMP's distance inside the support polygon, m (default 0.005).
        k_zmp: ZMP-tracking gain of the torso admittance (default 1).
        zmp_filter_s: time constant of the low-pass on the measured ZMP, s (default 0.01).
        leak_rad_s: natural frequency of the torso offset's leak, rad/s (default 4).
        leak_damping: damping ratio of that leak (default 1).
        max_offset_m: bound on the torso offset per axis, m (default 0.05).
        cop_gain: foot damping admittance A, rad/s per m of CoP error (default 0: off).
        tilt_leak_s: time constant of the sole tilts' return to zero, s (default 2).
        max_tilt_rad: bound on each sole tilt, rad (default 0.1).
        force_gain: foot force difference gain k_f while the plan loads both soles, m/s per N
            (default 0.00005).
        swing_force_gain: the same gain while the plan loads one sole (the swing sole's force
            is then kept at zero: an early touchdown raises it), m/s per N (default 0.0002;
            ``force_gain``'s value when only that is given, :meth:`from_mapping`).
        height_leak_s: time constant of the sole heights' return to zero, s (default 2).
        max_height_m: bound on the sole height difference z, m (default 0.03).
        hip_gain: the upper body's tilt torque per moment m g e the clamp leaves out (e the DCM
            feedback's ZMP beyond the support, m): 1 supplies that moment exactly, for the upper
            body as a rigid flywheel; the default 4 supplies four times it, up to the torque
            bound (an early, near bang-bang swing, Pratt et al. 2006's use of a bounded
            flywheel); 0: the hip strategy is off.
        hip_torque_max_Nm: bound on that torque (excess and return), N·m (default 60).
        max_torso_pitch_rad: bound on the torso's pitch, rad (default 0.3).
        max_torso_roll_rad: bound on the torso's roll, rad (default 0.3).
        max_torso_tilt_rate_rad_s: bound on each tilt rate, rad/s (default 3).
        tilt_return_rad_s: natural frequency of the PD that returns the tilt to zero, rad/s
            (default 3).
        tilt_return_damping: damping ratio of that PD (default 1).
        tilt_cog_gain: share of the tilt's COG shift the torso offset cancels (default 1).
        tilt_about_hips: 1: the tilt turns the upper body about the hips' midpoint
            (:data:`~h5gym.envs.actuation.TILT_PIVOTS`), the flywheel's inertia and COG lever
            those about it (the reset's ``upper_body_hips_inertia_kgm2``,
            ``upper_body_hips_cog_lever_m``); 0 (default): about the torso origin.
    """

    controller: ClassVar[str] = "dcm"

    k_p: float = 3.0
    k_i: float = 0.0
    integral_max_m_s: float = 0.05
    zmp_margin_m: float = 0.005
    k_zmp: float = 1.0
    zmp_filter_s: float = 0.01
    leak_rad_s: float = 4.0
    leak_damping: float = 1.0
    max_offset_m: float = 0.05
    cop_gain: float = 0.0
    tilt_leak_s: float = 2.0
    max_tilt_rad: float = 0.1
    force_gain: float = 0.00005
    swing_force_gain: float = 0.0002
    height_leak_s: float = 2.0
    max_height_m: float = 0.03
    hip_gain: float = 4.0
    hip_torque_max_Nm: float = 60.0
    max_torso_pitch_rad: float = 0.3
    max_torso_roll_rad: float = 0.3
    max_torso_tilt_rate_rad_s: float = 3.0
    tilt_return_rad_s: float = 3.0
    tilt_return_damping: float = 1.0
    tilt_cog_gain: float = 1.0
    tilt_about_hips: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.tilt_leak_s == 0 or self.height_leak_s == 0:
            raise H5GymError("dcm: tilt_leak_s and height_leak_s must be positive")
        if self.tilt_about_hips not in (0.0, 1.0):
            raise H5GymError(f"dcm: tilt_about_hips must be 0 or 1, got {self.tilt_about_hips}")

    @property
    def tilt_pivot(self) -> str:
        """The point the tilt turns about (:data:`~h5gym.envs.actuation.TILT_PIVOTS`)."""
        return "hips" if self.tilt_about_hips else "torso"

    @classmethod
    def from_mapping(cls, gains: Mapping[str, Any]) -> DcmGains:
        """Gains by name; ``force_gain`` given without ``swing_force_gain`` sets both (one gain
        for both phases, as before the two were apart: motion files, tuned gains and trained
        policies' records keep their behaviour). A full record of the gains of before the hip
        strategy (every gain but :data:`HIP_GAINS`: a trained policy's or a tuning result's)
        keeps the hip strategy off (``hip_gain`` 0), as it was recorded."""
        given = dict(gains)
        if "force_gain" in given and "swing_force_gain" not in given:
            given["swing_force_gain"] = given["force_gain"]
        before = {f.name for f in fields(cls)} - set(HIP_GAINS) - {"swing_force_gain"}
        if before <= set(given) and not set(HIP_GAINS) & set(given):
            given["hip_gain"] = 0.0
        return super().from_mapping(given)


#: The hip strategy's gains (:class:`HipStrategy`), which records of older gains do not hold.
HIP_GAINS = (
    "hip_gain",
    "hip_torque_max_Nm",
    "max_torso_pitch_rad",
    "max_torso_roll_rad",
    "max_torso_tilt_rate_rad_s",
    "tilt_return_rad_s",
    "tilt_return_damping",
    "tilt_cog_gain",
    "tilt_about_hips",
)


#: The tuning ranges (low, high) of the gains ``scripts/tune_controller.py`` searches, in the units
#: of :class:`DcmGains` (the others keep their defaults; foot damping stays off, see the module
#: docstring): around the defaults, by a factor of about 3 on each side.
TUNABLE: dict[str, tuple[float, float]] = {
    "k_p": (1.0, 8.0),
    "k_i": (0.0, 5.0),
    "k_zmp": (0.3, 1.5),
    "leak_rad_s": (1.0, 8.0),
    "force_gain": (0.0, 0.0002),
    "swing_force_gain": (0.0, 0.0006),
}


#: How much deeper than ``zmp_margin_m`` inside one loaded patch a commanded ZMP must be for the
#: support polygon's clamp to be skipped, m: far above the rounding of the polygon's edges and its
#: hull's tolerance for nearly collinear corners (1e-9 of a distance), so that the clamp would
#: return that ZMP as it is.
INSIDE_SLACK_M = 1e-6


def _clip(x: float, bound: float) -> float:
    return min(max(x, -bound), bound)


class HipStrategy:
    """The upper body as a flywheel beside the LIPM: a torso tilt whose acceleration moves the CMP
    beyond the support polygon (Pratt et al. 2006, "Capture point"; Stephens 2007).

    With the upper body's inertia I about the tilt axis, a pitch acceleration θ̈ (about world y)
    is a torque τ = I θ̈ whose reaction moves the CMP by +τ / (m g) along x; a roll acceleration
    (about world x) moves it by −τ / (m g) along y: ξ̇ = ω (ξ − p − δ), δ = (τ_p, −τ_r) / (m g).
    A ZMP wanted a distance e beyond the support's edge is the torque τ = k m g (e_x, −e_y)
    (k = ``hip_gain``): the torso leans towards where the ZMP could not go. A PD
    (``tilt_return_rad_s``, ``tilt_return_damping``) brings the tilt back to zero; its torque's
    CMP shift is what the ankles must make up (:meth:`return_shift`). The torque is bounded by
    ``hip_torque_max_Nm``, the rate by ``max_torso_tilt_rate_rad_s`` and by what the torque can
    stop before ``max_torso_pitch_rad`` / ``max_torso_roll_rad`` (|θ̇| ≤ √(2 τ_max / I · (θ_max ∓ θ))).
    The state follows the tilt the environment reports applied (:meth:`follow`). World frame; m,
    s, rad, kg.
    """

    def __init__(self, gains: DcmGains) -> None:
        self.params = gains
        self.tilt = [0.0, 0.0]
        self.rate = [0.0, 0.0]
        self._weight = 1.0
        self._inertia = (1.0, 1.0)
        self._accel_max = (0.0, 0.0)

    def reset(self, mass_kg: float, inertia_kgm2: Sequence[float]) -> None:
        """Zero tilt and rate for a robot of ``mass_kg`` whose upper body has ``inertia_kgm2``
        (pitch, roll), kg·m²."""
        self.tilt, self.rate = [0.0, 0.0], [0.0, 0.0]
        self._weight = float(mass_kg) * GRAVITY
        self._inertia = (float(inertia_kgm2[0]), float(inertia_kgm2[1]))
        torque = self.params.hip_torque_max_Nm
        self._accel_max = (torque / self._inertia[0], torque / self._inertia[1])

    @property
    def at_rest(self) -> bool:
        """No tilt and no tilt rate on either axis: the return PD's torque and its CMP shift are
        zero, and with no excess :meth:`step` leaves the tilt at rest."""
        return self.tilt == [0.0, 0.0] and self.rate == [0.0, 0.0]

    def _return_torque(self) -> list[float]:
        """The PD's torques (pitch, roll), N·m, at the current tilt and rate."""
        g = self.params
        w = g.tilt_return_rad_s
        return [
            -i * (w * w * t + 2.0 * g.tilt_return_damping * w * r)
            for i, t, r in zip(self._inertia, self.tilt, self.rate, strict=True)
        ]

    def return_shift(self) -> tuple[float, float]:
        """The CMP shift δ (world x, y, m) of the return PD's torque this step."""
        tp, tr = self._return_torque()
        return tp / self._weight, -tr / self._weight

    def follow(self, applied: Sequence[float]) -> None:
        """Take the tilt the environment applied (pitch, roll, rad) where it is not the one
        commanded (an IK miss kept the last reachable one, or a wrapper did not pass the tilt on):
        the tilt is then that, at rest."""
        for axis in range(2):
            if applied[axis] != self.tilt[axis]:
                self.tilt[axis], self.rate[axis] = float(applied[axis]), 0.0

    def step(self, excess: Sequence[float], dt: float) -> None:
        """Advance the tilt over ``dt`` (s) with the torque of a ZMP ``excess`` (world x, y, m)
        beyond the support plus the return PD's."""
        g = self.params
        tp, tr = self._return_torque()
        wanted = (tp + g.hip_gain * self._weight * excess[0], tr - g.hip_gain * self._weight * excess[1])
        for axis in range(2):
            a_max = self._accel_max[axis]
            theta_max = g.max_torso_roll_rad if axis else g.max_torso_pitch_rad
            accel = _clip(wanted[axis] / self._inertia[axis], a_max)
            theta = self.tilt[axis]
            rate = _clip(self.rate[axis] + dt * accel, g.max_torso_tilt_rate_rad_s)
            rate = min(
                max(rate, -math.sqrt(2.0 * a_max * max(theta_max + theta, 0.0))),
                math.sqrt(2.0 * a_max * max(theta_max - theta, 0.0)),
            )
            self.rate[axis] = rate
            self.tilt[axis] = _clip(theta + dt * rate, theta_max)


def depth_in_patch(
    point: Sequence[float],
    centre: np.ndarray | Sequence[float],
    rotation: np.ndarray | Sequence[Sequence[float]],
    size: np.ndarray | Sequence[float],
) -> float:
    """How deep a point (world x, y, m) lies in the floor projection of a rectangular patch: its
    distance to the nearest edge of that parallelogram, m, negative outside.

    The patch: centre (3,), m; rotation (3, 3), its frame in the world; size (2,), its extents along
    its x and y, m (arrays or floats, :func:`~h5gym.dynamics.stabilizer.floats`). With u, v the
    horizontal parts of its x and y axes, the point is c + a u + b v; the edges are |a| = s_x / 2
    and |b| = s_y / 2. -inf for a patch tilted so far that its projection is no longer a fair
    parallelogram (|u × v| < 1/2, a tilt beyond 60°).
    """
    (ux, vx, _), (uy, vy, _) = floats(rotation)[:2]
    det = ux * vy - uy * vx
    if det < 0.5:
        return -math.inf
    cx, cy = floats(centre)[:2]
    dx, dy = point[0] - cx, point[1] - cy
    a = (dx * vy - dy * vx) / det
    b = (ux * dy - uy * dx) / det
    sx, sy = floats(size)
    return min((0.5 * sx - abs(a)) * det / math.hypot(vx, vy), (0.5 * sy - abs(b)) * det / math.hypot(ux, uy))


class DcmStabilizer:
    """The LIPM stabilizer of the module docstring as a :class:`~h5gym.controllers.Controller`.

    Reads from ``info`` what the torso compliance reads, plus (at reset) ``contact_names``,
    ``contact_limbs`` and ``contact_size_m``, and ``contact_active_desired``, ``contact_position_desired``,
    ``contact_rotation_desired``, ``contact_cop`` and ``normal_force``. Adds ``dcm`` and
    ``dcm_desired`` (m, (2,)), ``zmp_command`` (m, (2,)), ``zmp_feedback`` (the DCM feedback's
    ZMP before the clamp, m, (2,)), ``zmp_filtered`` (m, (2,)),
    ``contact_share_command`` (each contact's commanded share of the normal force, (k,)),
    ``contact_cop_command`` (m, (k, 3), zeros where the share is 0) and ``compensation_next_m``.
    """

    name = "dcm"

    def __init__(self, **gains: float) -> None:
        self.params = g = DcmGains.from_mapping(gains)
        self.tracker = ZmpTracker(g.k_zmp, g.zmp_filter_s, g.leak_rad_s, g.leak_damping, g.max_offset_m)
        self.dt = 0.0
        self._integral = [0.0, 0.0]
        self._tilt: dict[str, list[float]] = {}
        self._height = 0.0
        #: The contacts, their sizes (m) and which are soles: from the reset's info.
        self._names: tuple[str, ...] = ()
        self._sizes = np.zeros((0, 2))
        self._size_rows: list[list[float]] = []
        self._soles: list[int] = []
        self.hip = HipStrategy(g)
        self._pivot = g.tilt_pivot
        #: The COG shift per radian of torso tilt, m/rad (from the reset's info).
        self._cog_lever = 0.0

    def gains(self) -> dict[str, float]:
        """The gains by name."""
        return asdict(self.params)

    def reset(self, info: MutableMapping[str, Any], control_dt_s: float) -> Command:
        """Zero integral, tilts, heights and torso offset; the first command."""
        self.dt = float(control_dt_s)
        self.tracker.reset(info, control_dt_s)
        self._integral = [0.0, 0.0]
        self._names = tuple(info["contact_names"])
        self._sizes = np.asarray(info["contact_size_m"], dtype=float)
        self._size_rows = self._sizes.tolist()
        self._soles = [i for i, limb in enumerate(info["contact_limbs"]) if limb in SOLE_LIMBS]
        self._tilt = {name: [0.0, 0.0] for name in self._names}
        self._height = 0.0
        if self.params.hip_gain > 0.0:
            keys = HIP_INFO[self.params.tilt_pivot]
            missing = [k for k in keys if k not in info]
            if missing:
                raise H5GymError(f"dcm: hip_gain > 0 needs the reset's info to give {', '.join(missing)}")
            mass, inertia, lever = (info[k] for k in keys)
            self.hip.reset(mass, inertia)
            self._cog_lever = float(lever)
        return self.command(info)

    def command(self, info: MutableMapping[str, Any]) -> Command:
        """The next step's torso offset and sole adjustments from a step's ``info``.

        In floats, one ``tolist`` per array of ``info``, but for the products of the split
        between the soles (:func:`~h5gym.dynamics.stabilizer.split_zmp`, :func:`contact_split`),
        whose numpy (BLAS) rounding the same sums in floats would not repeat.
        """
        g, dt = self.params, self.dt
        zmp_filtered = self.tracker.filter(info)
        omega = math.sqrt(GRAVITY / max(float(info["cog_height_m"]), 1e-3))
        dcm = capture_point(info["cog"].tolist(), info["cog_velocity"].tolist(), omega)
        dcm_d = capture_point(info["cog_desired"].tolist(), info["cog_velocity_desired"].tolist(), omega)
        bound = g.integral_max_m_s
        self._integral = [
            _clip(i + dt * (a - b), bound) for i, a, b in zip(self._integral, dcm, dcm_d, strict=True)
        ]
        zmp_desired = info["zmp_desired"].tolist()
        zmp_cmd = dcm_feedback_zmp(zmp_desired, dcm, dcm_d, self._integral, omega, g.k_p, g.k_i)
        names = self._names
        # The plan's patch frames: the arrays for the split's products, their floats for the rest.
        position, rotation = info["contact_position_desired"], info["contact_rotation_desired"]
        position_rows, rotation_rows = position.tolist(), rotation.tolist()
        active = [i for i, on in enumerate(floats(info["contact_active_desired"])) if on]
        centres = [position_rows[i] for i in active]
        rotations = [rotation_rows[i] for i in active]
        sizes = [self._size_rows[i] for i in active]
        # The clamp returns a ZMP that deep inside one loaded patch as it is (the patch lies in the
        # support polygon): the polygon is built only when none holds it so.
        deep = g.zmp_margin_m + INSIDE_SLACK_M
        hip = g.hip_gain > 0.0
        if hip:  # the ankles make up the CMP shift of the tilt's return
            self.hip.follow(floats(info.get("torso_tilt_rad", self.hip.tilt)))
            if not self.hip.at_rest:
                shift = self.hip.return_shift()
                zmp_cmd = (zmp_cmd[0] - shift[0], zmp_cmd[1] - shift[1])
        zmp_feedback = zmp_cmd
        if active and not any(
            depth_in_patch(zmp_cmd, c, r, s) >= deep
            for c, r, s in zip(centres, rotations, sizes, strict=True)
        ):
            zmp_cmd = clamp_to_polygon(zmp_cmd, patch_hull(centres, rotations, sizes), g.zmp_margin_m)
        # The torso tracks the clamped ZMP, but a measured ZMP between it and the feedback's is
        # left there: the admittance never pulls the ZMP back from where the DCM wants it (which
        # it would do by moving the COM the way the DCM diverges).
        offset = self.tracker.track(nearest_on_segment(zmp_filtered, zmp_cmd, zmp_feedback), info)
        torso_tilt = np.zeros(2)
        excess = (zmp_feedback[0] - zmp_cmd[0], zmp_feedback[1] - zmp_cmd[1])
        if hip and (excess != (0.0, 0.0) or not self.hip.at_rest):  # else the tilt stays at rest
            self.hip.step(excess, dt)
            torso_tilt = np.array(self.hip.tilt)
            # The upper body's COM turns with the torso: the torso moves back by what that shifts
            # the COG (k_cog: torso per COG), so the tilt is angular momentum, not a COG move.
            lever = g.tilt_cog_gain * self._cog_lever
            k_cog, (pitch, roll) = floats(info["k_cog"]), self.hip.tilt
            offset = [
                offset[0] - k_cog[0] * lever * math.sin(pitch),
                offset[1] + k_cog[1] * lever * math.sin(roll),
            ]

        k = len(names)
        shares = [0.0] * k
        cop_cmd = [[0.0, 0.0, 0.0] for _ in range(k)]
        soles = self._soles
        on_soles = bool(active) and all(i in soles for i in active)
        force_shares = [0.0] * k
        if on_soles:
            frames = [rotation[i] for i in active]
            split, cops = split_zmp(zmp_cmd, centres, frames, sizes, rotations)
            for i, share, p in zip(active, split, cops, strict=True):
                shares[i], cop_cmd[i] = share, p
            # The force split the plan's feed-forward assumes, at the commanded ZMP: force control
            # then acts on what a disturbance changes, not on the two rules' difference.
            point = (zmp_cmd[0], zmp_cmd[1], zmp_desired[2])
            if len(active) == 1 and all(map(math.isfinite, point)):
                # contact_split's one share is w / w with w = 1 / (d + ε) finite: exactly 1.
                force_shares[active[0]] = 1.0
            else:
                plan_split = contact_split(
                    np.array(point), [position[i] for i in active], frames, [self._sizes[i] for i in active]
                )[1]
                for i, share in zip(active, plan_split.tolist(), strict=True):
                    force_shares[i] = share
        force, cop = floats(info["normal_force"]), info["contact_cop"].tolist()
        feet: dict[str, list[float]] = {}
        decay = 1.0 - dt / g.tilt_leak_s
        for i in soles:
            tilt = self._tilt.setdefault(names[i], [0.0, 0.0])
            pitch, roll = tilt[0] * decay, tilt[1] * decay
            if shares[i] > 0.0 and force[i] > LOADED_FORCE_N:
                r = rotation_rows[i]
                ex, ey = cop[i][0] - cop_cmd[i][0], cop[i][1] - cop_cmd[i][1]
                dx, dy = r[0][0] * ex + r[1][0] * ey, r[0][1] * ex + r[1][1] * ey
                pitch -= dt * g.cop_gain * dx
                roll += dt * g.cop_gain * dy
            tilt[0], tilt[1] = _clip(pitch, g.max_tilt_rad), _clip(roll, g.max_tilt_rad)
            feet[names[i]] = [0.0, tilt[0], tilt[1]]
        self._height *= 1.0 - dt / g.height_leak_s
        if on_soles and len(soles) == 2:
            a, b = soles
            total = force[a] + force[b]
            if total > LOADED_FORCE_N:
                wanted = (force_shares[a] - force_shares[b]) * total
                gain = g.force_gain if len(active) == 2 else g.swing_force_gain
                self._height += dt * gain * (wanted - (force[a] - force[b]))
            self._height = _clip(self._height, g.max_height_m)
            feet[names[a]][0] = -0.5 * self._height
            feet[names[b]][0] = 0.5 * self._height
        return Command(
            np.array(offset),
            {
                "dcm": np.array(dcm),
                "dcm_desired": np.array(dcm_d),
                "zmp_command": np.array(zmp_cmd),
                "zmp_feedback": np.array(zmp_feedback),
                "zmp_filtered": np.array(zmp_filtered),
                "contact_share_command": np.array(shares),
                "contact_cop_command": np.array(cop_cmd).reshape(k, 3),
                "compensation_next_m": np.array(offset),
                "torso_tilt_command_rad": torso_tilt,
            },
            {name: FootAdjustment(*v) for name, v in feet.items() if any(v)},
            torso_tilt,
            self._pivot,
        )
