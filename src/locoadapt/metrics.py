"""Locomotion metrics computed from recorded rollouts (pure numpy).

Every function takes arrays with a leading sim axis ``n`` and a time axis ``T`` (and, where
relevant, a trailing leg ``L`` or joint ``J`` axis) and returns one value per sim, shape
``(n,)``. Inputs are never modified. The reward terms follow the paper (Thor, Strohmer &
Manoonpong 2021, section 3, eqs. 7-9): distance d, instability gamma, body height error xi,
slippage (varsigma) and heading error delta; the comparison measures (section 4, Figure 4) are
cost of transport, raw tracking error, mean |roll| and |tilt|, and getting stuck on steps.
Beside the paper's literal slippage the comparison reports the slip distance per stance
(:func:`slip_distance`), which converges in the physics timestep.

Per-tick quantities (:func:`mechanical_power`, :func:`electrical_power` and its split
:func:`power_terms`, :func:`joint_tracking_error`) reduce the last (joint) axis; every
episode records them as channels (:func:`tick_channels`) and :func:`locomotion_metrics`
computes the comparison measures of a recorded window from them. Metric names are also the
reward-term names.

Non-finite inputs propagate (NaN in, NaN out). A rollout that went numerically unstable gets
the :data:`WORST` reward terms.

Angles are in rad, lengths in m, speeds in m/s, torques in N m, powers in W; the one
exception is the instability gamma, a sum of variances in deg^2 and cm^2 (the paper's scale
for its cap of 8, see :func:`instability`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from locoadapt.angles import wrap_angle
from locoadapt.control.rowmath import ordered_sum

#: Instability cap of the paper ("limited at 8"), in the mixed unit deg^2 + cm^2.
INSTABILITY_CAP = 8.0
#: Units of the instability's variances (see :func:`instability`): degrees, centimetres.
ANGLE_UNITS_PER_RAD = 180.0 / math.pi
HEIGHT_UNITS_PER_M = 100.0
#: Gravity used by the paper's cost of transport (FACTS.md section 4).
GRAVITY_MPS2 = 9.82
#: A foot in ground contact moving faster than this slips (authors' simulation, m/s).
SLIP_SPEED_MPS = 0.025

#: Worst value of each reward term (keyed by the term names, which are the metric names),
#: given to rollouts that went numerically unstable so that learning ranks them last:
#: distance 0 m (no progress); instability the cap; height error 1 m (far larger than
#: MORF's ~0.1 m walking height errors); slippage 1 (always slipping); heading error pi
#: (facing away).
WORST: MappingProxyType[str, float] = MappingProxyType(
    {
        "distance": 0.0,
        "instability": INSTABILITY_CAP,
        "height_error": 1.0,
        "slippage": 1.0,
        "heading_error": math.pi,
        "tilt": math.pi / 2,            # mean |pitch| (rad) of the tilt task: upright no more
        "height_excess": 1.0,           # m above the low task's limit: far above any body
    }
)


# ---------------------------------------------------------------------- validation helpers


def _arr(x: object, name: str, ndim: int, dtype: type = np.float64) -> np.ndarray:
    a = np.asarray(x, dtype=dtype)
    if a.ndim != ndim or any(s == 0 for s in a.shape):
        expected = {2: "(n, T)", 3: "(n, T, k)"}.get(ndim, f"{ndim}-D")
        raise ValueError(
            f"metrics: {name} must have shape {expected} and be non-empty, got shape {a.shape}"
        )
    return a


def _same_shape(ref: np.ndarray, ref_name: str, **others: np.ndarray) -> None:
    for name, a in others.items():
        if a.shape != ref.shape:
            raise ValueError(
                f"metrics: {name} must have the shape of {ref_name} {ref.shape}, got {a.shape}"
            )


def _positive(value: float, name: str) -> float:
    if not isinstance(value, int | float | np.integer | np.floating) or isinstance(value, bool):
        raise ValueError(f"metrics: {name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"metrics: {name} must be finite and > 0, got {value!r}")
    return float(value)


def _per_sim(x: object, n: int, name: str) -> np.ndarray:
    """Scalar or (n,) -> (n,) float array."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"metrics: {name} must be a scalar or shape ({n},), got {a.shape}")
    return a


