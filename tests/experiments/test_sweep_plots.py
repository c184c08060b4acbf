"""The sweep figures: fractions get intervals within [0, 1], a value without any finite trial
is marked and counted instead of dropped; the course figures' section labels do not print
over each other."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from locoadapt.experiments.plots_course import LABEL_MIN_GAP, label_sections  # noqa: E402
from locoadapt.experiments.sweep import SweepSpec  # noqa: E402
from locoadapt.experiments.sweep_plots import sweep_figures, wilson_interval  # noqa: E402


@pytest.mark.parametrize("k, n, lo, hi", [
    (0, 4, 0.0, 0.4899), (4, 4, 0.5101, 1.0), (2, 4, 0.1500, 0.8500), (7, 10, 0.3968, 0.8922),
])
def test_wilson_interval_matches_the_published_values(k, n, lo, hi):
    # by hand: at k = 0 the upper end is z^2 / (n + z^2), at k = n the lower is n / (n + z^2);
    # 2/4 and 7/10 from the closed form, z = 1.96
    a, b = wilson_interval(k, n)
    assert (a, b) == pytest.approx((lo, hi), abs=1e-4)
    assert 0.0 <= a <= k / n <= b <= 1.0


def test_wilson_interval_of_no_trials_is_undefined():
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def _rows():
    rows = []
    for f in (0.3, 1.0, 1.6):
        for trial in range(4):
            done = f < 1.5 and trial < (1 if f == 0.3 else 4)   # 1/4, 4/4, 0/4 completed
            rows.append({"point": 0, "trial": trial, "status": "ok", "reason": "",
                         "frequency_hz": f, "course.completed": float(done),
                         "course.time_to_finish_s": 100.0 + trial if done else math.nan})
    return rows


SPEC = SweepSpec(kind="course", trials=4, grid={"frequency_hz": [0.3, 1.0, 1.6]})
COLUMNS = ["point", "trial", "status", "reason", "frequency_hz", "course.completed",
           "course.time_to_finish_s"]


def _figure_axes(tmp_path, monkeypatch, rows) -> tuple[list, dict]:
    """The sweep figure of ``rows`` (written to ``tmp_path``): its paths and its visible
    panels by metric."""
    captured = {}
    real_save = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        captured["fig"] = fig
        return real_save(fig, *args, **kwargs)

    monkeypatch.setattr(plt.Figure, "savefig", keep)
    paths = sweep_figures(tmp_path, SPEC, COLUMNS, rows)
    axes = {ax.get_title().split("\n")[0].split(" (")[0]: ax
            for ax in captured["fig"].axes if ax.get_visible()}
    return paths, axes


def test_sweep_figure_bounds_fractions_and_marks_missing_points(tmp_path, monkeypatch):
    (path,), axes = _figure_axes(tmp_path, monkeypatch, _rows())
    assert path.exists() and path.name == "frequency_hz.png"
    done = axes["course.completed"]
    assert "Wilson" in done.get_title()
    for coll in done.collections:             # the error bars' segments
        for seg in coll.get_segments():
            assert seg[:, 1].min() >= 0.0 and seg[:, 1].max() <= 1.0, seg
    finish = axes["course.time_to_finish_s"]
    assert "1 point(s) without a finite value" in finish.get_title()
    marks = [ln for ln in finish.lines if ln.get_marker() == "x"]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [1.6]


def test_close_section_labels_move_to_other_rows():
    fig, ax = plt.subplots()
    try:
        names = ["straight", "wall", "turn left", "turn right", "steps"]
        xs = [0.0, 100.0, 100.5, 101.0, 200.0]
        rows = label_sections(ax, xs, names, span=300.0)
        assert rows == [0, 0, 1, 2, 0]
        placed = {(t.get_position()[0], t.get_position()[1]) for t in ax.texts}
        assert len(placed) == len(names)           # no two labels at one place
        # labels far enough apart share the top row
        assert label_sections(ax, [0.0, LABEL_MIN_GAP * 300.0], ["a", "b"], 300.0) == [0, 0]
    finally:
        plt.close(fig)


def test_plotted_points_are_the_summary_tables_means(tmp_path, monkeypatch):
    """Each plotted point is the mean over the configuration's ok trials with a finite
    value, as ``summary.csv`` computes it (``SweepLog.write_summary``): 1/4, 4/4 and 0/4
    completed; finish times 100 s (one trial) and 101.5 s (four), none at 1.6 Hz."""
    rows = _rows()
    _, axes = _figure_axes(tmp_path, monkeypatch, rows)
    for metric in ("course.completed", "course.time_to_finish_s"):
        (bars,) = axes[metric].containers
        line = bars.lines[0]
        plotted = dict(zip(line.get_xdata(), line.get_ydata(), strict=True))
        table = {}
        for f in (0.3, 1.0, 1.6):
            v = [r[metric] for r in rows if r["frequency_hz"] == f and math.isfinite(r[metric])]
            if v:
                table[f] = sum(v) / len(v)
        assert plotted == pytest.approx(table), metric
    assert axes["course.completed"].containers[0].lines[0].get_ydata().tolist() == [
        0.25, 1.0, 0.0]
