"""The replay recording: what a course run writes, what the reader accepts, the run log
reader, the page's encoding, and the command's bad input."""

from __future__ import annotations

import base64
import csv
import json
import re
import zlib

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.replay import find_source, select_trials
from locoadapt.replay.page import MISSING, QUANTUM, _encode
from locoadapt.replay.recording import (
    REPLAY_RATE_HZ,
    from_run_log,
    load_recording,
    rpy_to_quat,
)
from locoadapt.robots.morf import MORF
from locoadapt.sim.sensors import quat_to_rpy


def test_rpy_to_quat_inverts_quat_to_rpy():
    rng = np.random.default_rng(3)
    rpy = rng.uniform([-1.0, -1.2, -3.0], [1.0, 1.2, 3.0], size=(200, 3))
    back = np.stack(quat_to_rpy(rpy_to_quat(rpy)), axis=1)
    assert np.abs(back - rpy).max() < 1e-12


def test_course_writes_a_30_hz_recording_of_every_trial(course_out):
    out, runs, layout = course_out
    rec = load_recording(out / "recording.npz")
    assert [(t.controller, t.trial) for t in rec.trials] == [
        (label, i) for label in runs for i in range(2)]
    assert rec.rate_hz == REPLAY_RATE_HZ and rec.joint_names == MORF.joint_names
    assert rec.scene["kind"] == "course" and rec.modules == ("steer", "climb")
    for t in rec.trials:
        run = runs[t.controller]
        dt = np.diff(t.time_s)
        assert np.allclose(dt, 1 / 30, atol=1e-9), (dt.min(), dt.max())
        assert t.time_s[0] == 0.0 and t.time_s[-1] == pytest.approx(run["time_s"][t.trial, -1])
        # frame at tick k = recorder sample k - 1: the same base position and frequency
        k = np.round(t.time_s[1:] * 60).astype(int) - 1
        assert np.abs(t.body_pos[1:] - run["body_pos"][t.trial, k]).max() < 1e-5
        assert np.allclose(t.channels["frequency_hz"][1:], run["frequency_hz"][t.trial, k],
                           atol=1e-5)
        assert np.allclose(t.rpy[1:, 2], run["yaw"][t.trial, k], atol=1e-5)
        assert set(t.channels) == {"frequency_hz", "tracking_error", "heading_error",
                                   "module_output", "motor_performance", "progress_m",
                                   "section"}
        assert t.channels["module_output"].shape == (t.n_frames, 2)
        assert np.ptp(t.joint_pos, axis=0).max() > 0.2            # the legs move
    # the bound: a 310 s trial (9300 frames) in at most 5 MB, compressed
    frames = sum(t.n_frames for t in rec.trials)
    assert (out / "recording.npz").stat().st_size / frames * 9300 < 5e6
    html = (out / "replay.html").read_text()
    data = len(re.search(r'id="replay-data">(.*?)</script>', html, re.S).group(1))
    shown = sum(t.n_frames for t in rec.trials if t.trial == 0)
    assert len(html) - data + data / shown * 9300 < 5e6


def test_the_page_encoding_round_trips_within_its_quantum():
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(0, 0.01, size=(500, 3)), axis=0) + 40.0
    x[7, 1] = np.nan
    enc = _encode(x, QUANTUM["body_pos"])
    back = np.cumsum(enc.astype(np.int64), axis=1).astype(np.int32)
    vals = np.where(back == MISSING, np.nan, back * QUANTUM["body_pos"]).T
    assert np.isnan(vals[7, 1]) and np.isnan(vals).sum() == 1
    ok = ~np.isnan(x)
    assert np.abs(vals[ok] - x[ok]).max() <= QUANTUM["body_pos"] / 2 + 1e-12


