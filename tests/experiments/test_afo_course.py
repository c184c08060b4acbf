"""The AFO baseline on short MORF courses (``course --controller afo``): the Hopf
oscillator, fed by the TC joint's measured velocity, raises the frequency from 0.30 Hz and
settles; 30 % slower motors pull it lower. Measured on a 40 s straight (shipped weights,
one trial): 0.90 Hz at 5 s, 1.59 Hz at 15 s, 1.79 Hz at 40 s."""

import json

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.experiments.course import (
    COURSE_CONTROLLERS,
    AFOSpec,
    CourseConfig,
    run_course,
)
from locoadapt.learn.weights import load_shipped
from locoadapt.tasks.course import CourseLayout, Section, Zone


def straight(length_m=60.0, slow_from_m=None, performance=0.7, seconds=30.0):
    zones = () if slow_from_m is None else (
        Zone("slow motors", slow_from_m, length_m, performance),)
    return CourseLayout(waypoints=((0.0, 0.0), (length_m, 0.0)),
                        sections=(Section("straight", 0.0, length_m),), slow_zones=zones,
                        max_time_s=seconds)


def test_afo_rises_and_a_slower_motor_settles_it_lower():
    weights = load_shipped()
    cfg = CourseConfig(controller=AFOSpec(), trials=1, threads=1)
    nominal = run_course(cfg, weights, straight(seconds=25.0), progress=False)
    slow = run_course(cfg, weights, straight(slow_from_m=0.3, seconds=25.0), progress=False)
    f_nom, f_slow = nominal["frequency_hz"][0], slow["frequency_hz"][0]
    assert f_nom[0] == pytest.approx(0.30, abs=0.01)
    assert f_nom[-1] > 1.2                                      # Hz after 25 s
    assert np.all(np.diff(f_nom[60::60]) > -0.05)               # rising, second by second
    assert f_slow[-1] < f_nom[-1] - 0.1                         # the weaker motors lag more
    assert nominal["progress_m"][0, -1] > 2.0                   # it walks
    assert nominal["filtered_error"][0, -60:].mean() > 0       # the DIL observes


def test_course_controller_registry_matches_the_command_line(tmp_path):
    assert set(COURSE_CONTROLLERS) == {"dil", "fixed", "afo"}
    assert COURSE_CONTROLLERS["afo"](0.5) == AFOSpec(frequency_hz=0.5)
    layout = tmp_path / "short.json"
    layout.write_text(json.dumps(straight(length_m=3.0, seconds=4.0).to_json()))
    out = tmp_path / "course"
    assert main(["course", "--controller", "afo", "--trials", "1", "--layout", str(layout),
                 "--out", str(out), "--threads", "1"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "AFO" in summary
    assert (out / "fig3_afo.png").stat().st_size > 10_000


def test_course_beta_rule_option(tmp_path, capsys):
    layout = tmp_path / "short.json"
    layout.write_text(json.dumps(straight(length_m=6.0, seconds=7.0).to_json()))
    out = tmp_path / "course"
    assert main(["course", "--controller", "afo", "--beta-rule", "boost", "--layout",
                 str(layout), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--beta-rule" in err[0] and not out.exists()
    assert main(["course", "--beta-rule", "boost", "--trials", "1", "--layout", str(layout),
                 "--out", str(out), "--threads", "1"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == ["DIL boost"]
    rise = summary["DIL boost"]["course"]["frequency_straight_hz"]
    assert rise["mean"] > 0.5          # 5-7 s: the boost's start, well above 0.30 Hz
