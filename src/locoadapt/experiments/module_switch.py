"""``locoadapt study modules``: sub-behaviour modules switched on and off while the robot
runs (issue 19; the authors add and remove modules at run time without relearning).

The scene is the steering task with the climbing task's 0.04 m plate ahead, so that both
modules have something to do: the steering target appears at 2 s, the plate's edge is
0.30 m ahead. Three conditions, the same seeds (trial i is the same robot, target and
noise in every condition until the switch):

- ``both on``: steering and climbing on throughout (the reference);
- ``climb off at T``: climbing switched off at ``switch_s``;
- ``climb on at T``: climbing off until ``switch_s``, then switched on.

Every module's weights are loaded throughout; a switch only gates its sensory signal
(:meth:`~locoadapt.tasks.modules.PathwaySet.switch`). The measures of the module that is
not switched, steering: the heading error over the last 5 s (its success measure) and the
walking speed over the metrics window. A condition "leaves steering working" when its mean
is within the reference's trial spread (mean +- one standard deviation over trials);
the paired differences (trial i against trial i) are reported beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt import metrics
from locoadapt.assembly import assemble
from locoadapt.control.controller import ControllerConfig
from locoadapt.errors import UserError
from locoadapt.io import save_figure, save_json_atomic, write_text_atomic
from locoadapt.learn.rollout import score
from locoadapt.learn.weights import WeightSet, load_shipped
from locoadapt.robots import resolve_robot
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import get_task, registered_modules
from locoadapt.tasks.climb import plate_box
from locoadapt.tasks.modules import ModuleSwitch

MEASURES = (("heading_error_last5s_rad", "heading error, last 5 s (rad)"),
            ("speed_mps", "speed (m/s)"))
"""(key, label) of the steering module's measures compared across conditions."""

INIT_NOISE_RAD = 0.02
"""As the evaluation's initial joint perturbation (rad)."""


@dataclass(frozen=True)
class ModuleSwitchConfig:
    """Settings of the study (saved in ``modules.json``)."""

    trials: int = 10
    seconds: float = 14.0
    switch_s: float = 6.0
    seed: int = 0
    threads: int = 0
    robot: str | None = None
    switched: str = "climb"
    kept: str = "steer"

    def __post_init__(self) -> None:
        if self.trials < 2:
            raise UserError(f"--trials: expected at least 2 (a trial spread), got {self.trials}")
        if not 1.5 < self.switch_s < self.seconds - 5.0:
            raise UserError(f"--switch-s: expected between 1.5 s and {self.seconds - 5.0:g} s "
                            "(the last 5 s measure the heading error)")


CONDITIONS = ("both on", "{m} off at T", "{m} on at T")


def conditions(cfg: ModuleSwitchConfig) -> dict[str, tuple[tuple[str, ...], tuple[ModuleSwitch,
                                                                               ...]]]:
    """Label -> (modules on at the start, switches) of each condition."""
    both = (cfg.kept, cfg.switched)
    return {
        "both on": (both, ()),
        f"{cfg.switched} off at T": (both, (ModuleSwitch(cfg.switch_s, cfg.switched, False),)),
        f"{cfg.switched} on at T": ((cfg.kept,), (ModuleSwitch(cfg.switch_s, cfg.switched,
                                                              True),)),
    }


def run_condition(cfg: ModuleSwitchConfig, weights: WeightSet, on: tuple[str, ...],
                  switches: tuple[ModuleSwitch, ...]) -> dict[str, Any]:
    """One condition's trials: the measures (per trial), heading error and the switched
    module's signal over time (mean over trials)."""
    modules = registered_modules()
    by_name = {m.name: m for m in modules}
    for name in (cfg.kept, cfg.switched):
        if name not in by_name:
            raise UserError(f"module {name!r} is not registered ({', '.join(by_name)})")
        if name not in weights.modules:
            raise UserError(f"the weights have no {name} module")
    robot = weights.robot
    task = replace(get_task(cfg.kept, robot), boxes=(plate_box(),), duration_s=cfg.seconds,
                   uses_modules=tuple(by_name[n] for n in on))
    experiment = assemble(task, cfg.trials, weights, ControllerConfig(),
                          sim=SimulationConfig(n_threads=cfg.threads))
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 19]))
    result = experiment.run(rng, init_noise_rad=INIT_NOISE_RAD, module_switches=switches)
    scored = score(task, result)
    rec = result.recording
    w = rec.window(task.metrics_start_tick)
    values = {**scored.metrics, **task.success(w, result.episode)}
    index = [m.name for m in modules].index(cfg.switched)
    heading = np.abs(np.angle(np.exp(1j * (rec["yaw"] - rec["desired_heading"]))))
    return {"values": {k: values[k] for k, _ in MEASURES},
            "time_s": rec["time_s"][0],
            "heading_error_rad": heading.mean(axis=0),
            "switched_signal": np.abs(rec["signals"][:, :, index, :]).max(axis=2).mean(axis=0),
            "unstable": int(result.unstable.sum())}


