"""A simulation's numbers do not depend on the batch it ran in, whatever BLAS kernel runs.

OpenBLAS (``DYNAMIC_ARCH``) picks its kernel from the CPU; ``OPENBLAS_CORETYPE`` forces
one. Under each of several kernels this CPU can run, a subprocess computes the CPG-RBF
network, the DIL and whole learning rollouts (rewards, reward terms, metrics) once for a
whole batch and once in chunks (a chunk of one included, as a cluster's workers get), and
compares them bit for bit. As a control it also reports whether plain BLAS ``@`` gives
chunk-dependent rows under that kernel, so the test shows that the kernels it ran do
differ where BLAS is used (``locoadapt.control.rowmath`` is why the project's rows do not).
The Ray back end's bit-identity with local runs is ``tests/parallel/test_ray_backend.py``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Kernels of OpenBLAS's x86-64 DYNAMIC_ARCH build from oldest to newest instruction set;
# the test runs those this CPU supports (an AVX2 CPU runs all four).
CORETYPES = {"Prescott": "sse3", "Nehalem": "sse4_2", "Sandybridge": "avx", "Haswell": "avx2"}

SCRIPT = r"""
import dataclasses, json
import numpy as np
from locoadapt.control.dil import DILConfig, DualIntegralLearner
from locoadapt.control.network import CPGRBFNetwork
from locoadapt.control.rbf import RBFLayer
from locoadapt.learn.rollout import MujocoBatchEngine
from locoadapt.learn.weights import WeightSet
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import get_task

CHUNKS = [slice(0, 1), slice(1, 3), slice(3, 6), slice(6, 7)]
rng = np.random.default_rng(4)
rbf = RBFLayer.from_cpg()
phase = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
o = rng.uniform(-0.2, 0.2, (7, 2))
s = rng.uniform(-1, 1, (7, 2, 6))
res = {}

# network, weights shared by the batch
net = CPGRBFNetwork(rbf, rng.normal(0, 0.1, (20, 3)), phase,
                    module_weights=[rng.normal(0, 0.1, (20, 3)) for _ in range(2)])
whole = net(o, s)
res["network_shared"] = bool(np.array_equal(
    np.concatenate([net(o[c], s[c]) for c in CHUNKS]), whole))

# network, one weight set per simulation (a PI^BB iteration's perturbed policies)
wb = rng.normal(0, 0.1, (7, 20, 3))
wm = rng.normal(0, 0.1, (7, 20, 3))
whole = CPGRBFNetwork(rbf, wb, phase, module_weights=[wm])(o, s[:, :1])
parts = [CPGRBFNetwork(rbf, wb[c], phase, module_weights=[wm[c]])(o[c], s[c, :1])
         for c in CHUNKS]
res["network_batched"] = bool(np.array_equal(np.concatenate(parts), whole))

# DIL: 60 ticks of predictions and measurements
pred = rng.normal(0, 0.3, (60, 7, 18))
meas = pred + rng.normal(0, 0.02, (60, 7, 18))
def dil_run(rows):
    d = DualIntegralLearner(rows.stop - rows.start, 0.1, DILConfig())
    return np.array([d.step(pred[k, rows], meas[k, rows]).copy() for k in range(60)])
res["dil"] = bool(np.array_equal(np.concatenate([dil_run(c) for c in CHUNKS], axis=1),
                                 dil_run(slice(0, 7))))

# whole learning rollouts of the walk task (1.5 s), chunks of 1 and 2
task = dataclasses.replace(get_task("walk"), duration_s=1.5)
engine = MujocoBatchEngine(task, WeightSet.zeros(), sim=SimulationConfig(n_threads=1))
params = rng.normal(0, 0.05, (3, 60))
def rollouts(p):
    r = engine.evaluate(p, np.random.default_rng(0))
    return {"reward": r.rewards, **{f"term.{k}": v for k, v in r.terms.items()},
            **{f"metric.{k}": v for k, v in r.metrics.items()}}
whole = rollouts(params)
parts = [rollouts(params[:1]), rollouts(params[1:])]
res["rollouts"] = {k: bool(np.array_equal(np.concatenate([p[k] for p in parts]), v,
                                          equal_nan=True)) for k, v in whole.items()}

# control: plain BLAS products of the network's shapes, chunked vs whole
a = np.exp(rng.normal(-2, 1, (7, 40)))
b = rng.normal(0, 0.1, (40, 18))
res["blas_rows_differ"] = not np.array_equal(np.concatenate([a[c] @ b for c in CHUNKS]),
                                             a @ b)
print("RESULT " + json.dumps(res))
"""


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    m = re.search(r"^flags\s*:(.*)$", text, re.M)
    return set(m.group(1).split()) if m else set()


def _runnable() -> list[str]:
    flags = _cpu_flags()
    return [c for c, need in CORETYPES.items() if need in flags or
            (need == "sse3" and "pni" in flags)]          # /proc/cpuinfo calls SSE3 "pni"


def _run(coretype: str) -> tuple[str, dict]:
    env = {**os.environ, "OPENBLAS_CORETYPE": coretype, "OPENBLAS_VERBOSE": "2",
           "OPENBLAS_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    env.pop("OPENBLAS_L2_SIZE", None)
    proc = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=900)      # failsafe; about 10 s idle
    assert proc.returncode == 0, f"{coretype}: {proc.stderr[-2000:]}"
    core = re.search(r"Core: (\w+)", proc.stdout + proc.stderr)
    line = next(s for s in proc.stdout.splitlines() if s.startswith("RESULT "))
    return (core.group(1) if core else "?"), json.loads(line[len("RESULT "):])


@pytest.fixture(scope="module")
def results() -> dict[str, tuple[str, dict]]:
    names = _runnable()
    if len(names) < 4:
        pytest.skip(f"this CPU runs only {names} of OpenBLAS's kernels {list(CORETYPES)}")
    return {c: _run(c) for c in names}


def test_kernels_really_differ(results):
    """The premise: four distinct kernels ran, and BLAS's own rows change with the chunking
    under at least one of them (else this test could not tell a fix from luck)."""
    cores = {core for core, _ in results.values()}
    assert len(cores) >= 4, results
    assert any(r["blas_rows_differ"] for _, r in results.values()), results


@pytest.mark.parametrize("coretype", list(CORETYPES))
def test_rows_do_not_depend_on_the_batch_under_each_kernel(results, coretype):
    core, r = results[coretype]
    assert r["network_shared"] and r["network_batched"], (core, r)
    assert r["dil"], (core, r)
    different = [k for k, same in r["rollouts"].items() if not same]
    assert not different, (core, different)
    assert len(r["rollouts"]) > 10          # rewards, every term and every metric compared