# ---------------------------------------------------------------------- reward terms
def distance(
    position_xy: np.ndarray,
    direction: np.ndarray | float | None = None,
    *,
    heading_rad: np.ndarray | float | None = None,
) -> np.ndarray:
    """Distance walked along a direction (m), shape (n,): the paper's d (eqs. 7-9).

    d = (p[T-1] - p[0]) . u, the displacement of the body from the first to the last sample
    projected on the unit walking direction u (negative when walking backwards).

    Args:
        position_xy: body position in the ground plane, (n, T, 2), m.
        direction: u as a vector, (2,) shared or (n, 2) per sim (normalised here; must be
            non-zero), or a scalar heading angle (rad, from the x axis towards y).
        heading_rad: alternatively, heading angle(s) in rad, scalar or (n,); give exactly one
            of ``direction`` and ``heading_rad``.
    """
    p = _arr(position_xy, "position_xy", 3)
    n = p.shape[0]
    if p.shape[2] != 2:
        raise ValueError(f"metrics: position_xy must have shape (n, T, 2), got {p.shape}")
    if (direction is None) == (heading_rad is None):
        raise ValueError("metrics.distance: give exactly one of direction and heading_rad")
    if direction is not None and np.ndim(direction) == 0:
        heading_rad, direction = direction, None
    if heading_rad is not None:
        ang = _per_sim(heading_rad, n, "heading_rad")
        u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    else:
        u = np.asarray(direction, dtype=np.float64)
        if u.shape == (2,):
            u = np.broadcast_to(u, (n, 2))
        if u.shape != (n, 2):
            raise ValueError(
                f"metrics: direction must have shape (2,) or ({n}, 2), got {np.shape(direction)}"
            )
        norm = np.linalg.norm(u, axis=-1, keepdims=True)
        if not np.all(norm > 0):
            raise ValueError("metrics: direction must be a non-zero vector")
        u = u / norm
    disp = p[:, -1, :] - p[:, 0, :]
    return np.sum(disp * u, axis=-1)


