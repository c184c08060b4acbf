"""The convergence study on a short run (issue 16): one figure, the walking speed at
1.1 Hz, converges between 1/960 and 1/1920 s within its noise floor; the noise floor is
a real spread (not 0, not the size of the figure); a figure with a made-up timestep trend
is judged not converged; the table and files are written."""

import json

import numpy as np
import pytest

from locoadapt.experiments.convergence import (
    ConvergenceConfig,
    converged,
    judge,
    run_study,
    write_study,
)
from locoadapt.learn.weights import load_shipped


@pytest.fixture(scope="module")
def short_study():
    cfg = ConvergenceConfig(timesteps_s=(1 / 960, 1 / 1920), frequencies_hz=(1.1,),
                            rollouts=4, seconds=4.0, threads=1)
    return run_study(cfg, load_shipped(), progress=False)


def test_speed_converges_within_its_noise_floor(short_study):
    assert converged(short_study, "speed_mps", 1.1) is True
    rows = short_study["figures"]["speed_mps"]["1.1"]["rows"]
    coarse, ref = rows
    assert ref["timestep_s"] == pytest.approx(1 / 1920) and ref["error"] == 0.0
    assert 0 < coarse["noise_floor"] < 0.1 * ref["mean"]        # a real, small spread
    assert abs(coarse["error"]) <= coarse["noise_floor"]
    assert coarse["substeps_per_tick"] == 16 and ref["substeps_per_tick"] == 32


def test_a_trend_larger_than_the_noise_is_not_converged():
    rng = np.random.default_rng(0)
    base = 1.0 + 0.01 * rng.normal(size=8)
    j = judge({1 / 480: base + 0.05, 1 / 960: base + 0.03, 1 / 1920: base})
    assert j["converged"] is False
    assert judge({1 / 960: base + 0.001, 1 / 1920: base})["converged"] is True


def test_outputs(short_study, tmp_path):
    write_study(tmp_path, short_study)
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["figures"]) >= {"slippage", "slip_distance_m",
                                    "cost_of_transport_electrical_no_standby"}
    table = (tmp_path / "results.md").read_text()
    assert "| speed_mps | 1.1 |" in table
