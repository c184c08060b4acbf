"""No silent numbers on the course (issue 22, item 6): a section the robot never reached
gets null metrics with the reason, not another section's samples; a trial shorter than
the metrics window gets every metric null with the reason, never an empty object."""

from __future__ import annotations

import json

from locoadapt.cli import main
from locoadapt.tasks.course import CourseLayout, Section


def _layout(path, max_time_s: float):
    # a gap (10-20 m) before a section the robot cannot reach in a few seconds
    layout = CourseLayout(waypoints=((0.0, 0.0), (30.0, 0.0)),
                          sections=(Section("near", 0.0, 10.0), Section("far", 20.0, 30.0)),
                          slow_zones=(), max_time_s=max_time_s)
    path.write_text(json.dumps(layout.to_json()))
    return path


def _summary(tmp_path, name: str, max_time_s: float) -> dict:
    layout = _layout(tmp_path / f"{name}.json", max_time_s)
    out = tmp_path / name
    assert main(["course", "--trials", "1", "--threads", "1", "--layout", str(layout),
                 "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())["DIL"]


def test_a_section_never_reached_is_null_with_its_reason(tmp_path, capsys):
    s = _summary(tmp_path, "reach", 3.0)
    assert s["near"]["speed_mps"]["mean"] > 0
    far = s["far"]
    assert set(far) == set(s["near"]) and far["speed_mps"]["values"] == [None]
    assert all(v["values"] == [None] and v["null"]["0"] for v in far.values())
    assert "did not reach this phase" in far["speed_mps"]["null"]["0"]
    assert "did not reach this phase" in far["tracking_error"]["null"]["0"]


def test_a_trial_shorter_than_the_metrics_window_is_null_with_its_reason(tmp_path, capsys):
    s = _summary(tmp_path, "short", 0.5)
    for phase in ("course", "near", "far"):
        assert s[phase], phase                        # every metric listed, none empty
        assert all(v["values"] == [None] and "before the metrics window" in v["null"]["0"]
                   for v in s[phase].values()), phase
    out = capsys.readouterr().out
    assert "nan" not in out.lower()


def test_evaluation_shorter_than_a_success_window_is_null_with_its_reason():
    """The steering task's success measure is the heading error over the last 5 s: a 2 s
    evaluation cannot measure it, so it is null with that reason (not a value from 2 s);
    the full-length measure is a number."""
    import dataclasses

    from locoadapt.experiments.evaluate import rollouts, summarize
    from locoadapt.learn.weights import load_shipped
    from locoadapt.tasks import get_task
    from locoadapt.tasks.steer import STEER

    weights = load_shipped()
    short = dataclasses.replace(get_task("steer"), duration_s=2.0)
    rep = summarize(short, rollouts(short, weights, 2, 0, (STEER,), threads=1))
    stat = rep["heading_error_last5s_rad"]
    assert stat["mean"] is None and stat["values"] == [None, None]
    assert set(stat["null"]) == {"0", "1"}
    assert "shorter than this measure's last 5 s" in stat["null"]["0"]
    assert rep["speed_mps"]["mean"] is not None        # the other metrics still computed
