"""Pure-controller demo: SO(2) CPG + CPG-RBF network + DIL on the synthetic servo plant.

No physics: the plant is :class:`~locoadapt.control.plant.SyntheticServoPlant` (speed
limit 1.7 rad/s, lag 0.5, 4-tick transport delay). Two simulations run in one batch from
0.30 Hz: sim 0 keeps the nominal speed limit, sim 1 loses 30 % of it half-way through.
Plots the joint targets (and positions) of one leg against time and the DIL frequency
and filtered-error traces; returns the summary numbers.

Run: ``PYTHONPATH=src python -m locoadapt.experiments.controller_demo [out_dir]``.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

from locoadapt.control.cpg import SO2CPG, hz_to_phi
from locoadapt.control.dil import DILConfig, DualIntegralLearner
from locoadapt.control.network import CPGRBFNetwork, fit_pattern_weights
from locoadapt.control.plant import SyntheticServoPlant
from locoadapt.control.rbf import RBFLayer
from locoadapt.errors import UserError
from locoadapt.robots import get_robot

MORF = get_robot("morf")
"""The robot whose joint layout and tripod phases the demo uses."""
JOINTS, LEGS = MORF.joint_types, MORF.legs
N_JOINT_TYPES, N_JOINTS = MORF.n_joint_types, MORF.n_joints

control_rate_hz = 60.0
start_frequency_hz = 0.30
speed_limit_radps = 1.7
speed_drop_fraction = 0.30
plant_lag = 0.5
plant_delay_steps = 4
amplitude_rad = (0.4, 0.3, 0.2)
"""TC, CF, FT amplitudes of the demo pattern (TC and FT in phase, CF a quarter ahead)."""
sensor_noise_rad = 0.001
settle_band = 0.10
"""Settled: filtered error within +-10 % of beta."""


def _pattern(theta: np.ndarray) -> np.ndarray:
    a = np.asarray(amplitude_rad)
    return a * np.stack([np.cos(theta), np.sin(theta), np.cos(theta)], axis=1)


def _last_exit(mask_ok: np.ndarray) -> int:
    """Index from which ``mask_ok`` stays True (len if it never does)."""
    bad = np.nonzero(~mask_ok)[0]
    return 0 if len(bad) == 0 else int(bad[-1]) + 1


def run_controller_demo(out_dir: pathlib.Path, duration_s: float = 120.0, seed: int = 0) -> dict:
    """Run the demo, save ``controller_demo_joints.png`` and ``controller_demo_dil.png``
    into ``out_dir`` and return summary numbers:

    - ``settled_frequency_nominal_hz``: sim 0, mean over the last 10 % of the run;
    - ``settled_frequency_reduced_hz``: sim 1 (speed limit -30 % from ``duration_s / 2``),
      mean over the last 10 %;
    - ``settling_time_s``: sim 0, time from which the filtered error stays within
      +-10 % of beta;
    - ``drop_settling_time_s``: sim 1, time after the drop from which the frequency stays
      within 2 % of its final value;
    - ``final_filtered_error_rad``: both sims at the end; ``beta_rad``; ``plots``.

    ``seed`` drives the sensor noise (``sensor_noise_rad`` std on measured positions).
    """
    if not duration_s >= 20.0:
        raise UserError(f"duration_s: expected at least 20 s, got {duration_s}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    n = 2
    rbf = RBFLayer.from_cpg()
    net = CPGRBFNetwork(rbf, fit_pattern_weights(rbf, _pattern), MORF.leg_phase)
    phi0 = hz_to_phi(start_frequency_hz, control_rate_hz)
    config = DILConfig(control_rate_hz=control_rate_hz)
    cpg = SO2CPG(n, phi=phi0)
    dil = DualIntegralLearner(n, phi0, config)
    plant = SyntheticServoPlant(
        n, N_JOINTS, speed_limit_radps, plant_lag, control_rate_hz, delay_steps=plant_delay_steps
    )

    n_ticks = int(round(duration_s * control_rate_hz))
    drop_tick = n_ticks // 2
    t = np.arange(n_ticks) / control_rate_hz
    freq = np.empty((n_ticks, n))
    err = np.empty((n_ticks, n))
    leg_targets = np.empty((n_ticks, N_JOINT_TYPES))
    leg_positions = np.empty((n_ticks, N_JOINT_TYPES))
    for k in range(n_ticks):
        if k == drop_tick:
            plant.speed_limit_radps = [
                speed_limit_radps,
                (1 - speed_drop_fraction) * speed_limit_radps,
            ]
        targets = net(cpg.step(dil.phi)).reshape(n, N_JOINTS)
        measured = plant.step(targets)
        measured += rng.normal(0.0, sensor_noise_rad, measured.shape)
        dil.step(targets, measured)
        freq[k] = dil.frequency_hz
        err[k] = dil.filtered_error
        leg_targets[k] = targets[0, :N_JOINT_TYPES]
        leg_positions[k] = measured[0, :N_JOINT_TYPES]

    tail = slice(int(0.9 * n_ticks), n_ticks)
    f_nom = float(freq[tail, 0].mean())
    f_red = float(freq[tail, 1].mean())
    in_band = np.abs(err[:, 0] - config.beta) < settle_band * config.beta
    settle_idx = _last_exit(in_band)
    after = freq[drop_tick:, 1]
    drop_idx = _last_exit(np.abs(after - f_red) < 0.02 * f_red)

    # --- plots ---------------------------------------------------------------------------
    window_s = 6.0
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, (t0, title) in zip(
        axes,
        [(0.0, f"start ({start_frequency_hz:.2f} Hz)"), (t[drop_tick] - window_s, "settled")],
        strict=True,
    ):
        sel = (t >= t0) & (t < t0 + window_s)
        for j, name in enumerate(JOINTS):
            (line,) = ax.plot(t[sel], leg_targets[sel, j], label=f"{name} target")
            ax.plot(t[sel], leg_positions[sel, j], "--", color=line.get_color(), lw=1)
        ax.set_title(f"leg {LEGS[0]}: {title} (dashed: measured)")
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("joint offset (rad)")
    axes[0].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    joints_png = out_dir / "controller_demo_joints.png"
    fig.savefig(joints_png, dpi=110)
    plt.close(fig)

    fig, (ax_f, ax_e) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    labels = (
        "nominal speed limit",
        f"speed limit -{speed_drop_fraction:.0%} at {t[drop_tick]:.0f} s",
    )
    for i, label in enumerate(labels):
        ax_f.plot(t, freq[:, i], label=label)
        ax_e.plot(t, err[:, i], label=label)
    ax_e.axhline(config.beta, color="k", ls=":", label="beta")
    for ax in (ax_f, ax_e):
        ax.axvline(t[drop_tick], color="grey", lw=0.8)
    ax_f.set_ylabel("CPG frequency (Hz)")
    ax_e.set_ylabel("filtered error (rad)")
    ax_e.set_xlabel("time (s)")
    ax_f.legend(fontsize=8)
    ax_e.legend(fontsize=8)
    fig.tight_layout()
    dil_png = out_dir / "controller_demo_dil.png"
    fig.savefig(dil_png, dpi=110)
    plt.close(fig)

    return {
        "settled_frequency_nominal_hz": f_nom,
        "settled_frequency_reduced_hz": f_red,
        "settling_time_s": settle_idx / control_rate_hz,
        "drop_settling_time_s": drop_idx / control_rate_hz,
        "final_filtered_error_rad": [float(x) for x in err[-1]],
        "beta_rad": config.beta,
        "plots": [str(joints_png), str(dil_png)],
    }


if __name__ == "__main__":
    summary = run_controller_demo(
        pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/controller_demo")
    )
    for key, value in summary.items():
        print(f"{key}: {value}")
