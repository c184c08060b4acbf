"""The CoT-against-frequency study on a short run: both CoTs and the one without standby
at each frequency (standby / (m g v) apart), the minimum found, the files written."""

import json

import pytest

from locoadapt.experiments import cot_frequency as cf
from locoadapt.learn.weights import load_shipped
from locoadapt.metrics import GRAVITY_MPS2
from locoadapt.tasks.course import CourseLayout, Section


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


def test_course_cot_points_and_the_two_panel_figure(tmp_path):
    """The course variant on a 2 m straight of 6 s: each fixed controller walks at its
    frequency, the mechanical CoT rises with it, the DIL's point sits at its own (still
    near its 0.30 Hz start) frequency; the report and figure get the course part."""
    weights = load_shipped()
    layout = CourseLayout(waypoints=((0.0, 0.0), (2.0, 0.0)),
                          sections=(Section("straight", 0.0, 2.0),), slow_zones=(),
                          max_time_s=6.0)
    cfg = cf.CotFrequencyConfig(frequencies_hz=(0.6,), rollouts=2, seconds=3.0,
                                dil_trials=0, threads=1, course_trials=2,
                                course_frequencies_hz=(0.5, 1.5))
    course = cf.course_points(weights, cfg, layout, progress=False)
    slow, fast = course["fixed"]
    assert (slow["frequency_hz"], fast["frequency_hz"]) == (0.5, 1.5)
    assert slow["mean_frequency_hz"]["mean"] == pytest.approx(0.5)
    assert fast["mean_frequency_hz"]["mean"] == pytest.approx(1.5)
    assert slow["cost_of_transport"]["mean"] < fast["cost_of_transport"]["mean"]
    dil = course["dil"]
    assert dil["frequency_hz"] is None and 0.3 <= dil["mean_frequency_hz"]["mean"] < 0.5
    res = cf.run(cf.CotFrequencyConfig(frequencies_hz=(0.6,), rollouts=2, seconds=3.0,
                                       dil_trials=0, threads=1), weights, progress=False)
    res["course"] = course
    cf.write(tmp_path, res)
    md = (tmp_path / "cot_frequency.md").read_text()
    assert "## The whole course" in md and "| DIL |" in md and "| 1.5 Hz |" in md
    assert (tmp_path / "cot_frequency.png").stat().st_size > 0
