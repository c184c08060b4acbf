"""The pure-controller demo runs, saves its plots and reports sensible numbers."""

from __future__ import annotations

from locoadapt.experiments.controller_demo import run_controller_demo


def test_controller_demo(tmp_path):
    summary = run_controller_demo(tmp_path, duration_s=60.0, seed=1)
    for path in summary["plots"]:
        assert (tmp_path / path.split("/")[-1]).stat().st_size > 10_000
    # 60 s is short of full settling: the nominal sim is near 1 Hz, the reduced one lower
    assert 0.8 < summary["settled_frequency_nominal_hz"] < 1.1
    assert summary["settled_frequency_reduced_hz"] < 0.85 * summary["settled_frequency_nominal_hz"]
