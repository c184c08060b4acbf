"""The paper's future work as studies (issue 18): the rise of the frequency (fixed beta, the
"boost" beta rule, the AFO baseline) and learning with other optimizers or with the DIL.

The studies, each one command (sizes are options; the defaults are the paper protocol):

- ``rise``: one straight, batched trials of each controller in ``RISE_CONTROLLERS`` from
  0.30 Hz; per controller the settled frequency (mean of the last 10 s) and its std, the
  rise time (from when on the frequency stays within 5 % of settled), the peak, the
  filtered error and the tracking error over the last 10 s. Writes ``rise.csv``,
  ``rise.json`` and ``rise.png`` (frequency against time, trial 0 of each).
- ``learning``: ``learn`` runs of one task for each variant in ``LEARNING_VARIANTS``
  (PI^BB at fixed 0.30 Hz, CMA-ES at fixed 0.30 Hz, PI^BB with the DIL), the same seeds,
  runs, iterations and rollouts; per variant the final reward (the learner's 4-episode
  evaluation of every run's final mean), iterations to 90 % of the final reward, wall
  time, and a paired Wilcoxon signed-rank test of each variant against PI^BB/fixed over
  the runs (the same seeds pair them). With 5 runs the smallest two-sided p of that test
  is 2/2^5 = 0.0625: n = 5 can show a consistent direction, not a significance at 5 %.
  Each variant's kept weights are evaluated like ``locoadapt evaluate`` (10 seeded
  rollouts at 0.30 Hz; ``evaluation.json`` in its folder). ``--base`` naming a walk study
  makes each variant a whole pipeline (steer or climb from that variant's own walk).
  Writes ``learning.csv``, ``learning.json``, ``learning.md``, ``learning.png`` (curves
  side by side) and each run's own folder (``learn-OPTIMIZER-ADAPTATION``; a killed study
  resumes).
- ``combine``: per variant, the walk's base and each module study's module in one
  weights file (``VARIANT/combined.json``) for ``reproduce --weights``.

The course comparison of the adaptive controllers is
:mod:`locoadapt.experiments.adaptive_course` (``study course``).

Run::

    locoadapt study rise --out runs/fw-rise --seconds 120
    locoadapt study learning --task walk --out runs/fw-walk
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.errors import UserError
from locoadapt.experiments.course import AFOSpec, ControllerSpec, CourseConfig, run_course
from locoadapt.experiments.learn import LearnConfig, run_learning
from locoadapt.io import atomic_path, save_json_atomic, write_text_atomic
from locoadapt.learn.checkpoint import has_checkpoint
from locoadapt.learn.weights import WeightSet, load_shipped
from locoadapt.tasks.course import CourseLayout, Section

RISE_CONTROLLERS: Mapping[str, ControllerSpec] = {
    "DIL": ControllerSpec(adaptive=True, frequency_hz=0.30),
    "DIL boost": ControllerSpec(adaptive=True, frequency_hz=0.30, beta_rule="boost"),
    "AFO": AFOSpec(frequency_hz=0.30),
}
"""The controllers of the rise study, all started at 0.30 Hz."""

LEARNING_VARIANTS: Sequence[tuple[str, str]] = (
    ("pibb", "fixed"), ("cmaes", "fixed"), ("pibb", "dil"))
"""(optimizer, frequency adaptation) of the learning study; the first is the reference."""

SETTLED_WINDOW_S = 10.0
"""The settled frequency is the mean over the last 10 s of the straight."""
RISE_BAND = 0.05
"""Rise time: from when on the frequency stays within 5 % of its settled value."""


def straight_layout(seconds: float, speed_bound_mps: float = 0.6) -> CourseLayout:
    """A straight no trial can finish in ``seconds`` (length ``speed_bound_mps x
    seconds + 5`` m)."""
    length_m = speed_bound_mps * seconds + 5.0
    return CourseLayout(waypoints=((0.0, 0.0), (length_m, 0.0)),
                        sections=(Section("straight", 0.0, length_m),), slow_zones=(),
                        max_time_s=seconds)


def rise_metrics(time_s: np.ndarray, frequency_hz: np.ndarray) -> dict[str, float]:
    """Settled frequency (mean over the last :data:`SETTLED_WINDOW_S`), its std, the rise
    time (s; NaN if it never stays within :data:`RISE_BAND` before the window) and the
    peak frequency, of one trial."""
    window = time_s > time_s[-1] - SETTLED_WINDOW_S
    settled = float(frequency_hz[window].mean())
    outside = np.flatnonzero(np.abs(frequency_hz - settled) > RISE_BAND * settled)
    rise = 0.0 if outside.size == 0 else float(time_s[outside[-1]] + (time_s[1] - time_s[0]))
    if rise >= time_s[-1] - SETTLED_WINDOW_S:
        rise = float("nan")
    return {"settled_hz": settled, "settled_std_hz": float(frequency_hz[window].std()),
            "rise_time_s": rise, "peak_hz": float(frequency_hz.max())}


def rise_study(out: Path, seconds: float = 120.0, trials: int = 1, threads: int = 0,
               weights: WeightSet | None = None, boost_gains: Sequence[float] = ()
               ) -> list[dict[str, Any]]:
    """Run the rise study into ``out`` (see the module docstring); returns its rows.
    ``boost_gains``: the boost rule also with these gains k (a row each, "DIL boost kK")."""
    if not seconds > SETTLED_WINDOW_S + 1.0:
        raise UserError(f"--seconds: expected more than {SETTLED_WINDOW_S + 1:g} s, got {seconds}")
    weights = weights or load_shipped()
    layout = straight_layout(seconds)
    controllers = dict(RISE_CONTROLLERS)
    for k in boost_gains:
        spec = ControllerSpec(adaptive=True, frequency_hz=0.30, beta_rule="boost",
                              beta_rule_gain=float(k))
        controllers[spec.label] = spec
    rows, curves = [], {}
    for label, spec in controllers.items():
        run = run_course(CourseConfig(controller=spec, trials=trials, threads=threads),
                         weights, layout, progress=False)
        t = run["time_s"]
        window = t[0] > t[0, -1] - SETTLED_WINDOW_S
        for i in range(trials):
            row = {"controller": label, "trial": i,
                   **rise_metrics(t[i], run["frequency_hz"][i]),
                   "filtered_error": float(run["filtered_error"][i, window].mean()),
                   "tracking_error": float(run["tracking_error"][i, window].mean()),
                   "progress_m": float(run["progress_m"][i, -1])}
            rows.append(row)
        curves[label] = (t[0], run["frequency_hz"][0])
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(out / "rise.csv", rows)
    save_json_atomic(out / "rise.json", {"seconds": seconds, "trials": trials,
                                         "rows": json_rows(rows)})
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for label, (t, f) in curves.items():
        ax.plot(t, f, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CPG frequency (Hz)")
    ax.set_title("rise from 0.30 Hz on a straight (trial 0)")
    ax.legend()
    fig.tight_layout()
    with atomic_path(out / "rise.png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return rows


def iterations_to_fraction(curve: np.ndarray, fraction: float = 0.9) -> int:
    """First iteration at which ``curve`` covers ``fraction`` of its rise from the first
    to the last value (the last iteration if it never does before; 0 for a curve that
    ends at or below its start, which has no rise to cover)."""
    start, final = curve[0], curve[-1]
    hit = np.flatnonzero(curve - start >= fraction * (final - start))
    return int(hit[0]) if hit.size else len(curve) - 1


def paired_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of paired samples (NaN for fewer than 2 pairs or
    no difference at all)."""
    from scipy.stats import wilcoxon

    d = np.asarray(a) - np.asarray(b)
    if d.size < 2 or np.all(d == 0):
        return float("nan")
    return float(wilcoxon(a, b).pvalue)


