"""Candidate slippage definitions compared for convergence in the timestep (issue 16,
item 2): the walks of ``locoadapt convergence-study`` (same seeds, 8 x 10 s per cell),
each candidate's value at 1/240..1/1920 s relative to 1/1920 s and its noise floor.

    python -m locoadapt.experiments.slip_candidates      # about 70 s idle

Candidates: the paper's literal figure (3-D speed, every contact sample), the same with
the horizontal speed, with contact from the normal force (> 1 N, > 3 N), the threshold
count over the stance samples only, and the slip distance per contact over the stance
samples (:func:`locoadapt.metrics.slip_distance`, the one adopted) or over every contact
sample.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from locoadapt import metrics as M
from locoadapt.assembly import assemble
from locoadapt.experiments.convergence import DEFAULT_FREQUENCIES_HZ, DEFAULT_TIMESTEPS_S
from locoadapt.experiments.course import ControllerSpec
from locoadapt.learn.weights import WeightSet, load_shipped
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import get_task


def candidates(weights: WeightSet, frequency_hz: float, timestep_s: float, n: int = 8,
               seconds: float = 10.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Every candidate (n,) for ``n`` seeded straight walks (the convergence study's seeds)."""
    robot = weights.robot
    task = replace(get_task("walk", robot), duration_s=seconds, variation=DEFAULT_VARIATION)
    experiment = assemble(task, n, weights, ControllerSpec(False, frequency_hz).config(robot),
                          enabled=(), sim=SimulationConfig(n_threads=1,
                                                           physics_timestep_s=timestep_s))
    touch: list[np.ndarray] = []
    rng = np.random.default_rng(np.random.SeedSequence([seed, 16]))
    res = experiment.run(rng, init_noise_rad=0.02,
                         channels=["foot_speed", "foot_speed_horizontal", "foot_contact"],
                         callbacks=(lambda s, obs: touch.append(s.foot_touch_n()),))
    k0 = task.metrics_start_tick
    rec = res.recording
    force = np.stack(touch[1:], axis=1)[:, k0:]           # after each tick, as recorded
    v, vh, c = (rec[k][:, k0:] for k in ("foot_speed", "foot_speed_horizontal",
                                         "foot_contact"))
    stance = M.settled_contact(c)
    rate = robot.control_rate_hz
    contacts = np.maximum(np.sum(c[:, 1:] & ~c[:, :-1], axis=1) + c[:, 0], 1)
    return {
        "literal": M.slippage(v, c),
        "horizontal": M.slippage(vh, c),
        "normal_force_1N": M.slippage(vh, force > 1.0),
        "normal_force_3N": M.slippage(vh, force > 3.0),
        "stance_count": np.max(np.sum(stance & (vh > M.SLIP_SPEED_MPS), axis=1)
                               / np.maximum(np.sum(stance, axis=1), 1), axis=1),
        "slip_distance_stance": M.slip_distance(vh, c, rate),
        "slip_distance_all": np.max(np.sum(np.where(c, vh, 0.0), axis=1) / rate / contacts,
                                    axis=1),
    }


def main() -> None:
    weights = load_shipped()
    res = {f: {dt: candidates(weights, f, dt) for dt in DEFAULT_TIMESTEPS_S}
           for f in DEFAULT_FREQUENCIES_HZ}
    fine = min(DEFAULT_TIMESTEPS_S)
    head = " | ".join(f"1/{round(1 / dt)} s" for dt in DEFAULT_TIMESTEPS_S)
    print(f"| candidate | Hz | {head} | noise floor |")
    print("|---|---|" + "---|" * len(DEFAULT_TIMESTEPS_S) + "---|")
    for name in res[DEFAULT_FREQUENCIES_HZ[0]][fine]:
        for f in DEFAULT_FREQUENCIES_HZ:
            ref = res[f][fine][name]
            floor = 2 * np.std(ref, ddof=1) / np.sqrt(len(ref)) / np.mean(ref)
            cells = [f"{np.mean(res[f][dt][name]):.4g} "
                     f"({100 * (np.mean(res[f][dt][name]) / np.mean(ref) - 1):+.0f}%)"
                     for dt in DEFAULT_TIMESTEPS_S]
            print(f"| {name} | {f:g} | " + " | ".join(cells) + f" | {100 * floor:.0f}% |")


if __name__ == "__main__":
    main()