def test_the_page_is_self_contained(course_out):
    html = (course_out[0] / "replay.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", html)
    assert "http://" not in html.split('id="three-core"')[0]
    meta = json.loads(re.search(r'id="replay-meta">(.*?)</script>', html, re.S).group(1))
    assert [t["label"] for t in meta["trials"]] == ["0.30 Hz #0", "DIL #0", "1.60 Hz #0"]
    data = re.search(r'id="replay-data">(.*?)</script>', html, re.S).group(1)
    blob = zlib.decompress(base64.b64decode(data))
    last = meta["trials"][-1]
    end = max(c["offset"] + c["cols"] * last["frames"] for c in last["columns"].values())
    assert len(blob) == 4 * end


def _log(path, rows, header):
    path.write_text("\n".join([",".join(header)] + [",".join(map(str, r)) for r in rows]))
    return path


def _header(with_pose=False):
    names = MORF.joint_names
    pose = ["body_x", "body_y", "body_z", "roll", "pitch", "yaw"] if with_pose else []
    return ["tick", "time_s", "safe_state", "frequency_hz", *pose,
            *(f"cmd_{n}" for n in names), *(f"pos_{n}" for n in names)]


def test_a_run_log_reads_as_a_recording(tmp_path):
    j = MORF.n_joints
    rows = [[k, k / 60, "ok", 0.3, *([0.1] * j), *([0.1 + 0.01 * k] * j)] for k in range(11)]
    rec = from_run_log(_log(tmp_path / "a.csv", rows, _header()), MORF, (0.0, 0.0, 0.11))
    (t,) = rec.trials
    assert t.n_frames == 6 and t.body_pose == "fixed" and t.source == "run log"
    assert np.allclose(t.joint_pos[:, 0], 0.1 + 0.01 * np.arange(0, 11, 2))
    assert np.allclose(t.channels["tracking_error"], 0.01 * np.arange(0, 11, 2))
    assert np.allclose(t.body_pos, [0.0, 0.0, 0.11])
    rows = [[k, k / 60, "ok", 0.3, 0.01 * k, 0, 0.1, 0, 0, 0.2, *([0.1] * j), *([0.1] * j)]
            for k in range(4)]
    (t,) = from_run_log(_log(tmp_path / "b.csv", rows, _header(True)), MORF, (0, 0, 0)).trials
    assert t.body_pose == "recorded" and np.allclose(t.body_pos[:, 0], [0.0, 0.02])
    assert np.allclose(t.rpy[:, 2], 0.2)


def test_unknown_pose_columns_read_as_a_fixed_or_filled_body(tmp_path):
    """NaN in every row (a bus without a pose source): the level body at the start; NaN in
    some rows: filled from the rows with a pose (linear in time, held at the ends)."""
    j = MORF.n_joints
    nan = float("nan")

    def rows(pose):
        return [[k, k / 60, "ok", 0.3, *pose(k), *([0.1] * j), *([0.1] * j)]
                for k in range(0, 12, 2)]

    log = _log(tmp_path / "nan.csv", rows(lambda k: [nan] * 6), _header(True))
    (t,) = from_run_log(log, MORF, (0.0, 0.0, 0.11)).trials
    assert t.body_pose == "fixed" and np.allclose(t.body_pos, [0, 0, 0.11])
    assert np.all(t.rpy == 0)
    known = {2: 0.02, 6: 0.06, 8: 0.08}         # rows 0, 4 and 10 have no pose
    log = _log(tmp_path / "part.csv", rows(
        lambda k: [known[k], 0, 0.1, 0, 0, 0.5] if k in known else [nan] * 6), _header(True))
    (t,) = from_run_log(log, MORF, (0.0, 0.0, 0.11)).trials
    assert t.body_pose == "recorded" and np.isfinite(t.body_pos).all()
    assert np.allclose(t.body_pos[:, 0], [0.02, 0.02, 0.04, 0.06, 0.08, 0.08])
    assert np.allclose(t.rpy[:, 2], 0.5)


