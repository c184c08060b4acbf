"""Course figures: Fig. 3C/D (tracking error and frequency over time) and Fig. 4 bars."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def frequency_error_figure(path: Path, d: dict, layout, label: str) -> Path:
    """Mean +- std over trials of the DIL's filtered error minus beta and of the CPG
    frequency, over time, with the course sections (of trial 0) shaded."""
    t = d["time_s"][0]
    # a trial counts until it finishes (later samples are masked)
    fin = np.where(np.isnan(d["finished_at_s"]), np.inf, d["finished_at_s"])
    live = t[None, :] <= fin[:, None]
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
    for i, z in enumerate(layout.sections):
        idx = np.flatnonzero(sec == i)
        if idx.size:
            for ax in axes:
                ax.axvspan(t[idx[0]], t[idx[-1]], color=colors[i], alpha=0.5, lw=0)
            axes[1].text(t[idx[0]], axes[1].get_ylim()[1], z.name, fontsize=7, va="top",
                         rotation=90)
    axes[0].axhline(0.02, color="k", lw=0.8, ls="--")
    axes[0].text(t[0], 0.0205, "beta", fontsize=7)
    axes[0].set_title(f"Course, {label}: {d['x'].shape[0]} trial(s), mean +- std until each "
                      f"finishes (Fig. 3C/D)")
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


FIG4 = (("cot", "CoT"), ("tracking_error", "tracking error (rad)"),
        ("heading_error", "heading error (rad)"), ("roll", "|roll| (rad)"),
        ("tilt", "|tilt| (rad)"), ("slippage", "slippage"))


def fig4_bars(path: Path, summary: dict[str, dict]) -> Path:
    """The six bar charts of Fig. 4, mean +- std over trials per controller."""
    labels = list(summary)
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.5))
    for ax, (key, title) in zip(axes.ravel(), FIG4, strict=True):
        m = [summary[lab][key]["mean"] or 0.0 for lab in labels]
        s = [summary[lab][key]["std"] or 0.0 for lab in labels]
        ax.bar(labels, m, yerr=s, color=["C0", "C1", "C3"][: len(labels)], capsize=4)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Fig. 4: fixed 0.30 Hz, DIL, fixed 1.6 Hz")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
