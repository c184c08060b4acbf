"""Fixtures of the replay tests: one short course run of the three controllers (its
outputs: recording.npz, replay.html) and a headless Chromium."""

from __future__ import annotations

import pytest

from locoadapt.experiments.course import DIL, FIXED_HIGH, FIXED_LOW, CourseConfig, run_course
from locoadapt.experiments.course import write_outputs as write_course_outputs
from locoadapt.learn.weights import load_shipped
from locoadapt.tasks.course import default_course

SHORT_COURSE_S = 12.0
"""The course trials of these tests: 12 s on the default course (the straight)."""


@pytest.fixture(scope="session")
def course_out(tmp_path_factory):
    """A course output folder of 0.30 Hz, DIL and 1.6 Hz, 2 trials each, 12 s, and the runs."""
    weights = load_shipped()
    layout = default_course(max_time_s=SHORT_COURSE_S)
    runs = {}
    for c in (FIXED_LOW, DIL, FIXED_HIGH):
        run = run_course(CourseConfig(controller=c, trials=2, threads=1), weights, layout,
                         progress=False)
        runs[run.label] = run
    out = tmp_path_factory.mktemp("course")
    write_course_outputs(out, runs, layout)
    return out, runs, layout


@pytest.fixture(scope="session")
def browser_paths():
    from locoadapt.replay.browser import find_or_install

    found = find_or_install()
    if isinstance(found, str) and "no apt-get" in found:
        pytest.skip(found)
    assert not isinstance(found, str), found
    return found


@pytest.fixture(scope="session")
def browser(browser_paths, tmp_path_factory):
    from locoadapt.replay.browser import Browser

    b = Browser(*browser_paths, tmp_path_factory.mktemp("chromium-profile"))
    yield b
    b.close()