def variant_name(optimizer: str, adaptation: str) -> str:
    """``pibb-fixed``: a learning variant's name (``--variants``) and folder suffix."""
    return f"{optimizer}-{adaptation}"


VARIANT_NAMES = tuple(variant_name(o, a) for o, a in LEARNING_VARIANTS)


def parse_variants(text: str | None) -> tuple[tuple[str, str], ...]:
    """``--variants pibb-fixed,pibb-dil`` -> the variants in :data:`LEARNING_VARIANTS`'s
    order (None: all); :class:`UserError` naming an unknown one."""
    if text is None:
        return tuple(LEARNING_VARIANTS)
    names = [x.strip() for x in text.split(",") if x.strip()]
    unknown = [x for x in names if x not in VARIANT_NAMES]
    if unknown or not names:
        raise UserError(f"--variants: expected a comma-separated subset of "
                        f"{', '.join(VARIANT_NAMES)}, got {text!r}")
    return tuple(v for v in LEARNING_VARIANTS if variant_name(*v) in names)


def variant_bases(base: str | None, variants: Sequence[tuple[str, str]]
                  ) -> dict[tuple[str, str], str | None]:
    """The frozen base of each variant: ``base`` itself (a weights file or a learn run),
    or, when ``base`` is the folder of a walk learning study, each variant's own walk
    (``BASE/learn-VARIANT``): the variants are then whole pipelines (walk, then the module,
    each with that optimizer and frequency adaptation). :class:`UserError` when a study
    folder lacks a variant's walk."""
    if base is None:
        return {v: None for v in variants}
    root = Path(base)
    own = {v: root / f"learn-{variant_name(*v)}" for v in variants}
    if not (root.is_dir() and any(f.is_dir() for f in root.glob("learn-*-*"))):
        return {v: base for v in variants}
    missing = [str(f / "weights.json") for f in own.values() if not (f / "weights.json").exists()]
    if missing:
        raise UserError(f"--base {base}: a learning study's folder, but it has no "
                        f"{', '.join(missing)} (learn that variant's walk first)")
    return {v: str(f) for v, f in own.items()}


