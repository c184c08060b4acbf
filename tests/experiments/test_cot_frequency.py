"""The CoT-against-frequency study on a short run: both CoTs and the one without standby
at each frequency (standby / (m g v) apart), the minimum found, the files written."""

import json

import pytest

from locoadapt.experiments import cot_frequency as cf
from locoadapt.learn.weights import load_shipped
from locoadapt.metrics import GRAVITY_MPS2


def test_short_cot_frequency_study(tmp_path):
    weights = load_shipped()
    cfg = cf.CotFrequencyConfig(frequencies_hz=(0.3, 1.1), rollouts=2, seconds=3.0,
                                dil_trials=0, threads=1)
    res = cf.run(cfg, weights, progress=False)
    robot = weights.robot
    for p in res["points"]:
        gap = (p["cost_of_transport_electrical"]["mean"]
               - p["cost_of_transport_electrical_no_standby"]["mean"])
        v = p["speed_mps"]["values"]
        expected = sum(res["standby_w"] / (robot.mass_kg * GRAVITY_MPS2 * x) for x in v) / len(v)
        assert gap == pytest.approx(expected, rel=1e-9)
    slow, fast = res["points"]
    assert slow["cost_of_transport"]["mean"] < fast["cost_of_transport"]["mean"]
    assert res["minimum_hz"]["cost_of_transport"] == 0.3
    cf.write(tmp_path, res)
    assert json.loads((tmp_path / "cot_frequency.json").read_text())["dil"] is None
    assert (tmp_path / "cot_frequency.png").stat().st_size > 0
    assert "| 1.1 |" in (tmp_path / "cot_frequency.md").read_text()
