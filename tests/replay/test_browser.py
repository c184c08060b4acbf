"""The replay page in a real browser (headless Chromium through chromedriver): it loads
offline without console errors, its robots stand where the recording says, the scrub bar
and the plots' cursor move together, and its screenshot is not blank."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from locoadapt.replay import replay
from locoadapt.replay.browser import open_replay
from locoadapt.replay.recording import load_recording
from locoadapt.replay.scene import body_poses, scene_model
from locoadapt.robots.morf import MORF

DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "replay.png"
LOCAL_URL_SCHEMES = ("file:", "blob:", "data:")


@pytest.fixture(scope="module")
def page(course_out, browser):
    """The course output's replay.html, loaded."""
    state = open_replay(browser, course_out[0] / "replay.html")
    return browser, state


def _interp(t, times, values):
    return np.array([np.interp(t, times, values[:, c]) for c in range(values.shape[1])])


def test_page_loads_offline_without_console_errors(page):
    browser, state = page
    assert state["ready"] and not state["errors"], state
    console = browser.log("browser")
    severe = [e for e in console if e["level"] == "SEVERE"]
    assert not severe, severe
    urls = browser.requested_urls()
    assert any(u.startswith("file:") for u in urls)
    assert all(u.startswith(LOCAL_URL_SCHEMES) for u in urls), urls
    assert state["firstFrameMs"] > 0


@pytest.mark.parametrize("t", [4.0, 7.0 + 1 / 70])      # on a frame, between two frames
def test_robot_pose_in_the_page_matches_the_recording(page, course_out, t):
    browser, _ = page
    rec = load_recording(course_out[0] / "recording.npz")
    model = scene_model(rec, MORF)
    browser.run("window.__replay.setAlign('time'); window.__replay.seek(arguments[0]);", t)
    shown = [t0.label for t0 in rec.trials if t0.trial == 0]
    worst = 0.0
    for k, label in enumerate(shown):
        track = next(x for x in rec.trials if x.label == label)
        got = browser.run("return window.__replay.bodyPositions(arguments[0]);", k)
        assert browser.run("return window.__replay.trialTime(arguments[0]);", k) == \
            pytest.approx(t, abs=1e-9)
        base = _interp(t, track.time_s, track.body_pos)
        assert np.linalg.norm(np.array(got["base"]) - base) < 1e-3      # the recording
        want = body_poses(model, MORF, base, _interp(t, track.time_s, track.rpy),
                          _interp(t, track.time_s, track.joint_pos))    # MuJoCo's FK
        assert set(got) == set(want)
        for name, pos in want.items():
            worst = max(worst, float(np.linalg.norm(np.array(got[name]) - pos)))
    assert worst < 1e-3, f"worst body position error {worst * 1e3:.3f} mm"


def test_scrub_bar_and_plot_cursor_move_together(page):
    browser, _ = page
    browser.run("window.__replay.setAlign('time');")
    r = browser.run("""
        const s = document.getElementById('scrub');
        s.value = String(Number(s.max) * 0.6);
        s.dispatchEvent(new Event('input'));
        const g = window.__replay.plotGeometry();
        return {value: Number(s.value), max: Number(s.max), cursor: window.__replay.cursor(),
                xs: window.__replay.plotCursorX, g: g};""")
    g = r["g"]
    frac = r["cursor"] / r["max"]
    assert r["cursor"] == pytest.approx(r["value"]) and frac == pytest.approx(0.6, abs=1e-6)
    expected_x = g["left"] + frac * (g["canvasWidth"] - g["left"] - g["right"])
    assert len(r["xs"]) == 5 and np.allclose(r["xs"], expected_x)
    # a click at 25% of the plot's width moves the cursor and the scrub bar there
    r = browser.run("""
        const cv = document.querySelector('#plots canvas');
        const b = cv.getBoundingClientRect(), g = window.__replay.plotGeometry();
        const k = b.width / cv.width;
        const x = b.left + (g.left + 0.25 * (cv.width - g.left - g.right)) * k;
        cv.dispatchEvent(new MouseEvent('click', {clientX: x, clientY: b.top + b.height / 2,
                                                  bubbles: true}));
        const s = document.getElementById('scrub');
        return {value: Number(s.value), max: Number(s.max), cursor: window.__replay.cursor(),
                xs: window.__replay.plotCursorX};""")
    assert r["cursor"] / r["max"] == pytest.approx(0.25, abs=0.01)
    assert r["value"] == pytest.approx(r["cursor"])
    assert np.allclose(r["xs"], r["xs"][0])


def test_play_moves_the_cursor_and_pause_stops_it(page):
    browser, _ = page
    browser.run("window.__replay.setAlign('time'); window.__replay.seek(1.0);"
                "document.getElementById('speed').value = '4';"
                "document.getElementById('speed').dispatchEvent(new Event('change'));"
                "document.getElementById('play').click();")
    r = browser.run_async("""
        const done = arguments[arguments.length - 1], R = window.__replay;
        const poll = () => R.cursor() > 2.0 ? done({cursor: R.cursor(),
            scrub: Number(document.getElementById('scrub').value), xs: R.plotCursorX,
            playing: R.state.playing}) : requestAnimationFrame(poll);
        poll();""")                     # waits for the cursor to pass 2 s (4x: 0.25 s)
    assert r["playing"] and r["scrub"] == pytest.approx(r["cursor"], abs=0.1)
    browser.run("document.getElementById('play').click();")
    r = browser.run_async("""
        const done = arguments[arguments.length - 1], R = window.__replay, c = R.cursor();
        let n = 0;
        const count = () => ++n < 10 ? requestAnimationFrame(count)
            : done({before: c, after: R.cursor(), playing: R.state.playing});
        requestAnimationFrame(count);""")   # 10 animation frames after the pause
    assert not r["playing"] and r["after"] == r["before"]