EVALUATION_ROLLOUTS = 10
"""Each variant's final weights are evaluated like ``locoadapt evaluate`` (10 seeded
rollouts at the learning frequency 0.30 Hz, with and without the task's module)."""


def evaluate_variant(folder: Path, task: str, threads: int = 0,
                     rollouts: int = EVALUATION_ROLLOUTS) -> dict[str, Any]:
    """``locoadapt evaluate TASK --weights FOLDER --rollouts ROLLOUTS`` (seed 0), kept as
    ``FOLDER/evaluation.json`` (reused when present with as many rollouts)."""
    from locoadapt.experiments.evaluate import EvaluateConfig, evaluate
    from locoadapt.learn.weights import load_weights

    path = folder / "evaluation.json"
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("n") == rollouts:
            return saved
    rep = evaluate(EvaluateConfig(task=task, rollouts=rollouts, threads=threads),
                   load_weights(folder))
    save_json_atomic(path, rep)
    return rep


def evaluation_columns(rep: Mapping[str, Any]) -> dict[str, Any]:
    """The study table's evaluation columns: reward, speed, tracking error and the task's
    success measures (mean and std over the rollouts, with the modules on)."""
    out = {}
    for key in ("reward", "speed_mps", "tracking_error", *rep["with"].get("success_measures", ())):
        stat = rep["with"][key]
        out[f"eval_{key}_mean"], out[f"eval_{key}_std"] = stat["mean"], stat["std"]
    out["eval_fell"] = rep["with"]["fell"]
    out["eval_n"] = rep["n"]
    return out


