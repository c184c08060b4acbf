"""The system delay of the simulated MORF, measured from the servos' response (issue 16,
item 4), independent of any controller's score.

MORF hangs in the air (held by its weld, the floor moved away), and every joint is
commanded through the simulation's 60 Hz loop (with its command latency) as the
controller would command it:

- **sine responses** at frequencies across the gait band (0.30 to 1.6 Hz), amplitude
  0.15 rad about the standing pose: per joint, the phase lag of the joint position's
  fundamental behind the command's, as a delay in ticks (lag / (2 pi f) x 60 Hz);
- **a step response**: a 0.1 rad step of every joint; dead time (first tick the joint
  moved 2% of the step), 50% and 90% times (ticks after the command).

The system delay Delta_S of the DIL (eq. 3: f(n - Delta_S) against s(n)) is the mean of
the sine delays over the gait band, rounded to whole ticks:
:data:`locoadapt.robots.morf.constants.system_delay_ticks` holds the value this measures
(``tests/sim/test_delay.py`` re-measures it). The same sines through the servo model
behind the emulated bus (:func:`servo_model_sine_delay_ticks`) are reported beside it.
Run ``locoadapt servo-delay OUT`` for the numbers and the response figure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.io import atomic_files, deferred_interrupts, save_json_atomic, write_text_atomic
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig

GAIT_BAND_HZ: tuple[float, ...] = (0.30, 0.50, 0.75, 1.0, 1.25, 1.6)
"""Frequencies of the sine responses: the CPG's range between learning and 1.6 Hz."""
SINE_AMPLITUDE_RAD = 0.15
STEP_RAD = 0.10


@dataclass(frozen=True)
class DelayConfig:
    frequencies_hz: tuple[float, ...] = GAIT_BAND_HZ
    amplitude_rad: float = SINE_AMPLITUDE_RAD
    step_rad: float = STEP_RAD
    periods: int = 3
    physics_timestep_s: float | None = None


def _hanging(robot: RobotSpec, physics_timestep_s: float | None) -> BatchSimulation:
    model = build_model(robot.mjcf_path)
    floor = model.geom("floor").id
    model.geom_contype[floor] = model.geom_conaffinity[floor] = 0      # nothing to touch
    return BatchSimulation(model, 1, robot, SimulationConfig(
        release_time_s=1e9, n_threads=1, physics_timestep_s=physics_timestep_s))


def _sine_delay(step, pose: np.ndarray, rate: float, frequency_hz: float,
                amplitude_rad: float, periods: int) -> dict[str, Any]:
    """Phase lag (as ticks) and gain of each joint's response; ``step(cmd)`` sends one
    tick's command (J,) and returns the joint positions (J,) at the end of the tick."""
    n_period = round(rate / frequency_hz)
    settle = n_period
    n = settle + periods * n_period
    t = np.arange(1, n + 1) / rate
    cmds, pos = np.empty((n, len(pose))), np.empty((n, len(pose)))
    for k in range(n):
        cmds[k] = pose + amplitude_rad * np.sin(2 * np.pi * frequency_hz * t[k])
        pos[k] = step(cmds[k])
    window = slice(settle, n)
    # the position read at sample k against the command sent at sample k
    basis = np.exp(-2j * np.pi * frequency_hz * t[window])
    c_hat = (cmds[window] - pose).T @ basis
    p_hat = (pos[window] - pos[window].mean(axis=0)).T @ basis
    lag = np.mod(np.angle(c_hat / p_hat), 2 * np.pi)   # > 0: position behind the command
    return {"frequency_hz": frequency_hz,
            "delay_ticks": (lag / (2 * np.pi * frequency_hz) * rate).tolist(),
            "gain": (np.abs(p_hat) / np.abs(c_hat)).tolist()}


def sine_delay_ticks(robot: RobotSpec, frequency_hz: float, amplitude_rad: float,
                     periods: int = 3, physics_timestep_s: float | None = None
                     ) -> dict[str, Any]:
    """Delay (ticks) of every joint's response to a sine command at ``frequency_hz`` in
    the MuJoCo simulation: the phase lag of the position's fundamental behind the
    command's over ``periods`` whole periods after one period of settling; also the gain
    (amplitude ratio)."""
    sim = _hanging(robot, physics_timestep_s)
    return _sine_delay(lambda cmd: sim.step(cmd[None]).joint_pos[0], robot.standing_pose_rad,
                       robot.control_rate_hz, frequency_hz, amplitude_rad, periods)


def servo_model_sine_delay_ticks(frequency_hz: float, amplitude_rad: float,
                                 periods: int = 3) -> dict[str, Any]:
    """The same sine response of the servo model behind the emulated bus's ``servo`` mode
    and the ``servo-model`` backend (:class:`locoadapt.hardware.servo_model.ServoModelPlant`,
    the Dynamixel plant's tick semantics: goals written, servos read, one tick later),
    without the pty: the bus adds wall-clock timing, not dynamics."""
    from locoadapt.hardware.servo_model import ServoModelPlant

    plant = ServoModelPlant()
    pose = np.asarray(plant.reset().joint_pos[0], dtype=float)       # the standing pose
    return _sine_delay(lambda cmd: plant.step(cmd[None]).joint_pos[0], pose,
                       plant.config.control_rate_hz, frequency_hz, amplitude_rad, periods)


