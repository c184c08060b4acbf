"""The episode runner: the one 60 Hz tick loop of locoadapt.

Learning rollouts, evaluation rollouts, course trials, the viewer and videos and the DIL
calibration all run :func:`run_episode`. Per control tick, for all simulations of a batch:

0. once per episode: the task's episode draws, its physical variation (per-simulation
   friction, servo strength and speed, mass, start pose), the reset;
1. ``task.before_tick`` with the true observation (the course sets the slow zones' motor
   performance by progress here);
2. the controller's view: ``task.noise.corrupt(obs)``, a noisy copy (the true observation
   is what is recorded and scored);
3. desired heading (``task.desired_heading``, from the true pose) -> the modules' sensory
   pathways (from the noisy copy) -> controller step -> joint commands;
4. one simulation step (the physics substeps);
5. recording of the true observation (which carries the command the servos actually held,
   :attr:`~locoadapt.sim.sensors.Observation.applied_command`), the controller's state
   and the task's extras;
6. ``task.finished``: finished simulations keep running with the batch but their samples
   after the finish do not belong to their episode (:attr:`EpisodeResult.end_tick`); the
   loop stops early once every simulation has finished or gone unstable (tasks without a
   finish line, whose ``finished`` returns None, run their full duration).

Callbacks (video frames, progress bars, the interactive viewer) are called after the reset
and after every tick with ``(sim, obs)``; one that returns True stops the episode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol

import numpy as np

from locoadapt import metrics
from locoadapt.control.controller import ControllerConfig, LocomotionController
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.randomize import VariationDraw
from locoadapt.sim.sensors import Observation
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import ModuleSwitch, PathwaySet, SubBehaviour, registered_modules

OBSERVATION_FIELDS = tuple(f.name for f in fields(Observation))

Channel = Callable[[Mapping[str, np.ndarray]], np.ndarray]


class Plant(Protocol):
    """What the runner steps: :class:`~locoadapt.sim.simulation.BatchSimulation`, or one
    robot through :class:`~locoadapt.hardware.loop.HardwarePlant` (a bus or servo model).
    ``unstable`` flags the simulations that diverged, ``unstable_reason`` and
    ``unstable_at_s`` say why and when (None / NaN where not)."""

    n_sims: int
    unstable: np.ndarray
    unstable_reason: list[str | None]
    unstable_at_s: np.ndarray

    @property
    def time_s(self) -> float: ...

    def set_variation(self, draw: Any) -> None: ...

    def set_motor_performance(self, performance: np.ndarray | float) -> None:
        """Scale the servos' speed (1 nominal, 0.7 = 30% slower; the course's slow zone).
        A plant whose motors cannot be changed ignores it."""
        ...

    def reset(self, rng: np.random.Generator | None = None, joint_noise_rad: float = 0.0,
              joint_pos: np.ndarray | None = None, start_offset: Any = None) -> Observation: ...

    def step(self, commands: np.ndarray) -> Observation: ...


Callback = Callable[[Plant, Observation], "bool | None"]


class Controller(Protocol):
    """What the runner drives: joint commands from module signals and joint positions."""

    def step(self, signals: np.ndarray | None, joint_pos: np.ndarray) -> np.ndarray: ...

    @property
    def frequency_hz(self) -> np.ndarray: ...

    @property
    def filtered_error(self) -> np.ndarray: ...


def make_controller(robot: RobotSpec, n_sims: int, base: np.ndarray,
                    modules: Sequence[np.ndarray], config: ControllerConfig
                    ) -> LocomotionController:
    """The locomotion controller wired to ``robot``: its standing pose, tripod phases and
    servo position limits. ``base`` and each of ``modules`` are (H, J) or (n, H, J)."""
    if config.control_rate_hz != robot.control_rate_hz:
        raise ValueError(f"controller rate {config.control_rate_hz} Hz differs from the "
                         f"robot's {robot.control_rate_hz} Hz")
    return LocomotionController(n_sims, base, modules, robot.standing_pose_rad, robot.leg_phase,
                                config, joint_limits=(robot.joint_lower_rad,
                                                      robot.joint_upper_rad))


class Recorder:
    """Stores chosen per-tick quantities for ``n_ticks`` ticks in ``(n, n_ticks, ...)`` arrays.

    ``channels``: None records every quantity of the tick sample (every observation field,
    the controller's commands, frequency and filtered error, the desired heading, the
    module signals and the task's extras); a sequence of names records those; a mapping
    name -> function of the sample records derived quantities. ``derived`` (name ->
    function of the sample) are recorded in any case (the episode runner passes the
    :func:`~locoadapt.metrics.tick_channels`). Arrays are allocated on the first tick.
    """

    def __init__(self, n_ticks: int,
                 channels: Sequence[str] | Mapping[str, Channel | None] | None = None,
                 derived: Mapping[str, Channel] | None = None):
        self.n_ticks = int(n_ticks)
        if channels is not None and not isinstance(channels, Mapping):
            channels = dict.fromkeys(channels)
        self.channels = channels
        self.derived = dict(derived or {})
        self.data: dict[str, np.ndarray] = {}
        self.n_recorded = 0

    def record(self, sample: Mapping[str, Any]) -> None:
        """Append one tick."""
        k = self.n_recorded
        if k >= self.n_ticks:
            raise IndexError("recorder is full")
        if self.channels is None:
            items = list(sample.items())
        else:
            items = [(name, sample[name] if fn is None else fn(sample))
                     for name, fn in self.channels.items()]
        items += [(name, fn(sample)) for name, fn in self.derived.items()]
        for name, value in items:
            value = np.asarray(value)
            buf = self.data.get(name)
            if buf is None:
                buf = np.zeros((value.shape[0], self.n_ticks) + value.shape[1:], value.dtype)
                self.data[name] = buf
            buf[:, k] = value
        self.n_recorded = k + 1

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name][:, : self.n_recorded]

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def window(self, start_tick: int, stop_tick: int | None = None,
               sims: slice | np.ndarray | int | None = None) -> dict[str, np.ndarray]:
        """Recorded arrays over samples ``[start_tick, stop_tick)`` (the metrics window),
        optionally of some simulations only (an int keeps a leading axis of one)."""
        stop = self.n_recorded if stop_tick is None else min(stop_tick, self.n_recorded)
        start = min(start_tick, stop)
        rows = slice(None) if sims is None else (slice(sims, sims + 1)
                                                 if isinstance(sims, int | np.integer) else sims)
        return {name: buf[rows, start:stop] for name, buf in self.data.items()}


@dataclass
class EpisodeResult:
    """What :func:`run_episode` returns.

    Attributes:
        recording: the recorded samples (sample ``k`` is the state after tick ``k + 1``).
        episode: the task's episode state (targets, waypoint follower, ...).
        finished_at_s: (n,) time at which each simulation finished (NaN if it did not).
        end_tick: (n,) number of recorded samples that belong to each simulation's
            episode: up to and including its finishing sample, else all.
        unstable: (n,) simulations that went numerically unstable.
        variation: the per-simulation physical variation drawn (None: none).
        unstable_reason: (n,) why each unstable simulation was flagged (None: stable).
        unstable_at_s: (n,) when (simulated s; NaN: stable).
    """

    recording: Recorder
    episode: Episode
    finished_at_s: np.ndarray
    end_tick: np.ndarray
    unstable: np.ndarray
    variation: VariationDraw | None = None
    unstable_reason: tuple[str | None, ...] = ()
    unstable_at_s: np.ndarray | None = None

    @property
    def n_ticks(self) -> int:
        return self.recording.n_recorded

    def instability(self, i: int) -> str | None:
        """Why and when simulation ``i`` went unstable ("non-finite joint command at
        t = 3.52 s"), None if it did not."""
        if not self.unstable[i]:
            return None
        why = self.unstable_reason[i] if i < len(self.unstable_reason) else None
        at = None if self.unstable_at_s is None else self.unstable_at_s[i]
        when = "" if at is None or not np.isfinite(at) else f" at t = {at:.2f} s"
        return f"{why or 'numerically unstable'}{when}"


def run_episode(
    task: Task,
    sim: Plant,
    controller: Controller,
    rng: np.random.Generator,
    *,
    modules: Sequence[SubBehaviour] | None = None,
    n_ticks: int | None = None,
    init_noise_rad: float | None = None,
    channels: Sequence[str] | Mapping[str, Channel | None] | None = None,
    callbacks: Sequence[Callback] = (),
    common_draws: bool = False,
    module_switches: Sequence[ModuleSwitch] = (),
) -> EpisodeResult:
    """Run one episode of ``task`` in every simulation of ``sim`` (see the module docstring).

    Args:
        task: what to do (scene hooks, desired heading, noise, finish line).
        sim: the plant: the batch simulation of ``task``'s scene, or one robot.
        controller: drives every simulation (e.g. :func:`make_controller`).
        rng: the episode's seed source: the task's episode draws, the physical variation
            (if the task has one), the initial joint perturbation and the sensor noise,
            in that order.
        modules: the controller's modules in weight order (default: every registered one);
            the task's ``uses_modules`` among them get signals.
        n_ticks: episode length (default: the task's duration).
        init_noise_rad: std of the initial joint perturbation (default: the task's).
        channels: what to record (see :class:`Recorder`; default: everything); the
            :func:`~locoadapt.metrics.tick_channels` (power, electrical power, raw and
            delayed tracking error) are recorded in any case.
        callbacks: called with ``(sim, obs)`` after the reset and after every tick; one
            that returns True stops the episode.
        common_draws: every simulation gets the same episode draw (e.g. one steering
            target for all rollouts of a PI^BB iteration, see :meth:`Task.start`).
        module_switches: modules switched on or off while the robot runs, each before the
            first tick at or after its time
            (:meth:`~locoadapt.tasks.modules.PathwaySet.switch`); a module switched on must
            be one of ``modules``.
    """
    n = sim.n_sims
    n_ticks = task.n_ticks if n_ticks is None else int(n_ticks)
    modules = registered_modules() if modules is None else tuple(modules)
    pathways = PathwaySet(n, task.robot, modules, task.uses_modules)
    pending = sorted(module_switches, key=lambda s: s.time_s)
    episode = task.start(n, rng, common=common_draws)
    draw = None if task.variation.is_none else task.variation.draw(n, task.robot.n_joints, rng)
    sim.set_variation(draw)
    obs = sim.reset(rng, task.init_noise_rad if init_noise_rad is None else init_noise_rad,
                    start_offset=None if draw is None else draw.start_offset)
    robot = task.robot
    rec = Recorder(n_ticks, channels,
                   derived=metrics.tick_channels(robot.dil.delay_steps, robot.motor_model))
    finished_at = np.full(n, np.nan)
    end_tick = np.full(n, n_ticks)
    stop = any([bool(cb(sim, obs)) for cb in callbacks])
    for k in range(n_ticks):
        if stop:
            break
        task.before_tick(episode, sim, obs)
        while pending and pending[0].time_s <= sim.time_s + 1e-9:
            switch = pending.pop(0)
            pathways.switch(switch.module, switch.on)
        seen = task.noise.corrupt(obs, rng)
        desired = task.desired_heading(episode, sim.time_s, obs)
        signals = pathways(seen, desired)
        commands = controller.step(signals, seen.joint_pos)
        obs = sim.step(commands)
        sample = {name: getattr(obs, name) for name in OBSERVATION_FIELDS
                  if getattr(obs, name) is not None}     # a plant without motor readouts
        sample.update(desired_heading=desired, commands=commands, signals=signals,
                      frequency_hz=controller.frequency_hz,
                      filtered_error=controller.filtered_error,
                      **task.record_extras(episode, sim, obs))
        rec.record(sample)
        done = task.finished(episode, obs)
        if done is not None:
            newly = done & np.isnan(finished_at)
            finished_at[newly] = sim.time_s
            end_tick[newly] = k + 1
            stop = bool(np.all(~np.isnan(finished_at) | sim.unstable))
        stop = any([bool(cb(sim, obs)) for cb in callbacks]) or stop
    end_tick = np.minimum(end_tick, rec.n_recorded)
    return EpisodeResult(rec, episode, finished_at, end_tick, sim.unstable.copy(), draw,
                         tuple(sim.unstable_reason), np.array(sim.unstable_at_s))
