"""The combined controller on short courses: the DIL raises the frequency from 0.30 Hz and
lowers it where the motors are 30% slower; the course command writes its outputs."""

import json

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.experiments.course import (
    DIL,
    ControllerSpec,
    CourseConfig,
    run_course,
    trial_metrics,
)
from locoadapt.learn.weights import load_shipped
from locoadapt.robots.morf import MORF, MORF_DIL
from locoadapt.tasks.course import CourseLayout, Section, Zone


def straight(length_m=60.0, slow_from_m=None, performance=0.7, seconds=30.0):
    zones = () if slow_from_m is None else (
        Zone("slow motors", slow_from_m, length_m, performance),)
    return CourseLayout(waypoints=((0.0, 0.0), (length_m, 0.0)),
                        sections=(Section("straight", 0.0, length_m),), slow_zones=zones,
                        max_time_s=seconds)


@pytest.fixture(scope="module")
def weights():
    return load_shipped()


def test_dil_raises_frequency_from_learning_frequency(weights):
    d = run_course(CourseConfig(controller=DIL, trials=1, threads=1), weights,
                   straight(seconds=30.0), progress=False)
    f = d["frequency_hz"][0]
    assert f[0] == pytest.approx(0.30, abs=0.01)
    assert f[-1] > 0.45                               # Hz after 30 s
    assert np.all(np.diff(f[60::60]) > -0.02)         # rising, second by second
    assert d["filtered_error"][0, -60:].mean() < MORF_DIL.beta


SETTLED_HZ = 1.2
"""Where the DIL settles on a straight with the shipped weights (1.22 Hz on the course's,
``reproduce``; the weights learned at 1/960 s)."""


def test_dil_lowers_frequency_in_slow_motor_zone(weights):
    """Started at 1.2 Hz (about where the shipped weights settle on a straight), the DIL
    holds the frequency where the filtered error is beta; with 30% slower motors (from
    0.5 m on) the error rises above beta and eq. 3 lowers the frequency, second by second."""
    cfg = CourseConfig(controller=ControllerSpec(adaptive=True, frequency_hz=SETTLED_HZ),
                       trials=1, threads=1)
    slow = run_course(cfg, weights, straight(slow_from_m=0.5, seconds=30.0), progress=False)
    nominal = run_course(cfg, weights, straight(seconds=30.0), progress=False)
    in_zone = slow["motor_performance"][0] < 1.0
    assert in_zone.any()
    f_slow, f_nom = slow["frequency_hz"][0], nominal["frequency_hz"][0]
    assert f_slow[-1] < f_nom[-1] - 0.1
    assert abs(f_nom[-1] - SETTLED_HZ) < 0.05                           # settled
    err_slow = slow["filtered_error"][0, -300:].mean()
    err_nom = nominal["filtered_error"][0, -300:].mean()
    assert err_nom == pytest.approx(MORF_DIL.beta, rel=0.1)
    assert err_slow > 1.1 * MORF_DIL.beta
    assert np.all(np.diff(f_slow[-900::60]) < 0)          # still falling in the last 15 s


def test_fixed_frequency_stays_fixed(weights):
    d = run_course(CourseConfig(controller=ControllerSpec(adaptive=False, frequency_hz=1.6),
                                trials=2, threads=1), weights, straight(seconds=5.0),
                   progress=False)
    assert np.allclose(d["frequency_hz"], 1.6)
    assert not np.array_equal(d["body_pos"][0], d["body_pos"][1])    # seeded trials differ
    assert d["filtered_error"][:, -60:].mean() > 0                   # the DIL observes


def test_course_command_outputs(tmp_path, capsys):
    layout = tmp_path / "short.json"
    layout.write_text(json.dumps(straight(length_m=3.0, slow_from_m=1.0, seconds=8.0).to_json()))
    out = tmp_path / "course"
    out.mkdir()
    (out / "fig3_1p60hz.png").write_bytes(b"an earlier run's controller")
    (out / "notes.txt").write_text("the user's own file")
    assert main(["course", "--trials", "2", "--layout", str(layout), "--out", str(out),
                 "--threads", "1"]) == 0
    assert not (out / "fig3_1p60hz.png").exists()       # no mix of two runs' figures
    assert (out / "notes.txt").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["DIL"]["course"]) >= {
        "cost_of_transport", "cost_of_transport_electrical", "tracking_error",
        "tracking_error_delayed", "heading_error", "roll", "tilt", "slippage", "stuck_rate",
        "completed", "time_to_finish_s"}
    assert set(summary["DIL"]) >= {"course", "straight", "variation"}
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header == ("controller,trial,time_s,frequency_hz,tracking_error,filtered_error,"
                      "section,x,y,motor_performance")
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) - 1 == 2 * 8 * 60                    # every control tick of 2 trials
    assert (out / "fig3_dil.png").stat().st_size > 10_000
    assert (out / "fig3_dil_by_position.png").stat().st_size > 10_000
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["course", "--layout", str(bad), "--out", str(out)]) == 2
    assert "bad.json" in capsys.readouterr().err


class _Trials(dict):
    """A course run stand-in: recorded arrays by name plus ``end_tick``."""

    def __init__(self, end_tick, **arrays):
        super().__init__(arrays)
        self.end_tick = np.asarray(end_tick)


def test_progress_profile_bins_by_position_until_finish():
    """Synthetic: trial 0 walks 0 -> 2 m with frequency = 1 + progress; trial 1 stops at
    1 m with frequency 5 and finishes at t = 1 s (later samples ignored)."""
    from locoadapt.experiments.plots_course import progress_profile

    t = np.linspace(0.0, 2.0, 201)
    prog = np.stack([t, np.minimum(t, 1.0)])
    freq = np.stack([1.0 + t, np.where(t <= 1.0, 5.0, 99.0)])
    d = _Trials([201, 101], time_s=np.stack([t, t]), progress_m=prog, frequency_hz=freq)
    prof = progress_profile(d, "frequency_hz", np.array([0.0, 1.0, 2.0]))
    assert prof[0] == pytest.approx([1.495, 2.495], abs=0.01)
    assert prof[1, 0] == pytest.approx(5.0)
    assert np.isnan(prof[1, 1]) or prof[1, 1] == pytest.approx(5.0)


def test_metrics_ignore_what_a_finished_robot_does_afterwards(weights):
    """The batch runs on after a trial finishes; samples after its finish must not change
    its metrics (here: a robot that wanders back onto the straight at another frequency)."""
    layout = straight(seconds=8.0)
    d = run_course(CourseConfig(controller=DIL, trials=1, threads=1), weights, layout,
                   progress=False)
    before = d.trial_metrics["course"]
    t_len = d["time_s"].shape[1]
    d.result.end_tick[:] = 360                     # as if it had finished at 6 s
    assert 360 < t_len
    reference = trial_metrics(d, MORF)["course"]
    d.result.recording.data["frequency_hz"][0, 360:] = 9.9
    d.result.recording.data["roll"][0, 360:] = 3.0
    after = trial_metrics(d, MORF)["course"]
    for key in ("frequency_straight_hz", "roll", "cost_of_transport", "tracking_error",
                "heading_error"):
        assert after[key][0] == reference[key][0], key
    assert before["frequency_straight_hz"][0] != pytest.approx(9.9)