def fluctuation(x: np.ndarray, control_rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """``x`` (n, T) minus its slow trend: the part of the signal faster than ``cutoff_hz``
    (a zero-phase second-order Butterworth low-pass gives the trend; a new array)."""
    from scipy.signal import butter, filtfilt

    a = _arr(x, "x", 2)
    nyquist = _positive(control_rate_hz, "control_rate_hz") / 2.0
    b_, a_ = butter(2, _positive(cutoff_hz, "cutoff_hz") / nyquist)
    if a.shape[1] <= 3 * max(len(a_), len(b_)):
        return a - a.mean(axis=1, keepdims=True)      # too short for a trend
    # odd extension over up to 3 time constants, so that the filter has settled at the
    # edges (a ramp, a turn, is extended as a ramp and stays a trend)
    pad = min(a.shape[1] - 1, int(3 * control_rate_hz / cutoff_hz))
    return a - filtfilt(b_, a_, a, axis=1, padtype="odd", padlen=pad)


def instability(
    roll: np.ndarray,
    pitch: np.ndarray,
    yaw: np.ndarray,
    height: np.ndarray,
    control_rate_hz: float,
    gait_frequency_hz: float,
    cap: float = INSTABILITY_CAP,
    pan: bool = True,
) -> np.ndarray:
    """Instability gamma (deg^2 + cm^2), shape (n,): the paper's gamma (eqs. 7-9).

        gamma = min(var(tilt') + var(roll') + var(pan') [deg^2] + var(height') [cm^2], cap)

    the paper's "sum of variance in body tilt, roll, pan, and body height", capped at 8,
    taken over the fluctuations x' of each signal about its slow trend: the part faster
    than half the gait frequency (:func:`fluctuation`; 0.15 Hz for the 0.30 Hz learning
    gait, whose body oscillation is at twice the stride frequency). Tilt = pitch, pan =
    the (continuous) yaw. A commanded turn, a step up onto a plate or a slow drift are
    trends, not instability ("instability penalizes movements that are not in the walking
    direction"); wobbling, bouncing and banging into a riser are fluctuations.

    Measured (seeded rollouts): a gentle learned walking gait 0.5, a learned climb onto the
    plate 5; the same base pushing against the plate without climbing 49 (capped), wild
    weights (std 0.3) at the cap in 90% of rollouts. Three other definitions were measured
    and rejected (README, "Rewards"): variances of the raw signals in deg^2 sat at the cap in
    every steering and climbing rollout (the commanded turn counted as pan, pitching onto
    the plate as instability); mean angles in degrees made climbing a losing trade under
    eq. 9 (the module learned to stop at the plate); mean angles in rad (the authors'
    framework) were too weak to shape the walking gait (PI^BB learned a bouncing gait with
    20 deg^2 of pitch variance whose tracking error kept the DIL from rising).

    Args:
        roll, pitch, yaw: body orientation, each (n, T), rad (yaw continuous).
        height: body height, (n, T), m.
        control_rate_hz: sample rate of the signals.
        gait_frequency_hz: the gait's frequency; the trend is what is slower than half.
        cap: upper limit (the paper: 8), > 0.
        pan: count the pan (yaw) term; the steering task leaves it out, as the authors'
            framework does (turning is that task's job, and a gait that turns by changing
            its stride turns in steps).
    """
    r = _arr(roll, "roll", 2)
    p = _arr(pitch, "pitch", 2)
    y = _arr(yaw, "yaw", 2)
    h = _arr(height, "height", 2)
    _same_shape(r, "roll", pitch=p, yaw=y, height=h)
    cap = _positive(cap, "cap")
    cut = _positive(gait_frequency_hz, "gait_frequency_hz") / 2.0

    def var(x: np.ndarray, scale: float) -> np.ndarray:
        return np.var(scale * fluctuation(x, control_rate_hz, cut), axis=1)

    gamma = var(p, ANGLE_UNITS_PER_RAD) + var(r, ANGLE_UNITS_PER_RAD) + var(h, HEIGHT_UNITS_PER_M)
    if pan:
        gamma = gamma + var(np.unwrap(y, axis=1), ANGLE_UNITS_PER_RAD)
    return np.minimum(gamma, cap)


def height_error(height: np.ndarray, desired_height_m: np.ndarray | float) -> np.ndarray:
    """Body height error xi (m), shape (n,): |mean over time of height - desired| (eqs. 7-8).

    Args:
        height: body height, (n, T), m.
        desired_height_m: desired walking height, scalar or (n,), m.
    """
    h = _arr(height, "height", 2)
    desired = _per_sim(desired_height_m, h.shape[0], "desired_height_m")
    return np.abs(np.mean(h, axis=1) - desired)


def height_excess(height: np.ndarray, max_height_m: np.ndarray | float) -> np.ndarray:
    """Mean over time of how far the body is above ``max_height_m`` (m), shape (n,): the
    one-sided height penalty of the authors' "low" behaviour (a body higher than a limit
    is penalised, a lower one is not).

    Args:
        height: body height (clearance), (n, T), m.
        max_height_m: the highest body height without penalty, scalar or (n,), m.
    """
    h = _arr(height, "height", 2)
    limit = _per_sim(max_height_m, h.shape[0], "max_height_m")
    return np.mean(np.maximum(h - limit[:, None], 0.0), axis=1)


def slippage(
    foot_speed: np.ndarray, contact: np.ndarray, threshold_mps: float = SLIP_SPEED_MPS
) -> np.ndarray:
    """Slippage (dimensionless, 0..1), shape (n,): the paper's varsigma (eqs. 7-9).

    For each leg, the fraction of its ground-contact samples in which the leg tip moves faster
    than ``threshold_mps`` (strictly greater); a leg never in contact counts 0. The worst
    (largest) leg is returned: 1 means some leg slips whenever it touches the ground.

    Args:
        foot_speed: leg tip speed, (n, T, L), m/s (magnitude; e.g. horizontal speed).
        contact: tip-ground contact, (n, T, L) bool.
        threshold_mps: speed above which a contacting tip is slipping, m/s, > 0.
    """
    v = _arr(foot_speed, "foot_speed", 3)
    c = np.asarray(contact)
    if c.dtype != np.bool_:
        raise ValueError(f"metrics: contact must be a bool array, got dtype {c.dtype}")
    _same_shape(v, "foot_speed", contact=c)
    thr = _positive(threshold_mps, "threshold_mps")
    n_contact = np.sum(c, axis=1)  # (n, L)
    n_slip = np.sum(c & (v > thr), axis=1)
    frac = np.divide(n_slip, n_contact, out=np.zeros(n_contact.shape), where=n_contact > 0)
    return np.max(frac, axis=1)


def settled_contact(contact: np.ndarray) -> np.ndarray:
    """Contact samples inside a stance, (n, T, L) bool: in contact, and in contact at the
    sample before and the sample after too (so neither the touchdown nor the lift-off
    sample, nor a window edge, whose neighbour is unknown)."""
    c = np.asarray(contact)
    if c.dtype != np.bool_:
        raise ValueError(f"metrics: contact must be a bool array, got dtype {c.dtype}")
    out = np.zeros(c.shape, dtype=bool)
    if c.shape[1] >= 3:
        out[:, 1:-1] = c[:, 1:-1] & c[:, :-2] & c[:, 2:]
    return out


def slip_distance(
    foot_speed_horizontal: np.ndarray, contact: np.ndarray, control_rate_hz: float,
) -> np.ndarray:
    """Slip distance per stance (m), shape (n,): for each leg, the distance its tip slides
    along the ground while it carries the body (its stance samples,
    :func:`settled_contact`: neither the first nor the last sample of a contact), summed
    and divided by the leg's number of contacts; worst leg. A leg without contacts
    counts 0.

    The converging slippage figure, reported beside the paper's literal one
    (:func:`slippage`, also the reward term). The literal figure counts contact samples
    faster than 0.025 m/s: a threshold on a sampled speed, dominated by the samples in which
    a foot arrives or leaves (in the issue's probe 82-94% of its slipping samples), whose
    number depends on how finely the physics resolves the contact. This one integrates the
    sliding speed (no threshold) over the stance alone. Measured (8 seeded 10 s walks per
    cell, ``locoadapt convergence-study``): its noise floor is 3-14% of its value against
    12-25% for the literal figure, and it moves by 0% / 13% / 7% between 1/960 and 1/1920 s
    at 1.1 / 0.30 / 1.6 Hz.

    Args:
        foot_speed_horizontal: leg tip speed along the ground, (n, T, L), m/s.
        contact: tip-ground contact, (n, T, L) bool.
        control_rate_hz: sample rate (Hz).
    """
    v = _arr(foot_speed_horizontal, "foot_speed_horizontal", 3)
    c = np.asarray(contact)
    _same_shape(v, "foot_speed_horizontal", contact=c)
    stance = settled_contact(c)
    dt = 1.0 / _positive(control_rate_hz, "control_rate_hz")
    slid = np.sum(np.where(stance, v, 0.0), axis=1) * dt          # (n, L)
    contacts = np.sum(c[:, 1:] & ~c[:, :-1], axis=1) + c[:, 0]
    per = np.divide(slid, contacts, out=np.zeros(slid.shape), where=contacts > 0)
    return np.max(per, axis=1)


def heading_error(yaw: np.ndarray, target_yaw: np.ndarray | float) -> np.ndarray:
    """Heading direction error delta (rad, 0..pi), shape (n,): the paper's delta (eq. 8).

    delta = mean over time of |wrap(yaw - target)| (:func:`locoadapt.angles.wrap_angle`).

    Args:
        yaw: body heading, (n, T), rad (wrapped or not).
        target_yaw: desired heading, (n, T), (n,) or scalar, rad.
    """
    y = _arr(yaw, "yaw", 2)
    t = np.asarray(target_yaw, dtype=np.float64)
    if t.ndim == 1:
        t = _per_sim(t, y.shape[0], "target_yaw")[:, None]
    elif t.ndim == 2 and t.shape != y.shape:
        raise ValueError(
            f"metrics: target_yaw must be a scalar, ({y.shape[0]},) or {y.shape}, got {t.shape}"
        )
    elif t.ndim > 2:
        raise ValueError(
            f"metrics: target_yaw must be a scalar, ({y.shape[0]},) or {y.shape}, got {t.shape}"
        )
    return np.mean(np.abs(wrap_angle(y - t)), axis=1)


# ---------------------------------------------------------------------- comparison measures
def joint_sum(x: np.ndarray) -> np.ndarray:
    """Sum over the last (joint) axis in index order, ``(..., J) -> (...)``, whatever the
    array's memory layout: numpy sums a contiguous axis pairwise but a strided one (an
    ``(n, J)`` array in Fortran order, as MuJoCo's batch arrays come sliced) one element
    after another, so the last digit of a row would change with the number of rows beside
    it (a rollout's power differed between a batch of 3 and a batch of 1; see
    :mod:`locoadapt.control.rowmath`)."""
    x = np.asarray(x, dtype=np.float64)
    return ordered_sum(np.moveaxis(x, -1, 0))


def mechanical_power(torque: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
    """Mechanical power per tick (W), ``(..., J) -> (...)``: sum over joints of
    |torque x angular velocity| (the paper's P, negative work counted as spent).

    Args:
        torque: joint torque, (..., J), N m.
        joint_velocity: joint angular velocity, (..., J), rad/s.
    """
    tau = np.asarray(torque, dtype=np.float64)
    omega = np.asarray(joint_velocity, dtype=np.float64)
    if tau.shape != omega.shape:
        raise ValueError(f"metrics: torque {tau.shape} and joint_velocity {omega.shape} differ")
    return joint_sum(np.abs(tau * omega))


@dataclass(frozen=True)
class MotorModel:
    """A DC servo motor as the electrical-power model sees it (output side of the gears).

    The same model drives the simulated servo (:class:`locoadapt.robots.spec.ServoSpec`):
    winding voltage u V, current I = (u V - Ke omega) / R, output torque tau = Kt I.

    Attributes:
        resistance_ohm: winding resistance R (V / stall current).
        torque_constant_nm_per_a: output torque per ampere Kt (stall torque / stall
            current, gear losses included).
        back_emf_constant_vs_per_rad: back-EMF per output speed Ke (V / no-load speed).
        supply_voltage_v: supply voltage V.
        standby_current_a: current drawn by an idle servo (electronics).
    """

    resistance_ohm: float
    torque_constant_nm_per_a: float
    back_emf_constant_vs_per_rad: float
    supply_voltage_v: float
    standby_current_a: float

    def standby_power_w(self, n_servos: int) -> float:
        """What ``n_servos`` idle servos draw together (W): V x I_standby each."""
        return n_servos * self.supply_voltage_v * self.standby_current_a


def _motor_state(torque: np.ndarray, joint_velocity: np.ndarray, motor: MotorModel,
                 current_a: np.ndarray | None, back_emf_v: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    tau = np.asarray(torque, dtype=np.float64)
    omega = np.asarray(joint_velocity, dtype=np.float64)
    if tau.shape != omega.shape:
        raise ValueError(f"metrics: torque {tau.shape} and joint_velocity {omega.shape} differ")
    if (current_a is None) != (back_emf_v is None):
        raise ValueError("metrics: give both current_a and back_emf_v, or neither")
    if current_a is None:
        current = tau / motor.torque_constant_nm_per_a
        emf = motor.back_emf_constant_vs_per_rad * omega
    else:
        current = np.asarray(current_a, dtype=np.float64)
        emf = np.asarray(back_emf_v, dtype=np.float64)
        _same_shape(tau, "torque", current_a=current, back_emf_v=emf)
    return tau, omega, current, emf


def power_terms(torque: np.ndarray, joint_velocity: np.ndarray, motor: MotorModel,
                current_a: np.ndarray | None = None, back_emf_v: np.ndarray | None = None
                ) -> dict[str, np.ndarray]:
    """The electrical power of DC servo motors split into where it goes, per tick (W),
    each ``(..., J) -> (...)``.

    Per joint the winding carries the current I and sees the voltage u V = I R + e, e the
    back-EMF, so the supply delivers u V I = I^2 R + e I = copper + mechanical + gear:

    - ``mechanical_w``: tau omega, the work done at the output (signed; the gear train's
      Coulomb friction, a joint frictionloss in the simulation, takes its part of it);
    - ``copper_w``: I^2 R (paid also when holding a load still);
    - ``gear_w``: e I - tau omega = (Ke - Kt) I omega, the gear train's loss (Kt / Ke of
      the motor's torque reaches the output);
    - ``unrecovered_w``: sum of max(-u V I, 0): a joint driven by its load feeds power
      back; none is credited (the driver burns it), so it counts as spent;
    - ``standby_w``: V x I_standby per servo;
    - ``electrical_w``: what the supply delivers, sum of max(u V I, 0) + standby
      = mechanical + copper + gear + unrecovered + standby.

    ``current_a`` and ``back_emf_v`` (..., J): the simulated motor's own current and
    back-EMF (:attr:`locoadapt.sim.sensors.Observation.motor_current_a`), which follow its
    per-servo variation and motor performance; without them the nominal motor's I = tau /
    Kt and e = Ke omega.
    """
    tau, omega, current, emf = _motor_state(torque, joint_velocity, motor, current_a,
                                            back_emf_v)
    copper = current**2 * motor.resistance_ohm
    supply = copper + emf * current               # u V I per joint
    mech = tau * omega
    standby = np.full(tau.shape[:-1], motor.standby_power_w(tau.shape[-1]))
    return {"mechanical_w": joint_sum(mech), "copper_w": joint_sum(copper),
            "gear_w": joint_sum(emf * current - mech),
            "unrecovered_w": joint_sum(np.maximum(-supply, 0.0)),
            "standby_w": standby,
            "electrical_w": joint_sum(np.maximum(supply, 0.0)) + standby}


def electrical_power(torque: np.ndarray, joint_velocity: np.ndarray, motor: MotorModel,
                     current_a: np.ndarray | None = None, back_emf_v: np.ndarray | None = None,
                     *, standby: bool = True) -> np.ndarray:
    """Electrical power per tick (W), ``(..., J) -> (...)``, of DC servo motors.

    Per joint the motor takes u V I = I^2 R + e I from the supply, with I = torque / Kt and
    e = Ke omega for the nominal motor, so u V I = I^2 R + (Ke / Kt) torque x omega
    (Ke / Kt = 1.40 for the XM430: the gear train's loss): the copper loss of making the
    torque (paid also when holding a load still, which the paper's mechanical
    P = |torque x omega| counts as free), the mechanical power it delivers and what the
    gears lose on the way (:func:`power_terms`; ``current_a``, ``back_emf_v``: the
    simulated motor's own). A joint whose load drives it (u V I < 0) is credited no
    regeneration: its P is at least 0. Every servo also draws its standby current
    V x I_standby (left out with ``standby=False``: the motors alone).
    """
    tau, _, current, emf = _motor_state(torque, joint_velocity, motor, current_a, back_emf_v)
    per_joint = np.maximum(current * (current * motor.resistance_ohm + emf), 0.0)
    total = joint_sum(per_joint)
    return total + motor.standby_power_w(tau.shape[-1]) if standby else total


def joint_tracking_error(commanded: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """Joint tracking error per tick (rad), ``(..., J) -> (...)``: the mean over joints of
    |commanded - measured| (no beta offset, no filtering; paper Figure 4B). The raw error
    compares the target the servos held during the tick
    (:attr:`Observation.applied_command`) with the joint position at its end; the delayed
    one (:class:`DelayedTrackingError`) the command of the forward model's system delay
    ago, as the DIL does."""
    c = np.asarray(commanded, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    if c.shape != m.shape:
        raise ValueError(f"metrics: commanded {c.shape} and measured {m.shape} differ")
    return joint_sum(np.abs(c - m)) / c.shape[-1]


def cost_of_transport(
    power_w: np.ndarray,
    velocity_mps: np.ndarray | float,
    mass_kg: float,
    gravity_mps2: float = GRAVITY_MPS2,
    min_velocity_mps: float = 1e-3,
) -> np.ndarray:
    """Cost of transport (dimensionless), shape (n,): CoT = P / (m g v) (paper section 4).

    P is the mean over time of the per-tick power ``power_w`` (W; :func:`mechanical_power`
    is the paper's). A sim with v <= ``min_velocity_mps`` (standing, or walking backwards)
    has no cost of transport: NaN. The default, 1 mm/s, is "not walking": a robot that
    stands and settles by a few micrometres per second would otherwise get a CoT of tens
    (MORF walks at 0.03 to 0.3 m/s).

    Args:
        power_w: power per tick, (n, T), W.
        velocity_mps: walking velocity along the path, scalar or (n,), m/s.
        mass_kg: robot mass, kg.
        gravity_mps2: gravitational acceleration, m/s^2 (the paper: 9.82).
        min_velocity_mps: velocities at or below this give NaN, m/s (>= 0).
    """
    p = _arr(power_w, "power_w", 2)
    v = _per_sim(velocity_mps, p.shape[0], "velocity_mps")
    m = _positive(mass_kg, "mass_kg")
    g = _positive(gravity_mps2, "gravity_mps2")
    if not (math.isfinite(min_velocity_mps) and min_velocity_mps >= 0):
        raise ValueError(
            f"metrics: min_velocity_mps must be finite and >= 0, got {min_velocity_mps!r}"
        )
    power = np.mean(p, axis=1)
    moving = v > min_velocity_mps
    cot = np.full(v.shape, np.nan)
    cot[moving] = power[moving] / (m * g * v[moving])
    return cot


def mean_abs(x: np.ndarray) -> np.ndarray:
    """Mean over time of |x|, (n, T) -> (n,); used for mean |roll| and |tilt| (rad)."""
    a = _arr(x, "x", 2)
    return np.mean(np.abs(a), axis=1)


# ---------------------------------------------------------------------- getting stuck
def _window_samples(dt_s: float, window_s: float) -> int:
    dt = _positive(dt_s, "dt_s")
    w = _positive(window_s, "window_s")
    return max(1, round(w / dt))


def stuck_mask(
    progress_m: np.ndarray,
    dt_s: float,
    window_s: float = 3.0,
    min_progress_m: float = 0.02,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Stuck samples, (n, T) bool.

    With w = max(1, round(window_s / dt_s)) samples, sample t is stuck when t >= w, the
    progress over the window ending at t is below the threshold,
    ``progress_m[:, t] - progress_m[:, t - w] < min_progress_m``, and the robot is inside the
    region at t (``mask[:, t]``; everywhere when ``mask`` is None). The first w samples are
    never stuck (no full window yet). NaN progress is never stuck.

    Args:
        progress_m: progress along the path (e.g. distance walked towards the goal), (n, T), m.
        dt_s: sample interval, s (> 0).
        window_s: sliding window length, s (> 0).
        min_progress_m: progress needed per window not to be stuck, m (> 0).
        mask: where the test applies (e.g. inside the steps zone), (n, T) bool, or None.
    """
    p = _arr(progress_m, "progress_m", 2)
    w = _window_samples(dt_s, window_s)
    thr = _positive(min_progress_m, "min_progress_m")
    if mask is None:
        region = np.ones(p.shape, dtype=bool)
    else:
        region = np.asarray(mask)
        if region.dtype != np.bool_:
            raise ValueError(f"metrics: mask must be a bool array, got dtype {region.dtype}")
        _same_shape(p, "progress_m", mask=region)
    stuck = np.zeros(p.shape, dtype=bool)
    if p.shape[1] > w:
        gain = p[:, w:] - p[:, :-w]
        stuck[:, w:] = (gain < thr) & region[:, w:]
    return stuck


def stuck_episodes(
    progress_m: np.ndarray,
    dt_s: float,
    window_s: float = 3.0,
    min_progress_m: float = 0.02,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Number of separate stuck episodes, (n,) int.

    An episode is a maximal run of consecutive stuck samples (:func:`stuck_mask`); a
    contiguous stuck stretch counts once however long it lasts. With the defaults, a robot
    that stops for more than 3 s inside the region gives one episode; a stop shorter than
    the window gives none when it walks at least 0.02 m in every 3 s otherwise. The fraction
    of runs that ever got stuck (the paper's "stuck on 66.67% of climbs") is
    ``np.mean(stuck_episodes(...) > 0)``. Arguments as :func:`stuck_mask`.
    """
    s = stuck_mask(progress_m, dt_s, window_s, min_progress_m, mask)
    starts = s[:, 1:] & ~s[:, :-1]
    return (np.sum(starts, axis=1) + s[:, 0]).astype(np.int64)


# ---------------------------------------------------------------------- recorded windows
class DelayedTrackingError:
    """Per-tick tracking error against the delayed forward model (rad), a stateful channel:
    the mean over joints of |command of ``delay_steps`` ticks ago - joint position now|,
    the comparison the DIL makes (eq. 3, f(n - Delta_S) - s(n)). With ``delay_steps`` = 1
    (the command latency alone) it is the raw error. Before ``delay_steps`` commands exist
    the first applied command stands in for the missing ones."""

    def __init__(self, delay_steps: int):
        if delay_steps < 1:
            raise ValueError(f"delay_steps must be >= 1, got {delay_steps}")
        self.delay_steps = int(delay_steps)
        self._buf: np.ndarray | None = None
        self._k = 0

    def __call__(self, sample: Mapping[str, np.ndarray]) -> np.ndarray:
        cmd = np.asarray(sample["commands"], dtype=float)
        if self._buf is None:
            self._buf = np.repeat(np.asarray(sample["applied_command"], dtype=float)[None],
                                  self.delay_steps, axis=0)
        slot = self._k % self.delay_steps
        past = self._buf[slot].copy()           # the command of delay_steps ticks ago
        self._buf[slot] = cmd
        self._k += 1
        return joint_tracking_error(past, sample["joint_pos"])


def _electrical_channel(motor: MotorModel, standby: bool
                        ) -> Callable[[Mapping[str, np.ndarray]], np.ndarray]:
    def channel(s: Mapping[str, np.ndarray]) -> np.ndarray:
        return electrical_power(s["joint_torque"], s["joint_vel"], motor,
                                s.get("motor_current_a"), s.get("motor_back_emf_v"),
                                standby=standby)
    return channel


def tick_channels(delay_steps: int, motor: MotorModel
                  ) -> dict[str, Callable[[Mapping[str, np.ndarray]], np.ndarray]]:
    """The per-tick quantities every episode records, derived from the tick's sample (fresh
    stateful channels for one episode): mechanical power, electrical power (with and
    without the standby current: ``electrical_power_w``, ``motor_power_w``; from the
    simulated motor's own current and back-EMF where the plant reports them), the raw and
    the delayed tracking error. Recording them instead of the joint arrays keeps long
    course trials small; :func:`locomotion_metrics` reads them."""
    return {
        "power_w": lambda s: mechanical_power(s["joint_torque"], s["joint_vel"]),
        "electrical_power_w": _electrical_channel(motor, standby=True),
        "motor_power_w": _electrical_channel(motor, standby=False),
        "tracking_error": lambda s: joint_tracking_error(s["applied_command"], s["joint_pos"]),
        "tracking_error_delayed": DelayedTrackingError(delay_steps),
    }


def locomotion_metrics(w: Mapping[str, np.ndarray], mass_kg: float,
                       control_rate_hz: float) -> dict[str, np.ndarray]:
    """The comparison measures (paper Fig. 4) of a recorded window, per sim (n,).

    ``w`` maps names to (n, T, ...) arrays: ``progress_m``, ``roll``, ``pitch``, ``yaw``,
    ``desired_heading``, ``foot_speed``, ``foot_contact`` and the :func:`tick_channels`.

    Returns: ``speed_mps`` (progress over the window's duration, (T - 1) ticks),
    ``mean_power_w`` and ``cost_of_transport`` (the paper's mechanical power; NaN without
    forward motion), ``mean_electrical_power_w`` and ``cost_of_transport_electrical``
    (:func:`electrical_power`), ``tracking_error_delayed`` (against the delayed forward
    model) and ``tracking_error`` (raw), ``heading_error`` (rad), ``roll`` and ``tilt``
    (mean |angle|, rad), ``slippage`` (the paper's literal figure, :func:`slippage`) and
    ``slip_distance_m`` (the converging one, :func:`slip_distance`; NaN without
    ``foot_speed_horizontal``). ``mean_motor_power_w`` and
    ``cost_of_transport_electrical_no_standby`` are the electrical figures without the
    servos' standby current (``motor_power_w``).
    """
    p = _arr(w["progress_m"], "progress_m", 2)
    duration_s = max(p.shape[1] - 1, 1) / _positive(control_rate_hz, "control_rate_hz")
    speed = (p[:, -1] - p[:, 0]) / duration_s
    power, electrical = w["power_w"], w["electrical_power_w"]
    motors = w["motor_power_w"]
    horizontal = w.get("foot_speed_horizontal")
    return {
        "speed_mps": speed,
        "mean_power_w": np.mean(power, axis=1),
        "cost_of_transport": cost_of_transport(power, speed, mass_kg),
        "mean_electrical_power_w": np.mean(electrical, axis=1),
        "cost_of_transport_electrical": cost_of_transport(electrical, speed, mass_kg),
        "mean_motor_power_w": np.mean(motors, axis=1),
        "cost_of_transport_electrical_no_standby": cost_of_transport(motors, speed, mass_kg),
        "tracking_error_delayed": np.mean(w["tracking_error_delayed"], axis=1),
        "tracking_error": np.mean(w["tracking_error"], axis=1),
        "heading_error": heading_error(w["yaw"], w["desired_heading"]),
        "roll": mean_abs(w["roll"]),
        "tilt": mean_abs(w["pitch"]),
        "slippage": slippage(w["foot_speed"], w["foot_contact"]),
        "slip_distance_m": (np.full(p.shape[0], np.nan) if horizontal is None else
                            slip_distance(horizontal, w["foot_contact"], control_rate_hz)),
    }


def trial_stat(v: np.ndarray) -> dict[str, Any]:
    """Mean and std over the finite values of the per-trial ``v`` (None when there are
    none), and every value (None where not finite): the JSON summary of a metric."""
    v = np.asarray(v, dtype=float)
    finite = v[np.isfinite(v)]
    return {"mean": float(np.mean(finite)) if finite.size else None,
            "std": float(np.std(finite)) if finite.size else None,
            "values": [float(x) if np.isfinite(x) else None for x in v]}
