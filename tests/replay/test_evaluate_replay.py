"""An ``evaluate`` output replays: it writes the documented recording (30 Hz poses of every
rollout, with and without each module), and ``locoadapt replay DIR`` shows it in the page,
the robots where the recording says."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.experiments.evaluate import EvaluateConfig, evaluate, rollouts
from locoadapt.learn.weights import load_shipped
from locoadapt.replay.browser import open_replay
from locoadapt.replay.recording import REPLAY_RATE_HZ, load_recording
from locoadapt.replay.scene import body_poses, scene_model
from locoadapt.robots.morf import MORF
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.tasks import get_task, module_names, register_task, unregister_task

SHORT_S = 2.0
"""The evaluation of these tests: the steering task cut to 2 s, one rollout."""
TASK = "steer-short"


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """An evaluate output folder (one 2 s rollout with and without steering), its report,
    and the per-tick recording of the rollout with steering, run again (deterministic)."""
    register_task(TASK, lambda robot: dataclasses.replace(get_task("steer", robot), name=TASK,
                                                          duration_s=SHORT_S))
    try:
        out = tmp_path_factory.mktemp("evaluate")
        weights = load_shipped()
        report = evaluate(EvaluateConfig(task=TASK, rollouts=1, threads=1), weights, out)
        task = dataclasses.replace(get_task(TASK), variation=DEFAULT_VARIATION)
        ref = rollouts(task, weights, 1, 0, task.uses_modules, threads=1)
        yield out, report, ref.episode.recording
    finally:
        unregister_task(TASK)


def test_evaluate_writes_a_30_hz_recording_of_every_rollout(evaluated):
    out, report, r = evaluated
    rec = load_recording(out / "recording.npz")
    assert [t.label for t in rec.trials] == ["with #0", "without_steer #0"]
    assert rec.scene == {"kind": "task", "task": TASK} and rec.rate_hz == REPLAY_RATE_HZ
    # every module of the controller (those the task does not feed output 0)
    assert rec.joint_names == MORF.joint_names and rec.modules == module_names()
    for t in rec.trials:
        assert t.status == "completed" and t.source == "simulation"
        assert np.allclose(np.diff(t.time_s), 1 / 30, atol=1e-9)
        assert t.time_s[0] == 0.0 and t.time_s[-1] == pytest.approx(SHORT_S)
        assert t.channels["module_output"].shape == (t.n_frames, len(module_names()))
        assert np.ptp(t.body_pos[:, 0]) > 0.02                # it walked
    t = rec.trials[0]
    k = np.round(t.time_s[1:] * 60).astype(int) - 1        # frame at tick k: sample k - 1
    assert np.abs(t.body_pos[1:] - r["body_pos"][0, k]).max() < 1e-5
    assert np.allclose(t.rpy[1:, 2], r["yaw"][0, k], atol=1e-5)
    assert np.allclose(t.joint_pos[1:], r["joint_pos"][0, k], atol=1e-5)
    assert np.allclose(t.channels["frequency_hz"][1:], r["frequency_hz"][0, k], atol=1e-5)
    steer = {t.controller: np.abs(t.channels["module_output"][:, 0]).max() for t in rec.trials}
    assert steer["with"] > 0 and steer["without_steer"] == 0   # the module off is off
    # the two rollouts differ (the module changed the walk: by 0.8 mm within the 2 s with
    # the weights learned at 1/960 s), the report is the same run's
    a, b = (t.body_pos for t in rec.trials)
    assert np.abs(a - b).max() > 1e-4
    assert report["n"] == 1 and (out / "evaluation.json").is_file()


def test_an_evaluate_output_replays_in_the_page(evaluated, browser, tmp_path, capsys):
    out = evaluated[0]
    target = tmp_path / "ev.html"
    assert main(["replay", str(out), "--out", str(target)]) == 0
    html = target.read_text()
    meta = json.loads(re.search(r'id="replay-meta">(.*?)</script>', html, re.S).group(1))
    assert [t["label"] for t in meta["trials"]] == ["with #0", "without_steer #0"]
    state = open_replay(browser, target)
    assert state["ready"] and not state["errors"], state
    assert not [e for e in browser.log("browser") if e["level"] == "SEVERE"]
    rec = load_recording(out / "recording.npz")
    model = scene_model(rec, MORF)
    t = 1.5
    browser.run("window.__replay.setAlign('time'); window.__replay.seek(arguments[0]);", t)
    worst = 0.0
    for k, track in enumerate(rec.trials):
        i = int(np.searchsorted(track.time_s, t))
        assert track.time_s[i] == pytest.approx(t)
        got = browser.run("return window.__replay.bodyPositions(arguments[0]);", k)
        assert np.linalg.norm(np.array(got["base"]) - track.body_pos[i]) < 1e-3
        want = body_poses(model, MORF, track.body_pos[i], track.rpy[i], track.joint_pos[i])
        assert set(got) == set(want)
        worst = max(worst, *(float(np.linalg.norm(np.array(got[n]) - p))
                             for n, p in want.items()))
    assert worst < 1e-3, f"worst body position error {worst * 1e3:.3f} mm"
