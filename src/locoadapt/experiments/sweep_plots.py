"""Figures of a sweep: each metric against each swept parameter (matplotlib, Agg backend).

One PNG per swept parameter, ``plots/PARAM.png``: a panel per metric (course sweeps: the
whole-course metrics, ``course.*``; the per-phase ones are in the table), mean +- std over
the ok trials at each value, one line per combination of the other swept parameters (all
trials pooled when there are more than :data:`MAX_LINES` combinations).

A metric whose every value is 0 or 1 (``course.completed``) is a fraction: its points are
the fraction of trials with its Wilson 95% interval (:func:`wilson_interval`), which stays
within [0, 1], not mean +- std. A value of the swept parameter where no ok trial has a
finite value of a metric (``time_to_finish_s`` where no trial finished) is marked with an
x on the panel's bottom edge and counted in its title, not dropped silently.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from locoadapt.experiments.sweep_jobs import FIXED_COLUMNS, OK  # noqa: E402
from locoadapt.io import save_figure  # noqa: E402

MAX_LINES = 6
PANEL_COLUMNS = 4


def _label(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


WILSON_Z = 1.959963984540054
"""The normal quantile of a two-sided 95% interval."""


def wilson_interval(k: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval of a fraction ``k`` of ``n`` (Wilson 1927): within [0, 1],
    and not empty at 0 or n, where the normal approximation collapses to a point."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _is_fraction(values: np.ndarray) -> bool:
    v = values[np.isfinite(values)]
    return v.size > 0 and bool(np.all((v == 0) | (v == 1)))


def plotted_metrics(kind: str, columns: Sequence[str], params: Sequence[str]) -> list[str]:
    metrics = [c for c in columns if c not in FIXED_COLUMNS and c not in params]
    return [m for m in metrics if m.startswith("course.")] if kind == "course" else metrics


def sweep_figures(out_dir: Path, spec, columns: Sequence[str],
                  rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Write ``out_dir/PARAM.png`` for every swept parameter of ``spec`` (a
    :class:`~locoadapt.experiments.sweep.SweepSpec`); returns the paths."""
    params = spec.param_names()
    metrics = plotted_metrics(spec.kind, columns, params)
    ok = [r for r in rows if r["status"] == OK]
    metrics = [m for m in metrics                      # no empty panels
               if np.isfinite(np.array([r.get(m, np.nan) for r in ok], dtype=float)).any()]
    swept = spec.swept()
    if not ok or not metrics or not swept:
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for x in swept:
        others = [s for s in swept if s != x]
        keys = list(dict.fromkeys(tuple(r[o] for o in others) for r in ok))
        pooled = len(keys) > MAX_LINES
        if pooled:
            keys = [()]
        values = list(dict.fromkeys(r[x] for r in ok))
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        values = sorted(values) if numeric else values
        pos = {v: (float(v) if numeric else i) for i, v in enumerate(values)}
        ncols = min(PANEL_COLUMNS, len(metrics))
        nrows = math.ceil(len(metrics) / ncols)
        fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 2.6 * nrows),
                                 squeeze=False)
        for ax, m in zip(axes.flat, metrics, strict=False):
            fraction = _is_fraction(np.array([r.get(m, np.nan) for r in ok], dtype=float))
            missing = []
            for li, key in enumerate(keys):
                sel = ok if pooled else [r for r in ok if tuple(r[o] for o in others) == key]
                xs, mean, lo, hi = [], [], [], []
                for v in values:
                    y = np.array([r.get(m, np.nan) for r in sel if r[x] == v], dtype=float)
                    y = y[np.isfinite(y)]
                    if not y.size:
                        if any(r[x] == v for r in sel):
                            missing.append((pos[v], li))
                        continue
                    xs.append(pos[v])
                    mean.append(y.mean())
                    a, b = (wilson_interval(int(y.sum()), y.size) if fraction
                            else (y.mean() - y.std(), y.mean() + y.std()))
                    lo.append(y.mean() - a)
                    hi.append(b - y.mean())
                label = ("all" if pooled else
                         ", ".join(f"{o}={_label(k)}" for o, k in zip(others, key, strict=True)))
                ax.errorbar(xs, mean, yerr=[lo, hi], marker="o", ms=3, capsize=2, lw=1,
                            color=f"C{li}", label=label or None)
            for xm, li in missing:
                ax.plot([xm], [0.0], marker="x", ms=6, color=f"C{li}", clip_on=False,
                        transform=ax.get_xaxis_transform())
            title = m + (" (fraction, Wilson 95%)" if fraction else "")
            if missing:
                title += f"\nx: {len(missing)} point(s) without a finite value"
            ax.set_title(title, fontsize=8)
            ax.tick_params(labelsize=7)
            if not numeric:
                ax.set_xticks(range(len(values)), [_label(v) for v in values])
        for ax in list(axes.flat)[len(metrics):]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel(x, fontsize=8)
        fig.suptitle(f"{spec.kind} sweep: metrics against {x} (mean +- std over trials; "
                     f"fractions: Wilson 95%)", fontsize=10)
        fig.tight_layout()
        handles, labels = axes.flat[0].get_legend_handles_labels()
        if labels:
            fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                       ncol=min(len(labels), 4), fontsize=8, frameon=False)
        path = out_dir / f"{x}.png"
        save_figure(fig, path, dpi=80, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
