"""Course figures: Fig. 3C/D (tracking error and frequency over time) and Fig. 4 bars."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from locoadapt.io import save_figure  # noqa: E402


def _live(d) -> np.ndarray:
    """(n, T) True for the samples that belong to each trial (up to its finish)."""
    n, t_len = d["time_s"].shape
    return np.arange(t_len)[None, :] < np.asarray(d.end_tick)[:, None]


LABEL_ROWS = 3
"""Rows of section labels along a figure's top (see :func:`label_sections`)."""
LABEL_MIN_GAP = 0.025
"""Least distance between two labels in one row, as a fraction of the x span (a rotated
7 pt label is about 2% of an 8-inch figure wide)."""


def label_sections(ax, xs, names, span: float) -> list[int]:
    """Write ``names`` (rotated) at the data positions ``xs`` along the top of ``ax``. A label
    closer than :data:`LABEL_MIN_GAP` of ``span`` to the previous one of its row moves down
    to the next free row (:data:`LABEL_ROWS`; the least crowded one if none is free), so
    that short sections (turns, steps) do not print over each other. Returns the rows."""
    gap = LABEL_MIN_GAP * span
    last = [-np.inf] * LABEL_ROWS
    rows = []
    for x, name in zip(xs, names, strict=True):
        row = next((r for r in range(LABEL_ROWS) if x - last[r] >= gap),
                   int(np.argmin(last)))
        last[row] = x
        rows.append(row)
        ax.text(x, 1.0 - row / LABEL_ROWS, name, transform=ax.get_xaxis_transform(),
                fontsize=7, va="top", rotation=90)
    return rows


