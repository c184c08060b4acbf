"""Modules switched on and off while the robot runs (issue 19): the switch gates only the
switched module's signal, and the other module (steering) keeps working."""

from __future__ import annotations

import numpy as np

from locoadapt.cli import main
from locoadapt.experiments import module_switch as ms


def test_a_switch_gates_only_the_switched_signal_and_steering_keeps_working():
    """The study as ``locoadapt study modules`` runs it (10 trials of 14 s, switched at 6 s;
    the README also reports other switch times, where removing climbing at 3 s, mid-climb,
    does disturb steering)."""
    cfg = ms.ModuleSwitchConfig()
    result = ms.run(cfg)
    runs = result["runs"]
    t = runs["both on"]["time_s"]
    before, after = t < cfg.switch_s - 1e-9, t > cfg.switch_s + 0.1
    ref, off, on = runs["both on"], runs["climb off at T"], runs["climb on at T"]
    # the same seeds: until the switch, "off at T" is the reference tick by tick
    np.testing.assert_array_equal(off["heading_error_rad"][before],
                                  ref["heading_error_rad"][before])
    assert np.all(off["switched_signal"][after] == 0.0)
    assert np.all(on["switched_signal"][before] == 0.0) and on["switched_signal"][after].max() > 0.5
    assert ref["switched_signal"][after].max() > 0.5      # the plate is seen: climbing acts
    # steering's heading error and the speed stay within the reference's trial spread
    assert result["all_within_spread"], ms.render(result)


def test_within_spread_can_fail():
    ref = np.array([0.10, 0.12, 0.08, 0.11])
    assert ms.within_spread(ref, ref)["within_spread"]
    shifted = ms.within_spread(ref, ref + 3 * ref.std())
    assert not shifted["within_spread"]
    assert np.isclose(shifted["paired_difference_mean"], 3 * ref.std())
    assert np.isclose(shifted["paired_difference_std"], 0.0)


def test_study_modules_command(tmp_path, capsys):
    out = tmp_path / "modules"
    assert main(["study", "modules", "--trials", "2", "--seconds", "8", "--switch-s", "2.5",
                 "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"modules.json", "modules.md", "modules.png"}
    assert "climb off at T" in capsys.readouterr().out