def learning_study(out: Path, task: str = "walk", runs: int = 5, iterations: int = 100,
                   rollouts: int = 8, seed: int = 0, base: str | None = None,
                   threads: int = 0, variants: Sequence[tuple[str, str]] | None = None,
                   evaluate: bool = True, eval_rollouts: int = EVALUATION_ROLLOUTS
                   ) -> list[dict[str, Any]]:
    """Run the learning study into ``out`` (see the module docstring); returns its rows.
    ``base``: see :func:`variant_bases`; ``variants`` (default all); ``evaluate``: each
    variant's final weights also through :func:`evaluate_variant`."""
    variants = tuple(variants or LEARNING_VARIANTS)
    bases = variant_bases(base, variants)
    per_variant = {}
    for optimizer, adaptation in variants:
        cfg = LearnConfig(task=task, iterations=iterations, rollouts=rollouts, runs=runs,
                          seed=seed, base=bases[(optimizer, adaptation)], optimizer=optimizer,
                          frequency_adaptation=adaptation)
        folder = out / f"learn-{variant_name(optimizer, adaptation)}"
        resume = has_checkpoint(folder)
        t0 = time.perf_counter()
        if not (resume and (folder / "weights.json").exists()):
            run_learning(cfg, folder, threads=threads, resume=resume, progress=False,
                         plots=False)
        wall = time.perf_counter() - t0
        timing = folder / "timing.json"       # the learn run's own (also when done before)
        if timing.exists():
            wall = float(json.loads(timing.read_text())["wall_s_this_session"])
        meta = json.loads((folder / "weights.json").read_text())
        progress = list(csv.DictReader(io.StringIO((folder / "progress.csv").read_text())))
        curves = np.zeros((runs, iterations))
        for row in progress:
            curves[int(row["run"]), int(row["iteration"])] = float(row["reward_mean"])
        ev = (evaluation_columns(evaluate_variant(folder, task, threads, eval_rollouts))
              if evaluate else {})
        per_variant[(optimizer, adaptation)] = (
            np.asarray(meta["final_reward_per_run"]), curves, wall, ev)
    ref = per_variant.get(LEARNING_VARIANTS[0])
    rows = []
    for (optimizer, adaptation), (final, curves, wall, ev) in per_variant.items():
        its = [iterations_to_fraction(c) for c in curves]
        rows.append({"optimizer": optimizer, "frequency_adaptation": adaptation,
                     "runs": runs, "iterations": iterations, "rollouts": rollouts,
                     "base": bases[(optimizer, adaptation)],
                     "final_reward_mean": float(final.mean()),
                     "final_reward_std": float(final.std()),
                     "iterations_to_90_mean": float(np.mean(its)),
                     "iterations_to_90_std": float(np.std(its)),
                     "learning_wall_s": wall,
                     "paired_p_vs_pibb_fixed": paired_p(final, ref[0])
                     if ref is not None and (optimizer, adaptation) != LEARNING_VARIANTS[0]
                     else float("nan"), **ev})
    _write_csv(out / "learning.csv", rows)
    save_json_atomic(out / "learning.json", {"task": task, "seed": seed, "rows": json_rows(rows)})
    write_text_atomic(out / "learning.md", learning_table(task, rows))
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(per_variant), figsize=(4 * len(per_variant), 3.2),
                             sharey=True, squeeze=False)
    for ax, ((optimizer, adaptation), (_, curves, _, _)) in zip(axes[0], per_variant.items(),
                                                               strict=True):
        it = np.arange(iterations)
        m, s = curves.mean(axis=0), curves.std(axis=0)
        ax.plot(it, m)
        ax.fill_between(it, m - s, m + s, alpha=0.3)
        ax.set_title(f"{optimizer} / {adaptation}")
        ax.set_xlabel("iteration")
    axes[0][0].set_ylabel(f"{task} reward (mean over rollouts)")
    fig.tight_layout()
    with atomic_path(out / "learning.png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return rows


def _pm(row: Mapping[str, Any], key: str, digits: int = 3) -> str:
    m, sd = row.get(f"{key}_mean"), row.get(f"{key}_std")
    if m is None or not np.isfinite(m):
        return "-"
    return f"{m:.{digits}g} +- {sd:.2g}"


def learning_table(task: str, rows: Sequence[Mapping[str, Any]]) -> str:
    """learning.md: one row per variant (mean +- std over the runs; the evaluation's over
    its rollouts), the paired p against PI^BB/fixed."""
    ev = sorted({k[len("eval_"):-len("_mean")] for r in rows for k in r
                 if k.startswith("eval_") and k.endswith("_mean")},
                key=lambda k: (k != "reward", k != "speed_mps", k))
    head = ["variant", "final reward", "iterations to 90 %", "p vs pibb/fixed (Wilcoxon)",
            *[f"evaluation: {k}" for k in ev], "learning wall (s)"]
    lines = [f"# Learning {task}: {rows[0]['runs']} runs x {rows[0]['iterations']} iterations x "
             f"{rows[0]['rollouts']} rollouts per variant", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        p = r["paired_p_vs_pibb_fixed"]
        cells = [variant_name(r["optimizer"], r["frequency_adaptation"]),
                 _pm(r, "final_reward"), _pm(r, "iterations_to_90"),
                 "-" if p is None or not np.isfinite(p) else f"{p:.3g}",
                 *[_pm(r, f"eval_{k}") for k in ev], f"{r['learning_wall_s']:.0f}"]
        lines.append("| " + " | ".join(cells) + " |")
    runs, n_eval = rows[0]["runs"], rows[0].get("eval_n", "-")
    lines += ["", f"With {runs} paired runs the smallest two-sided p of the signed-rank test "
              f"is {2 / 2 ** runs:.3g}. Evaluation: {n_eval} seeded rollouts at 0.30 Hz with "
              f"the task's modules; wall: the learn run's own (timing.json), on whatever "
              f"else the machine was doing then."]
    return "\n".join(lines) + "\n"


def combinable(walk: Path, modules: Sequence[Path]) -> dict[str, list[Path]]:
    """Variant name -> its learn folders (walk first, then each of ``modules``), for every
    variant that has weights in the walk study ``walk`` and in every module study;
    :class:`UserError` when no variant has."""
    found = {}
    for optimizer, adaptation in LEARNING_VARIANTS:
        name = variant_name(optimizer, adaptation)
        folders = [Path(p) / f"learn-{name}" for p in (walk, *modules)]
        if all((f / "weights.json").is_file() for f in folders):
            found[name] = folders
    if not found:
        raise UserError(f"study combine: no learning variant ({', '.join(VARIANT_NAMES)}) has "
                        f"weights.json in {walk} and in " + ", ".join(str(m) for m in modules)
                        + " (folders learn-VARIANT of `study learning`)")
    return found


def combine_study(walk: Path, modules: Sequence[Path], out: Path) -> dict[str, Path]:
    """Per variant of :func:`combinable`: ``OUT/VARIANT/combined.json``, the base from that
    variant's walk and each module from that variant's module run (as ``make weights``
    ships them), for ``course --weights``, ``reproduce --weights`` and ``study course
    --weights``. Returns variant -> file."""
    from locoadapt.learn.weights import load_weights, merge_learned
    from locoadapt.tasks import get_task

    made = {}
    for name, folders in combinable(walk, modules).items():
        learned = []
        for f in folders[1:]:
            cfg = json.loads((f / "config.json").read_text())
            learned.append((get_task(cfg["task"]).learns, load_weights(f)))
        combined = merge_learned(load_weights(folders[0]), learned)
        combined.meta = {**combined.meta, "task": "combined",
                         "created_by": f"locoadapt study combine ({name}: "
                                       + ", ".join(str(f) for f in folders) + ")"}
        (out / name).mkdir(parents=True, exist_ok=True)
        made[name] = combined.save(out / name / "combined.json")
    return made


def json_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows for JSON: NaN (not computable: no rise within the run, no pair) as null."""
    return [{k: None if isinstance(v, float) and not np.isfinite(v) else v
             for k, v in row.items()} for row in rows]


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(path, buf.getvalue())