def test_a_sim_run_log_carries_the_simulated_body_pose(tmp_path):
    from locoadapt.experiments.run_robot import RunConfig, run_robot
    from locoadapt.learn.weights import load_shipped

    out = run_robot(RunConfig(backend="sim", seconds=1.6, log=tmp_path / "sim.csv"),
                    load_shipped())
    (t,) = from_run_log(tmp_path / "sim.csv", MORF, (0, 0, 0)).trials
    assert t.body_pose == "recorded" and np.isfinite(t.body_pos).all()
    # the summary's speed comes from the simulation's own body positions (recorder sample
    # k: after tick k + 1), from the release (sample 60) to the end
    with (tmp_path / "sim.csv").open() as f:
        x = {int(r["tick"]): float(r["body_x"]) for r in csv.DictReader(f)}
    k0, end = int(MORF.release_time_s * MORF.control_rate_hz) + 1, max(x)
    speed = (x[end] - x[k0]) / ((end - k0) / MORF.control_rate_hz)
    assert speed == pytest.approx(out["speed_mps"], rel=1e-9) and speed > 0.01
    assert t.body_pos[0, 2] > 0.1 and np.ptp(t.rpy, axis=0).max() > 1e-3   # it rocks


@pytest.mark.parametrize("content, expected", [
    ("", "expected a header and at least one row"),
    ("tick,time_s\n0,0\n", "missing column(s) pos_lf_tc"),
])
def test_a_bad_run_log_is_one_clear_error(tmp_path, content, expected):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(UserError, match=re.escape(expected)):
        from_run_log(p, MORF, (0, 0, 0))


def test_a_bad_recording_is_one_clear_error(tmp_path):
    p = tmp_path / "recording.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(UserError, match="not a readable NumPy archive"):
        load_recording(p)
    np.savez(p, meta=np.array(json.dumps({"format": "other"})))
    with pytest.raises(UserError, match="field 'format'"):
        load_recording(p)


def test_sources_and_trials(course_out, tmp_path):
    out = course_out[0]
    assert find_source(out) == out / "recording.npz"
    (tmp_path / "course").mkdir()
    (tmp_path / "course" / "recording.npz").write_bytes((out / "recording.npz").read_bytes())
    assert find_source(tmp_path) == tmp_path / "course" / "recording.npz"   # reproduce
    rec = load_recording(out / "recording.npz")
    assert [t.label for t in select_trials(rec, [1])] == ["0.30 Hz #1", "DIL #1", "1.60 Hz #1"]
    with pytest.raises(UserError, match=r"--trial 4: the recording has trials 0-1"):
        select_trials(rec, [4])


@pytest.mark.parametrize("args, expected", [
    (["replay", "{missing}"], "no such file or folder"),
    (["replay", "{empty}"], "no recording.npz"),
    (["replay", "{course}", "--trial", "9"], "--trial 9: the recording has trials 0-1"),
    (["replay", "{course}", "--trial", "-1"], "--trial"),
    (["replay", "{course}", "--out", "{course}/page.txt"], "ending in .html"),
    (["replay", "{course}/layout.json"], "expected a run folder"),
])
def test_bad_replay_invocations_exit_2_with_one_line(course_out, tmp_path, capsys, args,
                                                     expected):
    (tmp_path / "empty").mkdir()
    fill = {"missing": tmp_path / "nope", "empty": tmp_path / "empty", "course": course_out[0]}
    code = _exit_code([a.format(**fill) for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "empty" / "replay.html").exists()


def _exit_code(argv):
    try:
        return main(argv)
    except SystemExit as stop:          # argparse's own errors
        return stop.code


def test_replay_command_writes_the_page(course_out, tmp_path, capsys):
    target = tmp_path / "two.html"
    assert main(["replay", str(course_out[0]), "--trial", "0", "1", "--out", str(target)]) == 0
    meta = json.loads(re.search(r'id="replay-meta">(.*?)</script>', target.read_text(),
                                re.S).group(1))
    assert len(meta["trials"]) == 6
    assert str(target) in capsys.readouterr().out