def test_distance_alignment_puts_the_robots_at_the_same_place(page, course_out):
    browser, _ = page
    rec = load_recording(course_out[0] / "recording.npz")
    browser.run("window.__replay.setAlign('distance'); window.__replay.seek(0.5);")
    shown = [t for t in rec.trials if t.trial == 0]
    times = [browser.run("return window.__replay.trialTime(arguments[0]);", k)
             for k in range(len(shown))]
    progress = [np.interp(t, x.time_s, x.channels["progress_m"]) for t, x in zip(
        times, shown, strict=True)]
    assert np.allclose(progress, 0.5, atol=0.01), progress
    assert times[0] > times[1] > times[2]            # 0.30 Hz is slowest, 1.6 Hz fastest
    browser.run("window.__replay.setAlign('time');")


def test_screenshot_is_not_blank(page, tmp_path):
    import matplotlib.image as mpimg

    browser, _ = page
    browser.run("window.__replay.setLayout('side'); window.__replay.seek(6.0);")
    shot = browser.screenshot(tmp_path / "replay.png")
    img = mpimg.imread(shot)[..., :3]
    view = browser.run("const b = document.getElementById('view').getBoundingClientRect();"
                       "return [b.left, b.top, b.width, b.height];")
    x, y, w, h = (int(v) for v in view)
    region = img[y:y + h, x:x + w].reshape(-1, 3)
    colours = np.unique((region * 32).astype(int), axis=0)
    assert region.std(axis=0).max() > 0.05 and len(colours) > 50, (region.std(0), len(colours))
    if os.environ.get("LOCOADAPT_UPDATE_SCREENSHOT") == "1":
        shutil.copy(shot, DOCS_SCREENSHOT)


def test_a_dynamixel_run_log_through_the_emulator_replays(browser, tmp_path, realtime,
                                                           stall_ticks):
    """A ``run --backend dynamixel`` log through the emulator's mujoco mode carries the
    simulated body's pose (from the emulator's pose file) and replays with a moving body,
    the page's base within 1 mm of the log."""
    pytest.importorskip("dynamixel_sdk")
    from locoadapt.experiments.course import ControllerSpec
    from locoadapt.experiments.run_robot import RunConfig, run_robot
    from locoadapt.hardware.emulator import BusEmulator, EmulatorConfig
    from locoadapt.learn.weights import load_shipped
    from locoadapt.replay.recording import Recording, from_run_log
    from locoadapt.replay.scene import root_qpos0

    # half speed: 2 s ramp + 2 s walk + 2.5 s sit of robot time in 13 s. The emulator's
    # MuJoCo body and the host's bus loop share this interpreter; at 2x a busy machine let
    # the emulated body lag (it once walked 4.6 mm in the 2 s), and at 1x with two CPU
    # burners the host once missed enough replies to hold (L6 of the issue-15 runs). The
    # test is about the pose file and the replay, not about bus timing (tests/hardware);
    # on the socket no pty stall sits in the replies' path (tests/hardware/conftest.py).
    scale = 0.5
    pose_file = tmp_path / "pose.bin"
    emu = BusEmulator(EmulatorConfig(mode="mujoco", time_scale=scale, transport="socket",
                                     pose_file=str(pose_file))).start()
    try:
        out = run_robot(RunConfig(backend="dynamixel", port=emu.port, seconds=2,
                                  controller=ControllerSpec(adaptive=False, frequency_hz=1.0),
                                  time_scale=scale, latency_timer_ms=16, watchdog_s=1.0,
                                  body_pose_file=pose_file, log=tmp_path / "bus.csv",
                                  max_failed_ticks=stall_ticks(60 * scale)),
                        load_shipped())
        body = emu.body_log()
    finally:
        emu.stop()
    assert out["safe_state"] == "ok" and emu.error is None
    page = replay(tmp_path / "bus.csv", None, None, MORF)
    assert page == tmp_path / "bus.html"
    state = open_replay(browser, page)
    assert state["ready"] and not state["errors"], state
    assert not [e for e in browser.log("browser") if e["level"] == "SEVERE"]
    assert all(u.startswith(LOCAL_URL_SCHEMES) for u in browser.requested_urls())

    walk = Recording(MORF.name, MORF.joint_names, {"kind": "task", "task": "walk"}, [])
    model = scene_model(walk, MORF)
    (track,) = from_run_log(tmp_path / "bus.csv", MORF, root_qpos0(model, MORF)).trials
    assert track.body_pose == "recorded" and np.isfinite(track.body_pos).all()
    # the log's poses are the emulator's simulated body (its own 240 Hz log, same time base)
    assert np.abs(track.body_pos[-1] - body[-1, 1:]).max() < 0.01
    assert np.ptp(track.body_pos[:, 0]) > 0.02 and np.ptp(track.body_pos[:, 2]) > 0.02
    worst = 0.0
    for frac in (0.35, 0.6, 0.9):       # in the walk, and in the sit-down
        i = int(frac * (track.n_frames - 1))
        t = float(track.time_s[i])
        browser.run("window.__replay.seek(arguments[0]);", t)
        got = browser.run("return window.__replay.bodyPositions(0);")
        assert np.linalg.norm(np.array(got["base"]) - track.body_pos[i]) < 1e-3
        want = body_poses(model, MORF, track.body_pos[i], track.rpy[i], track.joint_pos[i])
        worst = max(worst, *(float(np.linalg.norm(np.array(got[n]) - p))
                             for n, p in want.items()))
    assert worst < 1e-3, f"worst body position error {worst * 1e3:.3f} mm"
    assert np.ptp(track.joint_pos, axis=0).max() > 0.1
