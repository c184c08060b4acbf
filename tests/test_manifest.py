"""Outputs per run (issue 23): ``course``'s default folder names every setting that
differs from the defaults, and every command that writes a folder leaves its manifest
(command line, options, versions) there when it ends well, and only then."""

from __future__ import annotations

import json
from importlib import metadata

from locoadapt.cli import main
from locoadapt.manifest import MANIFEST_NAME
from locoadapt.tasks.course import CourseLayout, Section


def _layout(path):
    layout = CourseLayout(waypoints=((0.0, 0.0), (10.0, 0.0)),
                          sections=(Section("straight", 0.0, 10.0),), slow_zones=(),
                          max_time_s=2.0)
    path.write_text(json.dumps(layout.to_json()))
    return path


def test_default_course_folders_differ_per_setting_and_hold_a_manifest(tmp_path,
                                                                       monkeypatch):
    monkeypatch.chdir(tmp_path)
    layout = _layout(tmp_path / "short.json")
    base = ["course", "--trials", "1", "--layout", str(layout)]
    runs = {("--beta-rule", "boost"): "course-dil-boost-layout-short",
            ("--seed", "3"): "course-dil-seed3-layout-short",
            ("--physics-timestep", "1/1920"): "course-dil-dt1920-layout-short",
            ("--controller", "fixed", "--frequency", "1.6"): "course-1p60hz-layout-short"}
    for extra, name in runs.items():
        assert main([*base, *extra]) == 0, extra
        manifest = json.loads((tmp_path / "runs" / name / MANIFEST_NAME).read_text())
        assert manifest["format"] == "locoadapt-manifest-1"
        assert manifest["command"] == ["locoadapt", *base, *extra]
        assert manifest["options"]["out"] == f"runs/{name}"
        assert manifest["options"]["seed"] == (3 if "--seed" in extra else 0)
        assert manifest["versions"]["mujoco"] == metadata.version("mujoco")
        assert manifest["versions"]["numpy"] == metadata.version("numpy")
        assert manifest["cwd"] == str(tmp_path)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == sorted(runs.values())


def test_no_manifest_where_the_command_failed(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["course", "--trials", "1", "--layout", str(bad), "--out", "x"]) == 2
    assert not (tmp_path / "x").exists()
    assert "--layout" in capsys.readouterr().err


def test_run_says_where_its_results_went(tmp_path, capsys):
    assert main(["run", "--backend", "sim", "--seconds", "2"]) == 0
    assert "nothing was saved: --log FILE.csv" in capsys.readouterr().out
    log = tmp_path / "r.csv"
    assert main(["run", "--backend", "sim", "--seconds", "2", "--log", str(log)]) == 0
    assert f"log written to {log}" in capsys.readouterr().out and log.stat().st_size > 0
