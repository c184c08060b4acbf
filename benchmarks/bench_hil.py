"""Hardware in the loop: the DIL controller walking MORF through the real dynamixel_sdk and
the MuJoCo-backed bus emulator, against the same controller in the plain simulation
(issue 11: walking speed within 20%, the DIL adapting). Real time: about 65 s.

Run: ``PYTHONPATH=src python benchmarks/bench_hil.py``.
"""

from __future__ import annotations

from locoadapt.experiments.hil import hil_vs_sim


def run(seconds: float = 30.0) -> dict:
    return hil_vs_sim(seconds)


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k:24s} {v:.4g}" if isinstance(v, float) else f"{k:24s} {v}")