def frequency_error_figure(path: Path, d, layout, label: str) -> Path:
    """Mean +- std over trials of the DIL's filtered error and of the CPG frequency, over
    time, with the course sections (of trial 0) shaded. ``d``: a course run (recorded
    arrays by name, and ``end_tick``)."""
    t = d["time_s"][0]
    live = _live(d)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, key, ylabel in ((axes[0], "filtered_error", "filtered tracking error (rad)"),
                            (axes[1], "frequency_hz", "CPG frequency (Hz)")):
        v = np.where(live, d[key], np.nan)
        keep = live.any(axis=0)
        t_k, v = t[keep], v[:, keep]
        m, s = np.nanmean(v, axis=0), np.nanstd(v, axis=0)
        ax.plot(t_k, m, color="C0")
        ax.fill_between(t_k, m - s, m + s, color="C0", alpha=0.3)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    sec = d["section"][0]
    colors = plt.cm.Pastel1(np.linspace(0, 1, len(layout.sections)))
    starts, names = [], []
    for i, z in enumerate(layout.sections):
        idx = np.flatnonzero(sec == i)
        if idx.size:
            for ax in axes:
                ax.axvspan(t[idx[0]], t[idx[-1]], color=colors[i], alpha=0.5, lw=0)
            starts.append(t[idx[0]])
            names.append(z.name)
    label_sections(axes[1], starts, names, float(t[-1] - t[0]) or 1.0)
    axes[0].axhline(0.02, color="k", lw=0.8, ls="--")
    axes[0].text(t[0], 0.0205, "beta", fontsize=7)
    axes[0].set_title(f"Course, {label}: {live.shape[0]} trial(s), mean +- std until each "
                      f"finishes (Fig. 3C/D)")
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def progress_profile(d, key: str, edges_m: np.ndarray) -> np.ndarray:
    """(n_trials, n_bins) mean of ``d[key]`` per trial over the samples whose path progress
    falls in each bin of ``edges_m`` (m), up to the trial's finish; NaN where a trial never
    was in a bin."""
    n = d[key].shape[0]
    alive = _live(d)
    out = np.full((n, len(edges_m) - 1), np.nan)
    for i in range(n):
        live = alive[i]
        b = np.digitize(d["progress_m"][i, live], edges_m) - 1
        ok = (b >= 0) & (b < len(edges_m) - 1)
        sums = np.bincount(b[ok], weights=d[key][i, live][ok], minlength=len(edges_m) - 1)
        counts = np.bincount(b[ok], minlength=len(edges_m) - 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[i] = np.where(counts > 0, sums / counts, np.nan)
    return out


def frequency_by_progress_figure(path: Path, d, layout, label: str,
                                 bin_m: float = 0.1, zoom_from_m: float | None = None) -> Path:
    """CPG frequency and filtered error against the distance along the path (m), mean +- std
    over trials (each until it finishes), with the sections shaded at their true places:
    whole course on the left, the part from the wall on (``zoom_from_m``) on the right."""
    end = layout.length_m
    edges = np.arange(0.0, end + bin_m, bin_m)
    centres = 0.5 * (edges[1:] + edges[:-1])
    if zoom_from_m is None:
        zoom_from_m = max(0.0, layout.sections[1].start_m - 1.0) if len(layout.sections) > 1 \
            else 0.0
    fig, axes = plt.subplots(2, 2, figsize=(11, 5.5), sharey="row",
                             gridspec_kw={"width_ratios": (1.0, 1.6)})
    colors = plt.cm.Pastel1(np.linspace(0, 1, len(layout.sections)))
    for row, (key, ylabel) in enumerate((("frequency_hz", "CPG frequency (Hz)"),
                                         ("filtered_error", "filtered error (rad)"))):
        prof = progress_profile(d, key, edges)
        with warnings.catch_warnings():  # bins no trial reached: mean of empty slice
            warnings.simplefilter("ignore", category=RuntimeWarning)
            m, s = np.nanmean(prof, axis=0), np.nanstd(prof, axis=0)
        for col, (lo, hi) in enumerate(((0.0, end), (zoom_from_m, end))):
            ax = axes[row, col]
            starts, names = [], []
            for i, z in enumerate(layout.sections):
                a, b = max(z.start_m, lo), min(z.end_m, hi)
                if b > a:
                    ax.axvspan(a, b, color=colors[i], alpha=0.5, lw=0)
                    starts.append(a)
                    names.append(z.name)
            if row == 0 and col == 1:
                label_sections(ax, starts, names, float(hi - lo) or 1.0)
            ax.plot(centres, m, color="C0")
            ax.fill_between(centres, m - s, m + s, color="C0", alpha=0.3)
            if key == "filtered_error":
                ax.axhline(0.02, color="k", lw=0.8, ls="--")
            ax.set_xlim(lo, hi)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(ylabel)
            if row == 1:
                ax.set_xlabel("distance along the path (m)")
    fig.suptitle(f"Course, {label}: {d['time_s'].shape[0]} trial(s), mean +- std over trials by "
                 f"position on the course (beta dashed)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


FIG4 = (("cost_of_transport", "CoT"), ("tracking_error_delayed", "tracking error (rad)"),
        ("heading_error", "heading error (rad)"), ("roll", "|roll| (rad)"),
        ("tilt", "|tilt| (rad)"), ("slippage", "slippage"))


def fig4_bars(path: Path, summary: dict[str, dict], phases: dict[str, str] | None = None
              ) -> Path:
    """The bar charts of Fig. 4, mean +- std over trials per controller, each metric on
    the phase of the course its claim is judged on (``phases``: metric -> phase, default
    the whole course)."""
    phases = phases or {}
    labels = list(summary)
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.5))
    for ax, (key, title) in zip(axes.ravel(), FIG4, strict=True):
        phase = phases.get(key, "course")
        m = [summary[lab][phase][key]["mean"] or 0.0 for lab in labels]
        s = [summary[lab][phase][key]["std"] or 0.0 for lab in labels]
        ax.bar(labels, m, yerr=s, color=["C0", "C1", "C3"][: len(labels)], capsize=4)
        ax.set_title(f"{title}, {phase}", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Fig. 4: fixed 0.30 Hz, DIL, fixed 1.6 Hz")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path