def step_response(robot: RobotSpec, step_rad: float, seconds: float = 1.0,
                  physics_timestep_s: float | None = None) -> dict[str, Any]:
    """Every joint's response to a ``step_rad`` step command sent at tick 0: positions
    (ticks x joints), dead time (first tick it moved 2% of the step), t50 and t90 (ticks
    after the command was computed)."""
    sim = _hanging(robot, physics_timestep_s)
    pose = robot.standing_pose_rad
    for _ in range(30):                                 # settle at the pose
        sim.step(pose[None])
    start = sim.observe().joint_pos[0].copy()
    n = round(seconds * robot.control_rate_hz)
    pos = np.empty((n, robot.n_joints))
    for k in range(n):
        pos[k] = sim.step((pose + step_rad)[None]).joint_pos[0]
    frac = (pos - start) / step_rad

    def first(level: float) -> list[int | None]:
        out = []
        for j in range(robot.n_joints):
            hit = np.flatnonzero(frac[:, j] >= level)
            out.append(int(hit[0]) + 1 if hit.size else None)   # sample k = after tick k+1
        return out

    return {"step_rad": step_rad, "positions_rad": (pos - start).tolist(),
            "dead_time_ticks": first(0.02), "t50_ticks": first(0.5), "t90_ticks": first(0.9)}


def measure(robot: RobotSpec, cfg: DelayConfig | None = None) -> dict[str, Any]:
    """Sine delays across the band, the step response, and the system delay they give."""
    cfg = cfg or DelayConfig()
    sines = [sine_delay_ticks(robot, f, cfg.amplitude_rad, cfg.periods, cfg.physics_timestep_s)
             for f in cfg.frequencies_hz]
    per_f = [float(np.mean(s["delay_ticks"])) for s in sines]
    step = step_response(robot, cfg.step_rad, physics_timestep_s=cfg.physics_timestep_s)
    mean_delay = float(np.mean(per_f))
    servo_model = [servo_model_sine_delay_ticks(f, cfg.amplitude_rad, cfg.periods)
                   for f in cfg.frequencies_hz]
    return {"sines": sines, "mean_delay_ticks_by_frequency": dict(zip(
                [f"{f:g}" for f in cfg.frequencies_hz], per_f, strict=True)),
            "mean_delay_ticks": mean_delay, "system_delay_ticks": int(round(mean_delay)),
            "step": step, "control_rate_hz": robot.control_rate_hz,
            "servo_model": {"sines": servo_model, "mean_delay_ticks": float(np.mean(
                [np.mean(x["delay_ticks"]) for x in servo_model]))},
            "command_delay_steps": robot.command_delay_steps}


def _median(xs: list[int | None]) -> float:
    return float(np.median([x for x in xs if x is not None]))


def render(result: dict[str, Any]) -> str:
    step = result["step"]
    lines = ["# The system delay, measured", "",
             "MORF hangs in the air; every joint follows a sine command (0.15 rad) or a "
             "0.1 rad step through the 60 Hz loop (command latency "
             f"{result['command_delay_steps']} tick).", "",
             "| frequency (Hz) | delay (ticks), mean over joints | min | max |",
             "|---|---|---|---|"]
    for s in result["sines"]:
        d = s["delay_ticks"]
        lines.append(f"| {s['frequency_hz']:g} | {np.mean(d):.2f} | {np.min(d):.2f} | "
                     f"{np.max(d):.2f} |")
    sm = result["servo_model"]
    lines += ["", "The servo model behind the emulated bus (`servo` mode, `run --backend "
              "servo-model`; no gravity, no MuJoCo), same sines: " + ", ".join(
                  f"{s['frequency_hz']:g} Hz {np.mean(s['delay_ticks']):.2f}"
                  for s in sm["sines"]) + f" ticks, mean {sm['mean_delay_ticks']:.2f}."]
    lines += ["", f"Mean over the band: {result['mean_delay_ticks']:.2f} ticks: the DIL's "
              f"system delay is **{result['system_delay_ticks']} ticks**.", "",
              f"Step response (median over joints): dead time "
              f"{_median(step['dead_time_ticks']):g} ticks, 50% at {_median(step['t50_ticks']):g}, "
              f"90% at {_median(step['t90_ticks']):g} ticks.", ""]
    return "\n".join(lines)


def figure(path: Path, result: dict[str, Any]) -> None:
    """The step response of every joint and the sine delays against frequency."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    pos = np.asarray(result["step"]["positions_rad"]) / result["step"]["step_rad"]
    ticks = np.arange(1, len(pos) + 1)
    a.plot(ticks, pos, color="tab:blue", alpha=0.4, lw=1)
    a.axhline(0.5, color="k", ls=":", lw=0.8)
    a.axvline(result["system_delay_ticks"], color="tab:red", ls="--",
              label=f"system delay {result['system_delay_ticks']} ticks")
    a.set(xlim=(0, 20), xlabel="ticks after the step command (60 Hz)",
          ylabel="joint position / step", title="Step response, 18 joints")
    a.legend()
    f = [s["frequency_hz"] for s in result["sines"]]
    d = np.array([s["delay_ticks"] for s in result["sines"]])
    b.plot(f, d, color="tab:blue", alpha=0.3, lw=1)
    b.plot(f, d.mean(axis=1), "o-", color="tab:blue", label="mean over joints")
    b.axhline(result["mean_delay_ticks"], color="tab:red", ls="--", label="band mean")
    b.set(xlabel="command frequency (Hz)", ylabel="delay (ticks)",
          title="Sine response: phase lag as delay")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(out: Path, result: dict[str, Any]) -> None:
    out = Path(out)
    with deferred_interrupts(), atomic_files(out) as tmp:
        save_json_atomic(tmp / "delay.json", result)
        write_text_atomic(tmp / "delay.md", render(result))
        figure(tmp / "servo_response.png", result)
