"""The one assembly point (issue 19): an experiment from (task, n, weights, controller,
plant), with per-simulation frequencies set through the controller's method."""

from __future__ import annotations

import numpy as np
import pytest

from locoadapt.assembly import assemble
from locoadapt.control.controller import ControllerConfig
from locoadapt.learn.weights import load_shipped
from locoadapt.sim.simulation import BatchSimulation
from locoadapt.tasks import PAPER, get_task, registered_modules


@pytest.fixture(scope="module")
def walk():
    return get_task("walk")


def test_the_default_plant_is_a_batch_of_the_task_scene(walk):
    exp = assemble(walk, 3, load_shipped(), ControllerConfig())
    assert isinstance(exp.plant, BatchSimulation) and exp.plant.n_sims == 3
    assert exp.modules == registered_modules() and exp.controller.n_sims == 3


def test_a_given_plant_is_used_as_it_is(walk):
    sim = BatchSimulation(walk.build_model(), 2, walk.robot)
    assert assemble(walk, 2, load_shipped(), ControllerConfig(), plant=sim).plant is sim


def test_per_simulation_frequencies_and_the_dil_reset(walk):
    f = np.array([0.3, 0.7, 1.2])
    cfg = ControllerConfig(adapt_frequency=True, dil=walk.robot.dil)
    kept = assemble(walk, 3, load_shipped(), cfg, frequencies_hz=f)
    np.testing.assert_allclose(kept.controller.frequency_hz, f)
    np.testing.assert_allclose(kept.controller.dil.phi, kept.controller.dil.phi[0])  # 0.30 Hz
    reset = assemble(walk, 3, load_shipped(), cfg, frequencies_hz=f, reset_dil=True)
    np.testing.assert_allclose(reset.controller.dil.phi, reset.controller.cpg.phi)
    with pytest.raises(ValueError, match="2 per-simulation frequencies for 3"):
        assemble(walk, 3, load_shipped(), cfg, frequencies_hz=f[:2])


def test_disabled_modules_get_zero_weights_and_the_base_alone_has_none(walk):
    ws = load_shipped()
    on = assemble(walk, 1, ws, ControllerConfig()).controller.network
    off = assemble(walk, 1, ws, ControllerConfig(), enabled=()).controller.network
    alone = assemble(walk, 1, (ws.base, []), ControllerConfig(), modules=())
    assert on.n_modules == off.n_modules == len(registered_modules())
    paper = [m.suite == PAPER for m in registered_modules()]
    # the shipped steer, climb (combined.json); the framework's modules are not in it
    assert all(np.any(w != 0) == p for w, p in zip(on.module_weights, paper, strict=True))
    assert all(np.all(w == 0) for w in off.module_weights)
    assert alone.modules == () and alone.controller.network.n_modules == 0
    n_mod = len(registered_modules())
    with pytest.raises(ValueError, match=f"0 module weights for {n_mod} modules"):
        assemble(walk, 1, (ws.base, []), ControllerConfig())
    run = assemble(walk, 2, ws, ControllerConfig(), enabled=()).run(
        np.random.default_rng(0), n_ticks=30, channels=("signals",))
    assert run.recording.n_recorded == 30
