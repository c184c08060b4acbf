"""Locomotion metrics computed from recorded rollouts (pure numpy).

Every function takes arrays with a leading sim axis ``n`` and a time axis ``T`` (and, where
relevant, a trailing leg ``L`` or joint ``J`` axis) and returns one value per sim, shape
``(n,)``. Inputs are never modified. The reward terms follow the paper (Thor, Strohmer &
Manoonpong 2021, section 3, eqs. 7-9): distance d, instability gamma, body height error xi,
slippage (varsigma) and heading error delta; the comparison measures (section 4, Figure 4) are
cost of transport, raw tracking error, mean |roll| and |tilt|, and getting stuck on steps.

Non-finite inputs propagate (NaN in, NaN out). A rollout that went numerically unstable should
be scored with :data:`WORST` (see :func:`with_worst`).

Angles are in rad, lengths in m, speeds in m/s, torques in N m, powers in W.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from locoadapt.errors import UserError

#: Instability cap of the paper ("limited at 8"), in the mixed unit deg^2 + m^2.
INSTABILITY_CAP = 8.0
#: Angle unit of the instability's variances: degrees (see :func:`instability`).
ANGLE_UNITS_PER_RAD = 180.0 / math.pi
#: MORF mass and gravity used for the cost of transport (FACTS.md section 4).
MORF_MASS_KG = 4.2
GRAVITY_MPS2 = 9.82

#: Worst value of each metric, used for rollouts that went numerically unstable.
#: distance 0 m (no progress); instability the cap; body height error 1 m (far larger than
#: MORF's ~0.1 m walking height errors); slippage 1 (always slipping); heading error pi (facing
#: away); cost of transport and tracking error inf; mean |angle| pi; stuck fraction 1.
WORST: MappingProxyType[str, float] = MappingProxyType(
    {
        "distance": 0.0,
        "instability": INSTABILITY_CAP,
        "body_height_error": 1.0,
        "slippage": 1.0,
        "heading_error": math.pi,
        "cost_of_transport": math.inf,
        "tracking_error": math.inf,
        "mean_abs": math.pi,
        "stuck_fraction": 1.0,
    }
)


def with_worst(name: str, values: np.ndarray) -> np.ndarray:
    """Copy of ``values`` (n,) with non-finite entries (NaN, +-inf) replaced by WORST[name]."""
    if name not in WORST:
        raise UserError(
            f"metrics.with_worst: unknown metric {name!r}; expected one of {sorted(WORST)}"
        )
    v = np.array(values, dtype=np.float64)
    v[~np.isfinite(v)] = WORST[name]
    return v


# ---------------------------------------------------------------------- validation helpers
def _arr(x: object, name: str, ndim: int, dtype: type = np.float64) -> np.ndarray:
    a = np.asarray(x, dtype=dtype)
    if a.ndim != ndim or any(s == 0 for s in a.shape):
        expected = {2: "(n, T)", 3: "(n, T, k)"}.get(ndim, f"{ndim}-D")
        raise UserError(
            f"metrics: {name} must have shape {expected} and be non-empty, got shape {a.shape}"
        )
    return a


def _same_shape(ref: np.ndarray, ref_name: str, **others: np.ndarray) -> None:
    for name, a in others.items():
        if a.shape != ref.shape:
            raise UserError(
                f"metrics: {name} must have the shape of {ref_name} {ref.shape}, got {a.shape}"
            )


def _positive(value: float, name: str) -> float:
    if not isinstance(value, int | float | np.integer | np.floating) or isinstance(value, bool):
        raise UserError(f"metrics: {name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise UserError(f"metrics: {name} must be finite and > 0, got {value!r}")
    return float(value)


def _per_sim(x: object, n: int, name: str) -> np.ndarray:
    """Scalar or (n,) -> (n,) float array."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise UserError(f"metrics: {name} must be a scalar or shape ({n},), got {a.shape}")
    return a


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Wrap angles (rad, any shape) to (-pi, pi]; a new array."""
    x = np.asarray(x, dtype=np.float64)
    return np.pi - np.mod(np.pi - x, 2.0 * np.pi)


# ---------------------------------------------------------------------- reward terms
def distance_along(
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
        raise UserError(f"metrics: position_xy must have shape (n, T, 2), got {p.shape}")
    if (direction is None) == (heading_rad is None):
        raise UserError("metrics.distance_along: give exactly one of direction and heading_rad")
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
            raise UserError(
                f"metrics: direction must have shape (2,) or ({n}, 2), got {np.shape(direction)}"
            )
        norm = np.linalg.norm(u, axis=-1, keepdims=True)
        if not np.all(norm > 0):
            raise UserError("metrics: direction must be a non-zero vector")
        u = u / norm
    disp = p[:, -1, :] - p[:, 0, :]
    return np.sum(disp * u, axis=-1)


def instability(
    roll: np.ndarray,
    pitch: np.ndarray,
    yaw: np.ndarray,
    height: np.ndarray,
    cap: float = INSTABILITY_CAP,
    angle_scale: float = ANGLE_UNITS_PER_RAD,
) -> np.ndarray:
    """Instability gamma, shape (n,): the paper's gamma (eqs. 7-9).

    gamma = min(var(tilt) + var(roll) + var(pan) + var(height), cap), with tilt = pitch and
    pan = yaw; variances are over time (population variance, ddof = 0). The inputs are in
    rad and m; the angles are converted with ``angle_scale`` before the variance, by default
    to degrees (variance in deg^2), the height stays in m (m^2). Why degrees: the paper caps
    gamma at 8 "to avoid negative returns becoming too large", which only ever bites with
    angles in degrees (8 deg^2 is a ~2.8 degree wobble); in rad^2 even a robot rolling over
    stays below 8, and the term would not shape the gait at all. Yaw is unwrapped along time
    first, so crossing +-pi does not count as a 2 pi swing.

    Args:
        roll, pitch, yaw: body orientation, each (n, T), rad.
        height: body height, (n, T), m.
        cap: upper limit (the paper: 8), > 0.
        angle_scale: angle units per rad in the variance (180/pi: degrees; 1.0: rad).
    """
    r = _arr(roll, "roll", 2)
    p = _arr(pitch, "pitch", 2)
    y = _arr(yaw, "yaw", 2)
    h = _arr(height, "height", 2)
    _same_shape(r, "roll", pitch=p, yaw=y, height=h)
    cap = _positive(cap, "cap")
    k2 = float(angle_scale) ** 2
    gamma = (
        k2 * (np.var(p, axis=1) + np.var(r, axis=1) + np.var(np.unwrap(y, axis=1), axis=1))
        + np.var(h, axis=1)
    )
    return np.minimum(gamma, cap)


def body_height_error(height: np.ndarray, desired_height_m: np.ndarray | float) -> np.ndarray:
    """Body height error xi (m), shape (n,): |mean over time of height - desired| (eqs. 7-8).

    Args:
        height: body height, (n, T), m.
        desired_height_m: desired walking height, scalar or (n,), m.
    """
    h = _arr(height, "height", 2)
    desired = _per_sim(desired_height_m, h.shape[0], "desired_height_m")
    return np.abs(np.mean(h, axis=1) - desired)


def slippage(
    foot_speed: np.ndarray, contact: np.ndarray, threshold_mps: float = 0.025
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
        raise UserError(f"metrics: contact must be a bool array, got dtype {c.dtype}")
    _same_shape(v, "foot_speed", contact=c)
    thr = _positive(threshold_mps, "threshold_mps")
    n_contact = np.sum(c, axis=1)  # (n, L)
    n_slip = np.sum(c & (v > thr), axis=1)
    frac = np.divide(n_slip, n_contact, out=np.zeros(n_contact.shape), where=n_contact > 0)
    return np.max(frac, axis=1)


def heading_error(yaw: np.ndarray, target_yaw: np.ndarray | float) -> np.ndarray:
    """Heading direction error delta (rad, 0..pi), shape (n,): the paper's delta (eq. 8).

    delta = mean over time of |wrap(yaw - target)|, wrap to (-pi, pi].

    Args:
        yaw: body heading, (n, T), rad (wrapped or not).
        target_yaw: desired heading, (n, T), (n,) or scalar, rad.
    """
    y = _arr(yaw, "yaw", 2)
    t = np.asarray(target_yaw, dtype=np.float64)
    if t.ndim == 1:
        t = _per_sim(t, y.shape[0], "target_yaw")[:, None]
    elif t.ndim == 2 and t.shape != y.shape:
        raise UserError(
            f"metrics: target_yaw must be a scalar, ({y.shape[0]},) or {y.shape}, got {t.shape}"
        )
    elif t.ndim > 2:
        raise UserError(
            f"metrics: target_yaw must be a scalar, ({y.shape[0]},) or {y.shape}, got {t.shape}"
        )
    return np.mean(np.abs(wrap_angle(y - t)), axis=1)


def unwrap_yaw(yaw: np.ndarray) -> np.ndarray:
    """Continuous yaw (rad), (n, T) -> (n, T): removes 2 pi jumps along time (np.unwrap).

    Consecutive samples are assumed to differ by less than pi.
    """
    y = _arr(yaw, "yaw", 2)
    return np.unwrap(y, axis=1)


# ---------------------------------------------------------------------- comparison measures
def cost_of_transport(
    torque: np.ndarray,
    joint_velocity: np.ndarray,
    velocity_mps: np.ndarray | float,
    mass_kg: float = MORF_MASS_KG,
    gravity_mps2: float = GRAVITY_MPS2,
    min_velocity_mps: float = 1e-6,
) -> np.ndarray:
    """Cost of transport (dimensionless), shape (n,): CoT = P / (m g v) (paper section 4).

    P = mean over time of sum over joints |torque * angular velocity| (W), the mechanical
    power with negative work counted as spent. A sim with v <= ``min_velocity_mps`` (standing,
    or walking backwards) gets CoT = inf.

    Args:
        torque: joint torque, (n, T, J), N m.
        joint_velocity: joint angular velocity, (n, T, J), rad/s.
        velocity_mps: walking velocity along the path, scalar or (n,), m/s.
        mass_kg: robot mass, kg (MORF 4.2).
        gravity_mps2: gravitational acceleration, m/s^2 (9.82).
        min_velocity_mps: velocities at or below this give inf, m/s (>= 0).
    """
    tau = _arr(torque, "torque", 3)
    omega = _arr(joint_velocity, "joint_velocity", 3)
    _same_shape(tau, "torque", joint_velocity=omega)
    v = _per_sim(velocity_mps, tau.shape[0], "velocity_mps")
    m = _positive(mass_kg, "mass_kg")
    g = _positive(gravity_mps2, "gravity_mps2")
    if not (math.isfinite(min_velocity_mps) and min_velocity_mps >= 0):
        raise UserError(
            f"metrics: min_velocity_mps must be finite and >= 0, got {min_velocity_mps!r}"
        )
    power = np.mean(np.sum(np.abs(tau * omega), axis=2), axis=1)
    moving = v > min_velocity_mps
    cot = np.full(v.shape, np.inf)
    cot[moving] = power[moving] / (m * g * v[moving])
    cot[np.isnan(v)] = np.nan
    return cot


def tracking_error(commanded: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """Raw joint tracking error (rad), shape (n,): mean over time and joints of
    |commanded - measured| (no beta offset, no filtering, no delay; paper Figure 4B).

    Args:
        commanded, measured: joint positions, each (n, T, J), rad.
    """
    c = _arr(commanded, "commanded", 3)
    m = _arr(measured, "measured", 3)
    _same_shape(c, "commanded", measured=m)
    return np.mean(np.abs(c - m), axis=(1, 2))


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
            raise UserError(f"metrics: mask must be a bool array, got dtype {region.dtype}")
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


def stuck_fraction(
    progress_m: np.ndarray,
    dt_s: float,
    window_s: float = 3.0,
    min_progress_m: float = 0.02,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Fraction of the eligible time spent stuck (0..1), shape (n,).

    Eligible samples are those that can be stuck: t >= w (a full window) and inside the
    region; the result is stuck samples / eligible samples, 0 where none is eligible.
    Arguments as :func:`stuck_mask`.
    """
    s = stuck_mask(progress_m, dt_s, window_s, min_progress_m, mask)
    p = np.asarray(progress_m)
    w = _window_samples(dt_s, window_s)
    eligible = np.ones(p.shape, dtype=bool) if mask is None else np.array(mask, dtype=bool)
    eligible[:, :w] = False
    n_el = np.sum(eligible, axis=1)
    return np.divide(np.sum(s, axis=1), n_el, out=np.zeros(p.shape[0]), where=n_el > 0)