def within_spread(reference: np.ndarray, other: np.ndarray) -> dict[str, Any]:
    """Whether ``other``'s mean is within the reference's mean +- std over trials, with the
    paired difference (mean and std of other - reference, trial by trial)."""
    d = other - reference
    ok = bool(abs(np.nanmean(other) - np.nanmean(reference)) <= np.nanstd(reference))
    return {"reference_mean": float(np.nanmean(reference)),
            "reference_std": float(np.nanstd(reference)),
            "mean": float(np.nanmean(other)), "within_spread": ok,
            "paired_difference_mean": float(np.nanmean(d)),
            "paired_difference_std": float(np.nanstd(d))}


def run(cfg: ModuleSwitchConfig, weights: WeightSet | None = None) -> dict[str, Any]:
    """Every condition, and each measure of each switched condition against the
    reference."""
    weights = weights if weights is not None else load_shipped(resolve_robot(cfg.robot))
    runs = {label: run_condition(cfg, weights, on, sw)
            for label, (on, sw) in conditions(cfg).items()}
    ref = runs["both on"]["values"]
    verdicts = {label: {k: within_spread(ref[k], r["values"][k]) for k, _ in MEASURES}
                for label, r in runs.items() if label != "both on"}
    return {"config": asdict(cfg), "robot": weights.robot.name, "runs": runs,
            "comparisons": verdicts,
            "all_within_spread": all(v["within_spread"] for c in verdicts.values()
                                     for v in c.values())}


def render(result: dict[str, Any]) -> str:
    c = result["config"]
    lines = [f"Modules switched while {result['robot']} runs: {c['switched']} toggled at "
             f"{c['switch_s']:g} s, {c['kept']} measured; {c['trials']} seeded trials of "
             f"{c['seconds']:g} s (seed {c['seed']}).", "",
             "| condition | measure | mean | reference mean +- std | within spread | paired "
             "difference |", "|---|---|---|---|---|---|"]
    for label, comp in result["comparisons"].items():
        for k, name in MEASURES:
            v = comp[k]
            lines.append(f"| {label} | {name} | {v['mean']:.4f} | {v['reference_mean']:.4f} "
                         f"+- {v['reference_std']:.4f} | {'yes' if v['within_spread'] else 'no'}"
                         f" | {v['paired_difference_mean']:+.4f} +- "
                         f"{v['paired_difference_std']:.4f} |")
    return "\n".join(lines) + "\n"


def figure(path: Path, result: dict[str, Any]) -> Path:
    """Heading error (mean over trials) and the switched module's signal against time, one
    line per condition, the switch time marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = result["config"]
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for label, r in result["runs"].items():
        style = {"color": "0.3", "lw": 2.5, "zorder": 1} if label == "both on" else {}
        a.plot(r["time_s"], np.rad2deg(r["heading_error_rad"]), label=label, **style)
        b.plot(r["time_s"], r["switched_signal"], label=label, **style)
    for ax in (a, b):
        ax.axvline(c["switch_s"], color="k", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
    a.set_ylabel(f"|heading error| (deg)\n{c['kept']}, mean of {c['trials']}")
    b.set_ylabel(f"|{c['switched']} signal|")
    b.set_xlabel("time (s)")
    a.legend(fontsize=8)
    a.set_title(f"{result['robot']}: the {c['switched']} module switched at "
                f"{c['switch_s']:g} s")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return Path(path)


def write(out: Path, result: dict[str, Any]) -> None:
    """``modules.json``, ``modules.md`` and ``modules.png`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plain = {**result, "runs": {label: {"values": {k: metrics.trial_stat(v)
                                                   for k, v in r["values"].items()},
                                        "unstable": r["unstable"]}
                                for label, r in result["runs"].items()}}
    save_json_atomic(out / "modules.json", plain)
    write_text_atomic(out / "modules.md", render(result))
    figure(out / "modules.png", result)
