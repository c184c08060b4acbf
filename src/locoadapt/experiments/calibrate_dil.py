"""Calibration of the DIL's error unit on MORF (FACTS.md section 3).

The paper's beta = 0.02 is a number whose meaning depends on how the tracking error is
normalised. This script measures, walking straight on flat ground with the shipped base
pattern, (1) the DIL-filtered tracking error (mean over joints) at fixed frequencies (the
DIL runs as an observer), and (2) the frequency the DIL reaches from 0.30 Hz for a few
values of ``error_gain`` (1.0 is the plain mean that MORF's calibration,
:data:`locoadapt.robots.morf.MORF_DIL`, uses), so that the choice is measured and
repeatable:

    python -m locoadapt.experiments.calibrate_dil
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from locoadapt.assembly import assemble
from locoadapt.control.controller import ControllerConfig
from locoadapt.control.dil import DILConfig
from locoadapt.learn.weights import WeightSet, load_shipped
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import get_task


def straight_run(weights: WeightSet, frequencies_hz, seconds: float, adapt: bool,
                 dil_config: DILConfig, threads: int = 0) -> dict[str, np.ndarray]:
    """Walk straight on flat ground (the walk task's scene, base pattern only), one
    simulation per start frequency; returns the DIL's filtered error, the frequency and
    the body x position over time, (n, T) each."""
    task = replace(get_task("walk", weights.robot), duration_s=seconds)
    f = np.asarray(frequencies_hz, dtype=float)
    n = f.size
    experiment = assemble(task, n, (weights.base, []),
                          ControllerConfig(frequency_hz=float(f[0]), adapt_frequency=adapt,
                                           observe_error=True, dil=dil_config),
                          modules=(), sim=SimulationConfig(n_threads=threads),
                          frequencies_hz=f, reset_dil=True)
    res = experiment.run(np.random.default_rng(0),
                         channels=("filtered_error", "frequency_hz", "body_pos"))
    rec = res.recording
    return {"error": rec["filtered_error"], "frequency_hz": rec["frequency_hz"],
            "x": rec["body_pos"][..., 0]}


def main() -> None:
    weights = load_shipped()
    dil = weights.robot.dil
    freqs = [0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.6]
    r = straight_run(weights, freqs, 20.0, False, replace(dil, error_gain=1.0))
    print("fixed frequency: DIL-filtered error (mean over joints, rad) and speed")
    for i, f in enumerate(freqs):
        v = (r["x"][i, -1] - r["x"][i, 300]) / ((r["x"].shape[1] - 300) / 60)
        print(f"  {f:.1f} Hz  error {r['error'][i, 600:].mean():.4f}  speed {v:.3f} m/s")
    gains = [1.0, 0.5, 0.35, 0.25, 0.18]
    print("DIL from 0.30 Hz, settled frequency (mean of the last 10 s of 80 s) per error_gain")
    for g in gains:
        rr = straight_run(weights, [0.3], 80.0, True, replace(dil, error_gain=g))
        print(f"  error_gain {g:.2f}: {rr['frequency_hz'][0, -600:].mean():.3f} Hz"
              f" (at 30 s {rr['frequency_hz'][0, 1800]:.3f} Hz)")


if __name__ == "__main__":
    main()
