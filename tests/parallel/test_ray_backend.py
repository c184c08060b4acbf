"""The ``ray`` back end on one local Ray runtime of 2 CPUs (started once for the module):
sweeps and learning give bit-identical tables and weights to ``local``, whichever actor
ran what; a worker actor killed mid-sweep is restarted and its configuration run again,
with no row lost or repeated."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from locoadapt.cli import main  # noqa: E402
from locoadapt.experiments.sweep import SweepSpec, read_table, run_sweep  # noqa: E402
from locoadapt.parallel.local import LocalBackend  # noqa: E402
from locoadapt.parallel.ray_backend import RayBackend  # noqa: E402
from locoadapt.tasks.course import CourseLayout, Section, Zone  # noqa: E402

_SHARED: dict[str, RayBackend] = {}


@pytest.fixture(scope="module")
def runtime(ray_runtime_env):
    """One Ray runtime for the module, its worker actors at the runtime's own priority
    (tests/conftest.py, ``ray_runtime_env``)."""
    ray.init(num_cpus=2, log_to_driver=False)
    yield
    if "backend" in _SHARED:
        _SHARED.pop("backend").close()
    ray.shutdown()


@pytest.fixture
def backend(runtime) -> RayBackend:
    """Two actors of one CPU each (so that work is split between two processes)."""
    b = _SHARED.get("backend")
    if b is None or not b.actors:
        b = _SHARED["backend"] = RayBackend(actors_per_node=2)
    return b


@pytest.fixture(scope="module")
def layout_file(tmp_path_factory) -> Path:
    layout = CourseLayout(waypoints=((0.0, 0.0), (3.0, 0.0)),
                          sections=(Section("straight", 0.0, 3.0),),
                          slow_zones=(Zone("slow motors", 0.3, 3.0, 0.7),), max_time_s=2.5)
    path = tmp_path_factory.mktemp("layout") / "short.json"
    path.write_text(json.dumps(layout.to_json()))
    return path


def _both(spec: SweepSpec, tmp_path: Path, backend, **kw) -> tuple[Path, Path]:
    local, remote = tmp_path / "local", tmp_path / "ray"
    run_sweep(spec, local, LocalBackend(workers=1), plots=False, progress=False)
    run_sweep(spec, remote, backend, plots=False, progress=False, **kw)
    return local, remote


def test_course_and_evaluate_sweeps_are_bit_identical_to_local(backend, layout_file, tmp_path):
    spec = SweepSpec(kind="course", trials=2, layout=str(layout_file),
                     grid={"frequency_hz": [0.5, 1.0], "motor_performance": [0.5, 1.5]},
                     fixed={"adaptive": False})
    local, remote = _both(spec, tmp_path / "course", backend)
    for name in ("results.csv", "summary.csv"):
        assert (remote / name).read_bytes() == (local / name).read_bytes()
    assert len({t["worker"] for t in read_table(remote / "timing.csv")}) == 2
    assert sum(r["status"] == "failed" for r in read_table(remote / "results.csv")) == 4

    spec = SweepSpec(kind="evaluate", trials=2, task="steer",
                     grid={"seed": [0, 1]}, fixed={"duration_s": 2.0})
    local, remote = _both(spec, tmp_path / "evaluate", backend)
    assert (remote / "results.csv").read_bytes() == (local / "results.csv").read_bytes()


def test_learning_sweep_splits_rollouts_and_gives_the_same_weights(backend, tmp_path):
    """Each actor's part of a batch draws exactly the numbers it gets in the whole batch
    (one steering target shared by the batch, per-rollout draws sliced), so the learned
    weights are the same."""
    spec = SweepSpec(kind="learn", trials=2, task="steer",
                     fixed={"iterations": 1, "rollouts": 3, "seed": 5})
    local, remote = _both(spec, tmp_path, backend)
    chunks = backend.last_engine.last_chunks   # the final evaluation's last call: 2 runs
    assert [(c.start, len(c.rewards)) for c in chunks] == [(0, 1), (1, 1)]
    assert len({c.worker for c in chunks}) == 2
    assert (remote / "results.csv").read_bytes() == (local / "results.csv").read_bytes()
    for name in ("weights.json", "progress.csv"):
        a = (local / "points" / "0000" / name).read_bytes()
        assert (remote / "points" / "0000" / name).read_bytes() == a


def test_killed_worker_is_retried_without_lost_or_repeated_rows(backend, layout_file,
                                                                tmp_path):
    spec = SweepSpec(kind="course", trials=2, layout=str(layout_file),
                     grid={"frequency_hz": [0.5, 0.8, 1.1], "seed": [0, 1]},
                     fixed={"adaptive": False})
    killed: list[str] = []

    def kill_an_actor(done: int, total: int) -> None:
        if not killed:
            killed.append(backend.info[0]["worker"])
            ray.kill(backend.actors[0], no_restart=False)

    local, remote = _both(spec, tmp_path, backend, on_point=kill_an_actor)
    assert killed
    assert (remote / "results.csv").read_bytes() == (local / "results.csv").read_bytes()
    timing = read_table(remote / "timing.csv")
    assert sorted(int(t["point"]) for t in timing) == list(range(6))
    rerun = [t for t in timing if int(t["attempts"]) == 2]
    assert rerun and all(t["worker"] != killed[0] for t in rerun)   # on a new process
    assert len((remote / "results.jsonl").read_text().splitlines()) == 6


def test_learn_command_with_ray_gives_the_local_weights(runtime, tmp_path, capsys):
    """``locoadapt learn --ray auto`` (its own actor in the running runtime)."""
    if "backend" in _SHARED:                 # free the CPUs for the command's actor
        _SHARED.pop("backend").close()
    args = ["learn", "walk", "--iterations", "1", "--rollouts", "2", "--runs", "2",
            "--no-eval", "--threads", "1"]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--ray", "auto"]) == 0
    a = (tmp_path / "local" / "weights.json").read_bytes()
    assert (tmp_path / "ray" / "weights.json").read_bytes() == a
    assert ray.is_initialized()              # a runtime it did not start stays up
