"""Hand-made reference patterns (no learning): used by tests and as a sanity baseline."""

from __future__ import annotations

import numpy as np

from locoadapt.robots.morf import constants as morf


def handmade_tripod_offsets(
    phase_rad: np.ndarray,
    leg_phase: np.ndarray = morf.TRIPOD_PHASE,
    tc_amplitude_rad: float = 0.35,
    cf_lift_rad: float = 0.35,
    ft_lift_rad: float = 0.2,
) -> np.ndarray:
    """A textbook tripod gait as joint offsets from the standing pose.

    Legs with ``leg_phase`` +1 swing (lifted, TC moving forward) while ``sin(phase) > 0``;
    the other tripod is half a period later. Shapes: ``phase_rad`` (n,) -> (n, 6, 3) rad.
    """
    phase = np.asarray(phase_rad, dtype=float)[:, None] + np.where(leg_phase > 0, 0.0, np.pi)
    s, co = np.sin(phase), np.cos(phase)
    out = np.zeros(phase.shape + (3,))
    out[..., 0] = -tc_amplitude_rad * co
    lift = np.maximum(s, 0.0)
    out[..., 1] = cf_lift_rad * lift
    out[..., 2] = ft_lift_rad * lift
    return out


def handmade_tripod_commands(time_s: float, frequency_hz: float, n_sims: int) -> np.ndarray:
    """(n_sims, 18) joint targets (rad) of :func:`handmade_tripod_offsets` at ``time_s``."""
    phase = np.full(n_sims, 2 * np.pi * frequency_hz * time_s)
    return morf.STANDING_POSE + handmade_tripod_offsets(phase).reshape(n_sims, -1)
