"""The system delay is measured from the servos' response, not fitted (issue 16, item 4):
re-measuring it gives the robot's constant, and the responses behave like a servo."""

import numpy as np

from locoadapt.experiments.delay import DelayConfig, measure
from locoadapt.robots.morf import MORF
from locoadapt.robots.morf import constants as c


def test_measured_delay_is_the_dils_delay():
    r = measure(MORF, DelayConfig(frequencies_hz=(0.3, 1.0, 1.6), periods=2))
    assert r["system_delay_ticks"] == c.system_delay_ticks == MORF.dil.delay_steps
    # at least the command latency, and the servo lag on top (a real delay, not 0 or 1)
    assert MORF.command_delay_steps + 1 < r["mean_delay_ticks"] < 6
    for s in r["sines"]:   # the hanging legs track the sine (a slight resonance: 1.14 at 1.6 Hz)
        gain = np.asarray(s["gain"])
        assert np.all((gain > 0.9) & (gain < 1.25))
    # the servo model behind the emulated bus lags alike (3.2-3.9 ticks measured)
    assert abs(r["servo_model"]["mean_delay_ticks"] - r["mean_delay_ticks"]) < 0.5
    step = r["step"]
    pos = np.asarray(step["positions_rad"])
    assert np.all(np.asarray(step["dead_time_ticks"]) >= MORF.command_delay_steps + 1)
    assert np.all(np.abs(pos[-1] - step["step_rad"]) < 0.01)   # it gets there
