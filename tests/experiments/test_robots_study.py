"""``study robots``: the figures over the last window, and the frequency drift against the
window before it (a fixed-frequency controller has none)."""

from __future__ import annotations

import numpy as np
import pytest

from locoadapt.errors import UserError
from locoadapt.experiments import robots_study as rs


def test_the_study_on_both_robots_and_its_table(tmp_path):
    cfg = rs.RobotsStudyConfig(trials=1, seconds=26.0, settled_window_s=10.0)
    assert rs.compared_robots(cfg) == ("morf", "quadruped")
    result = rs.run(cfg, progress=False)
    for name in ("morf", "quadruped"):
        rows = result["robots"][name]["controllers"]
        fixed, dil = rows["0.30 Hz"], rows["DIL"]
        assert fixed["frequency_hz"]["mean"] == pytest.approx(0.30)
        assert fixed["frequency_drift_hz"]["mean"] == pytest.approx(0.0, abs=1e-9)
        assert dil["frequency_hz"]["mean"] > 0.5 and dil["frequency_drift_hz"]["mean"] > 0
        assert dil["speed_mps"]["mean"] > fixed["speed_mps"]["mean"] > 0
        assert all(np.isfinite(v["mean"]) for k, v in dil.items() if isinstance(v, dict))
    rs.write(tmp_path, result)
    table = (tmp_path / "robots.md").read_text()
    assert "| quadruped | DIL |" in table and "drift (Hz)" in table


def test_bad_settings_are_one_line():
    with pytest.raises(UserError, match="--seconds: expected more than two settled windows"):
        rs.RobotsStudyConfig(seconds=60.0)
    with pytest.raises(UserError, match="unknown robot 'hexbot'"):
        rs.RobotsStudyConfig(robots=("hexbot",))
