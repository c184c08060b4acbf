"""The phase clock of ``reproduce``'s "where the time goes" (issue 16): a phase that
waits keeps no core busy, one that computes on one thread keeps one busy, and the
rendered table adds up."""

import time

import pytest

from locoadapt.experiments.phases import PhaseClock, render


def _spin(cpu_seconds: float) -> None:
    """Compute on this thread until it has used ``cpu_seconds`` of CPU (however long that
    takes on a loaded machine)."""
    end = time.thread_time() + cpu_seconds
    x = 0
    while time.thread_time() < end:
        x += 1


def test_waiting_and_computing_phases():
    clock = PhaseClock(cores=2)
    with clock.phase("wait"):
        time.sleep(0.3)
    with clock.phase("compute"):
        _spin(0.2)
    wait, compute = clock.phases
    assert wait["phase"] == "wait" and wait["wall_s"] >= 0.3 and wait["cpu_s"] < 0.05
    assert compute["cpu_s"] >= 0.2 - 0.01
    # one thread computing keeps at most one core busy (a loaded machine gives it less)
    assert 0 < compute["cores_busy"] <= 1.05
    assert compute["cores_busy"] == pytest.approx(compute["cpu_s"] / compute["wall_s"])
    timing = clock.to_json()
    assert timing["wall_s"] == pytest.approx(wait["wall_s"] + compute["wall_s"])
    lines = render(timing)
    assert lines[0] == "## Where the time goes"
    rows = [ln for ln in lines if ln.startswith("| wait") or ln.startswith("| compute")]
    assert len(rows) == 2
    shares = [float(r.split("|")[3].strip().rstrip("%")) for r in rows]
    assert sum(shares) == pytest.approx(100, abs=1)


def test_a_phase_that_raises_is_still_recorded():
    clock = PhaseClock()
    with pytest.raises(KeyError), clock.phase("fails"):
        raise KeyError("x")
    assert [p["phase"] for p in clock.phases] == ["fails"]
    assert render({"cores": 1, "phases": []}) == []
