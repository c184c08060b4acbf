"""Calibration of the DIL's error unit on MORF (FACTS.md section 3).

The paper's beta = 0.02 is a number whose meaning depends on how the tracking error is
normalised. This script measures, walking straight on flat ground with the shipped base
pattern, (1) the DIL-filtered tracking error (mean over joints) at fixed frequencies, and
(2) the frequency the DIL reaches from 0.30 Hz for a few values of ``error_gain`` (1.0 is
the plain mean that :data:`locoadapt.experiments.course.MORF_DIL` uses), so that the
choice is measured and repeatable:

    python -m locoadapt.experiments.calibrate_dil
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from locoadapt.control.controller import ControllerConfig
from locoadapt.control.dil import DualIntegralLearner
from locoadapt.learn.rollout import morf_controller
from locoadapt.learn.weights import WeightSet, load_shipped
from locoadapt.robots.morf import MJCF_PATH
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.base import MODULES


def straight_run(weights: WeightSet, frequencies_hz, seconds: float, adapt: bool,
                 dil_config, threads: int = 0) -> dict[str, np.ndarray]:
    """Walk straight on flat ground, one simulation per frequency; returns the DIL's
    filtered error (observing only when ``adapt`` is False) and frequency over time."""
    f = np.asarray(frequencies_hz, dtype=float)
    n = f.size
    sim = BatchSimulation(build_model(MJCF_PATH), n, SimulationConfig(n_threads=threads))
    mods = [np.zeros_like(weights.base)] * len(MODULES)
    ctrl = morf_controller(n, weights.base, mods,
                           ControllerConfig(frequency_hz=0.3, adapt_frequency=adapt,
                                            dil=dil_config))
    if not adapt:
        ctrl.cpg.phi = 2 * np.pi * f / 60.0
    observer = DualIntegralLearner(n, 0.0314, dil_config)
    obs = sim.reset()
    err, freq, speed_x = [], [], []
    for _ in range(int(seconds * 60)):
        cmd = ctrl.step(None, obs.joint_pos)
        observer.step(cmd, obs.joint_pos)
        obs = sim.step(cmd)
        err.append(observer.filtered_error if not adapt else ctrl.filtered_error)
        freq.append(ctrl.frequency_hz.copy())
        speed_x.append(obs.body_pos[:, 0].copy())
    return {"error": np.array(err).T, "frequency_hz": np.array(freq).T,
            "x": np.array(speed_x).T}


def main() -> None:
    from locoadapt.experiments.course import MORF_DIL

    weights = load_shipped()
    freqs = [0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.6]
    unit = replace(MORF_DIL, error_gain=1.0)
    r = straight_run(weights, freqs, 20.0, False, unit)
    print("fixed frequency: DIL-filtered error (mean over joints, rad) and speed")
    for i, f in enumerate(freqs):
        v = (r["x"][i, -1] - r["x"][i, 300]) / ((r["x"].shape[1] - 300) / 60)
        print(f"  {f:.1f} Hz  error {r['error'][i, 600:].mean():.4f}  speed {v:.3f} m/s")
    gains = [1.0, 0.5, 0.35, 0.25, 0.18]
    print("DIL from 0.30 Hz, settled frequency (mean of the last 10 s of 80 s) per error_gain")
    for g in gains:
        rr = straight_run(weights, [0.3], 80.0, True, replace(MORF_DIL, error_gain=g))
        print(f"  error_gain {g:.2f}: {rr['frequency_hz'][0, -600:].mean():.3f} Hz"
              f" (at 30 s {rr['frequency_hz'][0, 1800]:.3f} Hz)")


if __name__ == "__main__":
    main()
