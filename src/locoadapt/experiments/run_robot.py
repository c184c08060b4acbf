"""``locoadapt run``: the combined controller (base + modules + DIL) on one robot, through
the episode runner, on one of three plants:

- ``sim``: the MuJoCo simulation of the walk scene (as fast as possible, or paced in real
  time with ``realtime``);
- ``servo-model``: the project's servo model without a body (:class:`~locoadapt.hardware.
  servo_model.ServoModelPlant`), paced in real time;
- ``dynamixel``: the real MORF bus (or the bus emulator) through the official SDK
  (:class:`~locoadapt.hardware.dynamixel.DynamixelPlant`), paced in real time.

On a hardware plant (:class:`~locoadapt.hardware.loop.HardwarePlant`) the robot first
ramps from its present pose to the gait's first command (at least ``ramp_s``), walks for
``seconds``, then sits down in the rest pose and turns torque off (``sit=False``: torque
off where the legs are, for the legs-in-the-air bench test). On every back end no joint
command moves faster than :data:`~locoadapt.hardware.safety.MAX_JOINT_SPEED_RADPS`. Per
tick (ramp, walk and sit) the log holds the phase, the commanded, measured and torque (from
the motor current on the bus) of every joint, the CPG frequency, the DIL's filtered error,
the plant's safe state and retries, the loop timing, and the body's pose (``body_x body_y
body_z`` m, ``roll pitch yaw`` rad: :data:`POSE_COLUMNS`): on ``sim`` the simulated body;
on a hardware plant the latest pose of ``body_pose_file`` (a
:mod:`~locoadapt.hardware.pose_file`, which the bus emulator's ``mujoco`` mode writes),
else NaN, since a servo bus does not measure it. The episode stops early, with
the plant's one-line message, when the plant leaves normal operation; a hardware fault
ends the run with :class:`~locoadapt.hardware.safety.HardwareFault` after the log is
written. The summary reports the timing health: ticks late by more than half a tick,
skipped ticks, the lateness p99 and max (a warning when more than 1 % are late).
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.assembly import assemble
from locoadapt.errors import UserError
from locoadapt.experiments.course import ControllerSpec
from locoadapt.hardware.safety import (
    MAX_JOINT_SPEED_RADPS,
    REST_POSE_RAD,
    WATCHDOG_S,
    RateLimiter,
)
from locoadapt.io import atomic_writer
from locoadapt.learn.weights import WeightSet
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import get_task


@dataclass(frozen=True)
class RunBackend:
    """A ``locoadapt run`` back end: ``device(cfg, robot)`` makes the device a hardware back
    end drives behind the hardware loop (a ramp, a sit-down at the end, torque off); None
    for the simulation. ``needs_port``: it talks to a serial bus."""

    name: str
    device: Callable[[Any, Any], Any] | None = None
    needs_port: bool = False

    @property
    def hardware(self) -> bool:
        return self.device is not None
START_POSES: dict[str, np.ndarray | None] = {
    "stand": None,          # filled below from the robot (the standing pose)
    "rest": REST_POSE_RAD,
    "any": None,
}
"""``--start-pose``: the pose the connect check expects the robot in (``any``: only the
joint-limit check)."""
MIN_SIM_SECONDS = 1.5
"""Shortest ``sim`` run (s): the robot is held until 1 s, and the walking speed needs at
least half a second after that."""
LATE_FRACTION_WARNING = 0.01
"""Warn when more than this fraction of ticks is late by more than half a tick."""
POSE_COLUMNS = ("body_x", "body_y", "body_z", "roll", "pitch", "yaw")
"""The run log's body pose columns (m, m, m, rad, rad, rad; NaN where unknown), as
:data:`locoadapt.replay.recording.BODY_POSE_COLUMNS` reads them."""
UNKNOWN_POSE = (float("nan"),) * len(POSE_COLUMNS)


@dataclass(frozen=True)
class RunConfig:
    """A ``locoadapt run``.

    Attributes:
        backend: one of :data:`BACKENDS`.
        controller: the frequency control (DIL or fixed).
        seconds: walking time after the ramp (s).
        port, baud, calibration: the bus (``dynamixel``).
        latency_timer_ms: the USB adapter's latency timer, for the SDK's timeouts (None:
            read from sysfs where the port has one, else 16 ms, the FTDI default).
        realtime: pace the ``sim`` backend in real time (hardware plants always are).
        time_scale: robot seconds per wall second of the pacing (1; larger only against
            an emulator running as many times faster).
        ramp_s: least duration of the start ramp to the gait's first command (s).
        sit: sit down in the rest pose before torque off (hardware plants).
        start_pose: one of :data:`START_POSES` (``dynamixel``).
        fix: write the right values where a preflight check fails (``dynamixel``).
        watchdog_s: the servos' Bus Watchdog (s of robot time; ``dynamixel``).
        max_failed_ticks: consecutive ticks whose read failed before the run holds
            (``dynamixel``; None: :class:`~locoadapt.hardware.dynamixel.DynamixelConfig`'s
            default).
        guardian: start the guardian process, which turns torque off if this one dies
            (``dynamixel``; :mod:`~locoadapt.hardware.guardian`).
        log: per-tick CSV log (None: no log).
        body_pose_file: a pose file whose latest body pose every log row gets (hardware
            plants; None: the pose columns are NaN).
    """

    backend: str = "sim"
    controller: ControllerSpec = ControllerSpec(adaptive=True, frequency_hz=0.30)
    seconds: float = 10.0
    port: str | None = None
    baud: int = 1_000_000
    calibration: Path | None = None
    latency_timer_ms: float | None = None
    realtime: bool = False
    time_scale: float = 1.0
    ramp_s: float = 2.0
    sit: bool = True
    start_pose: str = "stand"
    fix: bool = False
    watchdog_s: float = WATCHDOG_S
    max_failed_ticks: int | None = None
    guardian: bool = True
    log: Path | None = None
    body_pose_file: Path | None = None

    def __post_init__(self) -> None:
        if self.backend not in RUN_BACKENDS:
            raise UserError(f"--backend: expected one of {', '.join(BACKENDS)}, "
                            f"got {self.backend!r}")
        if self.run_backend.needs_port and not self.port:
            raise UserError(f"--port: the {self.backend} backend needs the serial port of "
                            "the bus")
        if self.start_pose not in START_POSES:
            raise UserError(f"--start-pose: expected one of {', '.join(START_POSES)}, "
                            f"got {self.start_pose!r}")
        hardware = self.run_backend.hardware
        if not hardware and not self.seconds >= MIN_SIM_SECONDS:
            raise UserError(f"--seconds {self.seconds:g}: the sim backend needs at least "
                            f"{MIN_SIM_SECONDS:g} s (the robot is held until 1 s, and the "
                            f"speed is measured after that)")
        if not hardware and self.body_pose_file is not None:
            raise UserError("--body-pose-file: only with a hardware backend (the sim "
                            "backend logs its simulated body)")
        if hardware and not self.seconds >= 1.0 / 60.0:
            raise UserError(f"--seconds {self.seconds:g}: expected at least one tick "
                            f"(1/60 s)")

    @property
    def run_backend(self) -> RunBackend:
        return RUN_BACKENDS[self.backend]


def _servo_model_device(cfg: RunConfig, robot):
    from locoadapt.hardware.servo_model import ServoModelConfig, ServoModelPlant

    return ServoModelPlant(ServoModelConfig(control_rate_hz=robot.control_rate_hz))


def _dynamixel_device(cfg: RunConfig, robot):
    from locoadapt.hardware.calibration import Calibration
    from locoadapt.hardware.dynamixel import DynamixelConfig, DynamixelPlant, check_baud

    wall_rate = robot.control_rate_hz * cfg.time_scale
    calibration = None if cfg.calibration is None else Calibration.load(cfg.calibration)
    expected = (robot.standing_pose_rad if cfg.start_pose == "stand"
                else START_POSES[cfg.start_pose])
    return DynamixelPlant(DynamixelConfig(
        cfg.port, baud=check_baud(cfg.baud), control_rate_hz=wall_rate,
        latency_timer_ms=_latency_timer_ms(cfg),
        expected_pose_rad=None if expected is None else tuple(expected), fix=cfg.fix,
        watchdog_s=cfg.watchdog_s * cfg.time_scale,  # the servos' (emulated) time
        guardian=cfg.guardian,
        **({} if cfg.max_failed_ticks is None
           else {"max_failed_ticks": cfg.max_failed_ticks})),
        calibration=calibration)


RUN_BACKENDS: dict[str, RunBackend] = {b.name: b for b in (
    RunBackend("sim"),
    RunBackend("servo-model", device=_servo_model_device),
    RunBackend("dynamixel", device=_dynamixel_device, needs_port=True),
)}
"""``run --backend NAME``: the back ends by name."""
BACKENDS = tuple(RUN_BACKENDS)


def _plant(cfg: RunConfig, robot, on_tick):
    """The hardware plant of ``cfg`` (its back end's device) wrapped for the runner."""
    from locoadapt.hardware.loop import HardwarePlant
    from locoadapt.hardware.pacing import Pacer

    device = cfg.run_backend.device
    assert device is not None, f"{cfg.backend} is not a hardware back end"
    wall_rate = robot.control_rate_hz * cfg.time_scale
    return HardwarePlant(device(cfg, robot), robot, Pacer(wall_rate), ramp_s=cfg.ramp_s,
                         sit=cfg.sit, on_tick=on_tick)


def _latency_timer_ms(cfg: RunConfig) -> float:
    """The adapter's latency timer: sysfs where the port has one (a warning with the fix
    when it is not 1 ms), else the option, else 16 ms."""
    from locoadapt.hardware.dynamixel import adapter_latency_timer_ms, latency_timer_fix

    found = adapter_latency_timer_ms(cfg.port)
    if found is None:
        return 16.0 if cfg.latency_timer_ms is None else cfg.latency_timer_ms
    if found != 1:
        print(f"locoadapt: warning: the USB adapter of {cfg.port} holds replies up to "
              f"{found:g} ms (latency timer); set it to 1 ms: {latency_timer_fix(cfg.port)}",
              file=sys.stderr)
    return found


class _RateLimitedSim:
    """The simulation with the hardware plants' command rate limit: the
    :class:`~locoadapt.episode.Plant` protocol, each member the simulation's but ``step``
    (limited) and ``reset`` (the limiter restarts)."""

    def __init__(self, sim: BatchSimulation, control_rate_hz: float) -> None:
        self._sim = sim
        self.limiter = RateLimiter(control_rate_hz, MAX_JOINT_SPEED_RADPS)
        self.n_sims = sim.n_sims
        self.robot = sim.robot

    @property
    def unstable(self) -> np.ndarray:
        return self._sim.unstable

    @property
    def unstable_reason(self) -> list[str | None]:
        return self._sim.unstable_reason

    @property
    def unstable_at_s(self) -> np.ndarray:
        return self._sim.unstable_at_s

    @property
    def time_s(self) -> float:
        return self._sim.time_s

    @property
    def tick(self) -> int:
        return self._sim.tick

    def set_variation(self, draw: Any) -> None:
        self._sim.set_variation(draw)

    def set_motor_performance(self, performance: np.ndarray | float) -> None:
        self._sim.set_motor_performance(performance)

    def reset(self, *args, **kwargs):
        obs = self._sim.reset(*args, **kwargs)
        self.limiter.reset(obs.joint_pos[0])
        return obs

    def step(self, commands: np.ndarray):
        return self._sim.step(self.limiter.limit(np.asarray(commands, dtype=float)))


def run_robot(cfg: RunConfig, weights: WeightSet) -> dict[str, Any]:
    """Walk ``cfg.seconds`` on ``cfg.backend``; write the log; return a summary (ticks,
    frequency at the start and the end, the plant's final state and messages, the timing
    health, and for ``sim`` the walking speed). A hardware fault raises
    :class:`~locoadapt.hardware.safety.HardwareFault` (torque off, the log written)."""
    from locoadapt.hardware.safety import HardwareFault

    robot = weights.robot
    task = replace(get_task("walk", robot), duration_s=cfg.seconds)
    rows: list[list[Any]] = []
    pose_file = None
    if cfg.body_pose_file is not None:
        from locoadapt.hardware.pose_file import PoseFileReader

        pose_file = PoseFileReader(cfg.body_pose_file)

    def row(phase: str, tick: int, time_s: float, lateness: float, status, cycle_s: float,
            obs, pose) -> None:
        rows.append([tick, f"{time_s:.4f}", phase, f"{lateness * 1e3:.3f}", cycle_s * 1e3,
                     "ok" if status is None else status.safe_state,
                     0 if status is None else status.retries, float(ctrl.frequency_hz[0]),
                     float(ctrl.filtered_error[0]), *pose, *obs.applied_command[0],
                     *obs.joint_pos[0], *obs.joint_torque[0]])

    def hardware_pose() -> tuple[float, ...]:
        got = None if pose_file is None else pose_file.read()
        return UNKNOWN_POSE if got is None else (*got[1], *got[2])

    hardware = cfg.run_backend.hardware
    if not hardware:
        plant = _RateLimitedSim(BatchSimulation(task.build_model(), 1, robot,
                                                SimulationConfig(n_threads=1)),
                                robot.control_rate_hz)
        pacer = None
        if cfg.realtime:
            from locoadapt.hardware.pacing import Pacer

            pacer = Pacer(robot.control_rate_hz * cfg.time_scale)
            pacer.start()
        callbacks: tuple = ()

        def tick(sim, obs) -> bool:
            lateness = pacer.wait() if pacer is not None and sim.tick else 0.0
            row("walk", sim.tick, sim.time_s, lateness, None, 0.0, obs,
                (*obs.body_pos[0], obs.roll[0], obs.pitch[0], obs.yaw[0]))
            return False

        callbacks = (tick,)
    else:
        count = {"n": 0}

        def on_tick(hp, phase, commands, obs) -> None:
            count["n"] += 1
            row(phase, count["n"], count["n"] / robot.control_rate_hz, hp.lateness_s,
                hp.status, hp.timing.cycle_s, obs, hardware_pose())

        plant = _plant(cfg, robot, on_tick)
        pacer = plant.pacer

        def tick(sim, obs) -> bool:
            return not sim.safe

        callbacks = (tick,)

    experiment = assemble(task, 1, weights, cfg.controller.config(robot), plant=plant)
    ctrl = experiment.controller
    fault: HardwareFault | None = None
    try:
        try:
            result = experiment.run(np.random.default_rng(0), init_noise_rad=0.0,
                                    channels=("body_pos", "frequency_hz"), callbacks=callbacks)
        except HardwareFault as err:
            fault, result = err, None
        except KeyboardInterrupt:   # Ctrl-C, SIGTERM, SIGHUP: sit down first; another
            if hardware:                # Ctrl-C during the sit turns torque off at once
                plant.finish()
            raise
        if hardware:
            plant.finish()      # sit down (unless --no-sit or a fault), torque off
    finally:
        if hardware:
            plant.close()
        if pose_file is not None:
            pose_file.close()
    if cfg.log is not None:
        _write_log(cfg.log, rows, robot)
    if fault is not None:
        raise fault
    out: dict[str, Any] = {"backend": cfg.backend, "controller": cfg.controller.label,
                           "ticks": result.recording.n_recorded}
    freq = result.recording["frequency_hz"][0]
    if len(freq):
        out["frequency_start_hz"] = float(freq[0])
        out["frequency_end_hz"] = float(freq[-1])
    out["safe_state"] = "ok" if not hardware else plant.status.safe_state
    if not hardware:
        x = result.recording["body_pos"][0, :, 0]
        k0 = int(robot.release_time_s * robot.control_rate_hz)
        out["speed_mps"] = float((x[-1] - x[k0]) / ((len(x) - 1 - k0) / robot.control_rate_hz))
    else:
        out["ramp_ticks"] = plant.ramp_ticks
        out["sit_ticks"] = plant.sit_ticks
        out["sat_down"] = plant.sat_down
        out["rate_limited_commands"] = plant.limiter.total_limited
        out["messages"] = list(plant.plant.messages)
        out["clipped_commands"] = int(plant.status.total_clipped)
        if plant.status.message:
            out["fault"] = plant.status.message.removeprefix("locoadapt: ").split(
                ": holding")[0]
    if pacer is not None:
        out["pacing"] = pacer.stats().as_dict()
        out["timing"] = timing_health(pacer)
    return out


def timing_health(pacer) -> dict[str, Any]:
    """Missed and late ticks of a paced run: ticks late by more than half a tick (count,
    fraction), ticks skipped, lateness p99 and max (ms), and whether that is a warning
    (more than :data:`LATE_FRACTION_WARNING` of the ticks late)."""
    late = pacer.lateness_s()
    n = len(late)
    half = 0.5 * pacer.period_s
    n_late = int(np.count_nonzero(late > half))
    frac = n_late / n if n else 0.0
    return {"ticks": n, "late_ticks": n_late, "late_fraction": round(frac, 4),
            "skipped_ticks": int(pacer.skipped),
            "lateness_p99_ms": round(float(np.percentile(late, 99)) * 1e3, 3) if n else 0.0,
            "lateness_max_ms": round(float(late.max()) * 1e3, 3) if n else 0.0,
            "warning": frac > LATE_FRACTION_WARNING}


def _write_log(path: Path, rows: list[list[Any]], robot) -> None:
    names = robot.joint_names
    header = ["tick", "time_s", "phase", "lateness_ms", "bus_cycle_ms", "safe_state",
              "retries", "frequency_hz", "filtered_error", *POSE_COLUMNS,
              *(f"cmd_{n}" for n in names),
              *(f"pos_{n}" for n in names), *(f"torque_{n}" for n in names)]
    with atomic_writer(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
