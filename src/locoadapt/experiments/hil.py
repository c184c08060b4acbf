"""Hardware in the loop against the plain simulation: the DIL controller walking MORF
through the real ``dynamixel_sdk`` and the MuJoCo-backed bus emulator, and the same
controller in the plain simulation (``benchmarks/bench_hil.py``). It runs both through
``locoadapt run`` (:func:`locoadapt.experiments.run_robot.run_robot`), which is why it
lives here and not in :mod:`locoadapt.hardware` (nothing there imports an experiment)."""

from __future__ import annotations


def hil_vs_sim(seconds: float = 30.0, latency_timer_ms: float = 2.0) -> dict:
    """Hardware in the loop against the plain simulation: the DIL controller with the
    shipped weights walks ``seconds`` through the real SDK and the ``mujoco``-mode emulator
    (the MuJoCo MORF stepped in real time behind the bus), then the same controller in the
    plain simulation (``locoadapt run --backend sim``); returns both walking speeds (from
    the release at 1 s of walking to the end), their ratio, the DIL's final frequencies
    and the bus run's pacing. Takes ``seconds`` of wall time plus the 2 s ramp."""
    from locoadapt.experiments.run_robot import RunConfig, run_robot
    from locoadapt.hardware.emulator import BusEmulator, EmulatorConfig
    from locoadapt.learn.weights import load_shipped

    weights = load_shipped()
    with BusEmulator(EmulatorConfig(mode="mujoco")) as emu:
        # no sit-down: walking ends where torque goes off
        bus = run_robot(RunConfig(backend="dynamixel", port=emu.port, seconds=seconds,
                                  latency_timer_ms=latency_timer_ms, sit=False), weights)
        log = emu.body_log()
        t_off = min(e[0] for e in emu.torque_log() if not e[2])
    t, x = log[:, 0], log[:, 1]
    # the last ``seconds`` before torque off, minus the 1 s hold
    walking = (t >= t_off - seconds + 1.0) & (t <= t_off)
    v_bus = float((x[walking][-1] - x[walking][0]) / (t[walking][-1] - t[walking][0]))
    sim = run_robot(RunConfig(backend="sim", seconds=seconds), weights)
    return {"seconds": seconds, "speed_bus_mps": v_bus, "speed_sim_mps": sim["speed_mps"],
            "speed_ratio": v_bus / sim["speed_mps"],
            "frequency_end_bus_hz": bus["frequency_end_hz"],
            "frequency_end_sim_hz": sim["frequency_end_hz"],
            "lateness_p99_ms": bus["pacing"]["lateness_p99_ms"],
            "misses": bus["pacing"]["misses"]}
