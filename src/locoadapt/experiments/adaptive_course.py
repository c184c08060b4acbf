"""The adaptive controllers on the course (issue 18): the DIL, the DIL with the "boost"
beta rule and the AFO baseline, each against the paper's two fixed frequencies.

``locoadapt study course`` runs the three adaptive controllers of
:data:`ADAPTIVE_CONTROLLERS` on a course with one seed, so trial i is the same robot for
every controller (the variation draw comes first), and the two fixed controllers of the
paper (or takes their trials from a finished ``reproduce`` run with the same settings,
``--fixed-from``). For each adaptive controller it reports:

- the paper's claims with that controller in the DIL's role, judged exactly as
  ``reproduce`` judges the DIL (:func:`locoadapt.experiments.reproduce.judge`: paired
  signed-rank tests, Holm within the claims, TOST for "no difference");
- the rise: from the start until the frequency stays within 5 % of its mean on the
  settled straight (:data:`RISE_BAND`), and the std of the frequency on the settled straight;
- the slow-motor zone: the delay from entering the zone until the frequency is
  :data:`DROP_FRACTION` below its mean over the 1.5 m before the zone, the drop (zone
  mean minus that mean) and the recovery (mean over the 1.5 m after the zone minus the
  zone mean);
- each alternative against the DIL: tracking error, slip distance, CoT, heading error,
  roll and tilt on every phase (Holm within each controller and phase), with TOST at the
  report's 10 % margin
  (the beta rule's goal "no worse than fixed beta at the settled point" reads off the
  settled straight's rows).

Writes ``course.json`` (every number), ``course.md`` (the tables) and ``frequency.png``
(frequency against time and against distance along the path, trial 0 of each
controller). ``--course short`` runs the paper's proportions: a 6 m straight
(:data:`locoadapt.tasks.course.SHORT_STRAIGHT_M`) instead of 45 m.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.errors import UserError
from locoadapt.experiments import stats as st
from locoadapt.experiments.course import (
    COURSE,
    DIL,
    FIXED_HIGH,
    FIXED_LOW,
    AFOSpec,
    ControllerSpec,
    CourseConfig,
    CourseRun,
    run_course,
    summarize,
)
from locoadapt.experiments.reproduce import (
    PAPER_CLAIMS,
    SLOW_ZONE_LEAD_M,
    ReproduceConfig,
    Variant,
    frequency_windows,
    judge,
    variant_key,
)
from locoadapt.io import atomic_path, save_json_atomic, write_text_atomic
from locoadapt.learn.weights import WeightSet
from locoadapt.sim.randomize import DEFAULT_VARIATION, Variation
from locoadapt.tasks.course import (
    SETTLED_STRAIGHT,
    STEERING,
    STEPS,
    CourseLayout,
)

ADAPTIVE_CONTROLLERS: tuple[ControllerSpec, ...] = (
    DIL,
    ControllerSpec(adaptive=True, frequency_hz=0.30, beta_rule="boost"),
    AFOSpec(frequency_hz=0.30),
)
"""The adaptive controllers compared, all started at 0.30 Hz; the first is the reference
of the "vs DIL" comparisons."""
FIXED_CONTROLLERS: tuple[ControllerSpec, ...] = (FIXED_LOW, FIXED_HIGH)

RISE_BAND = 0.05
"""Rise time: from the start until the frequency stays within 5 % of its settled-straight
mean (until the settled straight ends)."""
DROP_FRACTION = 0.02
"""The slow-zone drop counts from when the frequency is 2 % below its mean over the 1.5 m
before the zone (the DIL's settled std is about 0.4 % of its frequency, so 2 % is not
noise; its whole drop in the zone is about 3.5 %)."""

VS_METRICS = ("tracking_error_delayed", "slip_distance_m", "cost_of_transport",
              "heading_error", "roll", "tilt")
VS_PHASES = (SETTLED_STRAIGHT, STEERING, STEPS, COURSE)


def _section_span(layout: CourseLayout, phase: str) -> tuple[float, float]:
    spans = [(s.start_m, s.end_m) for s in layout.sections if (s.phase or s.name) == phase]
    return min(a for a, _ in spans), max(b for _, b in spans)


def trial_dynamics(run: CourseRun) -> dict[str, list[float | None]]:
    """Per trial: ``rise_time_s`` (None if the frequency never stays within
    :data:`RISE_BAND` of its settled-straight mean before that section ends),
    ``settled_std_hz`` (std of the frequency on the settled straight), ``zone_delay_s``
    (from entering the slow zone until the frequency is :data:`DROP_FRACTION` below its
    mean over the 1.5 m before the zone; None if it never is within the zone),
    ``zone_drop_hz`` and ``zone_recovery_hz`` (see the module docstring)."""
    layout = run.layout
    lo, hi = _section_span(layout, SETTLED_STRAIGHT)
    zone = layout.slow_zones[0] if layout.slow_zones else None
    dt = float(run["time_s"][0, 1] - run["time_s"][0, 0])
    out: dict[str, list[float | None]] = {k: [] for k in (
        "rise_time_s", "settled_std_hz", "zone_delay_s", "zone_drop_hz", "zone_recovery_hz")}
    for i in range(run.config.trials):
        end = int(run.end_tick[i])
        t, f, s = run["time_s"][i, :end], run["frequency_hz"][i, :end], run["progress_m"][i, :end]
        bad = bool(run.result.unstable[i])
        settled = (s >= lo) & (s < hi)
        rise = std = delay = drop = recovery = None
        if not bad and settled.sum() >= 2:
            mean = float(f[settled].mean())
            std = float(f[settled].std())
            ticks = np.flatnonzero(settled)
            outside = np.flatnonzero(np.abs(f[:ticks[-1] + 1] - mean) > RISE_BAND * mean)
            rise = 0.0 if outside.size == 0 else float(t[outside[-1]] + dt)
            if outside.size and outside[-1] >= ticks[0]:
                rise = None                   # still outside the band on the settled straight
        if not bad and zone is not None:
            before = (s >= zone.start_m - SLOW_ZONE_LEAD_M) & (s < zone.start_m)
            inside = (s >= zone.start_m) & (s < zone.end_m)
            after = (s >= zone.end_m) & (s < zone.end_m + SLOW_ZONE_LEAD_M)
            if before.sum() >= 2 and inside.sum() >= 2:
                ref = float(f[before].mean())
                k_in = np.flatnonzero(inside)
                low = k_in[f[k_in] < ref * (1.0 - DROP_FRACTION)]
                delay = float(t[low[0]] - t[k_in[0]]) if low.size else None
                drop = float(f[inside].mean()) - ref
                if after.sum() >= 2:
                    recovery = float(f[after].mean() - f[inside].mean())
        for k, v in zip(out, (rise, std, delay, drop, recovery), strict=True):
            out[k].append(v)
    return out


def _stat(values: Sequence[float | None]) -> dict[str, Any]:
    v = np.array([x for x in values if x is not None], dtype=float)
    return {"mean": float(v.mean()) if v.size else None,
            "std": float(v.std()) if v.size else None, "n": int(v.size),
            "values": list(values)}


def fixed_from_reproduce(folder: Path, trials: int, seed: int, layout: CourseLayout,
                         variation: Variation, weights: WeightSet) -> dict[str, Any]:
    """The fixed controllers' summaries from a ``reproduce`` run's ``data.json``, when it
    ran the same trials, seed, variation, course and weights at the robot's timestep
    (else :class:`UserError`)."""
    path = folder / "data.json"
    try:
        saved = json.loads(path.read_text())
        key, data = saved["key"], saved["data"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"--fixed-from {folder}: expected a reproduce run's data.json there "
                        f"({exc.__class__.__name__})") from None
    want = variant_key(ReproduceConfig(trials=trials, seed=seed, variation=variation,
                                       layout=layout), layout, Variant("base"), weights)
    if key != want:
        raise UserError(f"--fixed-from {path}: made with other trials, seed, variation, "
                        f"course, weights or timestep than this study ({trials} trials, seed "
                        f"{seed})")
    return {c.label: data["summary"][c.label] for c in FIXED_CONTROLLERS}


def claims_in_dil_role(fixed: Mapping[str, Any], summary: Mapping[str, Any],
                       windows: Mapping[str, Any], trials: int, seed: int) -> dict[str, str]:
    """The paper's claims with ``summary`` (an adaptive controller's) as the DIL: claim key
    -> verdict (judged as ``reproduce`` judges the DIL)."""
    data = {"trials": trials, "seed": seed,
            "summary": {FIXED_LOW.label: fixed[FIXED_LOW.label], DIL.label: summary,
                        FIXED_HIGH.label: fixed[FIXED_HIGH.label]},
            "windows": windows, "matched_hz": None}
    return {c.claim.key: c.verdict for c in judge(data).claims}


def _values(summary: Mapping[str, Any], phase: str, metric: str) -> list[float | None]:
    entry = summary.get(phase, {}).get(metric)
    n = len(summary[COURSE]["speed_mps"]["values"])
    return [None] * n if entry is None else list(entry["values"])


def vs_dil(summaries: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Each alternative against the DIL on :data:`VS_METRICS` x :data:`VS_PHASES`, paired,
    Holm within each (controller, phase) family of the six metrics (with 10 pairs the
    exact test's smallest p, 0.00195, times 6 can still reach 0.05; over all 48 it could
    not), with the TOST verdict at the 10 % margin."""
    ref = DIL.label
    rows = []
    for label in summaries:
        if label == ref:
            continue
        for phase in VS_PHASES:
            family = []
            for metric in VS_METRICS:
                t = st.paired(_values(summaries[label], phase, metric),
                              _values(summaries[ref], phase, metric))
                family.append(({"controller": label, "phase": phase, "metric": metric}, t))
            st.adjust([t for _, t in family])
            for row, t in family:
                row.update(_vs_row(t))
                rows.append(row)
    return rows


def _vs_row(t: st.Paired) -> dict[str, Any]:
    def num(x):
        return None if x is None or not np.isfinite(x) else float(x)

    return {"n": t.n, "mean": t.mean_a, "mean_dil": t.mean_b, "diff": num(t.diff),
            "ci": [num(c) for c in t.ci], "p": num(t.p), "p_holm": num(t.p_adjusted),
            "margin": t.margin, "p_tost": num(t.p_tost), "versus_dil": st.difference_word(t)}


def course_study(out: Path, weights: WeightSet, layout: CourseLayout, trials: int = 10,
                 seed: int = 0, variation: Variation = DEFAULT_VARIATION, threads: int = 0,
                 fixed_from: Path | None = None, progress: bool = True,
                 course_name: str = "paper") -> dict[str, Any]:
    """Run the study into ``out`` (see the module docstring); returns what ``course.json``
    holds."""
    if fixed_from is not None:
        fixed = fixed_from_reproduce(fixed_from, trials, seed, layout, variation, weights)
    else:
        fixed = {}
        for c in FIXED_CONTROLLERS:
            run = run_course(CourseConfig(controller=c, trials=trials, seed=seed,
                                          variation=variation, threads=threads),
                             weights, layout, progress=progress)
            fixed[c.label] = summarize(run)
    summaries, dynamics, claims, curves = {}, {}, {}, {}
    for c in ADAPTIVE_CONTROLLERS:
        run = run_course(CourseConfig(controller=c, trials=trials, seed=seed,
                                      variation=variation, threads=threads),
                         weights, layout, progress=progress)
        s = summarize(run)
        summaries[c.label] = s
        dynamics[c.label] = {k: _stat(v) for k, v in trial_dynamics(run).items()}
        claims[c.label] = claims_in_dil_role(fixed, s, frequency_windows(run), trials, seed)
        end = int(run.end_tick[0])
        curves[c.label] = (run["time_s"][0, :end], run["progress_m"][0, :end],
                           run["frequency_hz"][0, :end])
        if s.get("variation") != fixed[FIXED_LOW.label].get("variation"):
            raise UserError(f"{c.label}: its trials drew another variation than the fixed "
                            f"controllers': trial i is not the same robot")
    result = {"format": "locoadapt-adaptive-course-1", "course": course_name,
              "trials": trials, "seed": seed,
              "fixed_from": None if fixed_from is None else str(fixed_from),
              "controllers": [c.label for c in ADAPTIVE_CONTROLLERS],
              "claims": claims, "dynamics": dynamics, "vs_dil": vs_dil(summaries),
              "phases": {lab: {p: {m: s.get(p, {}).get(m, {}).get("mean") for m in
                                   ("speed_mps", "mean_frequency_hz", *VS_METRICS,
                                    "completed", "time_to_finish_s")}
                               for p in VS_PHASES} for lab, s in summaries.items()},
              "summaries": summaries, "fixed_summaries": fixed}
    result = _finite(result)
    out.mkdir(parents=True, exist_ok=True)
    save_json_atomic(out / "course.json", result)
    write_text_atomic(out / "course.md", render(result))
    _figure(out / "frequency.png", curves, layout)
    return result


def _finite(x: Any) -> Any:
    """``x`` with every NaN or infinite float (not computable) as None, for JSON."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def _g(x: float | None, digits: int = 3) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _ms(stat: Mapping[str, Any], digits: int = 3) -> str:
    if stat["mean"] is None:
        return f"- (0 of {len(stat['values'])})"
    n = len(stat["values"])
    tail = "" if stat["n"] == n else f" ({stat['n']} of {n})"
    return f"{_g(stat['mean'], digits)} +- {_g(stat['std'], 2)}{tail}"


def render(result: Mapping[str, Any]) -> str:
    """course.md: the claims per controller, the dynamics, the alternatives vs the DIL."""
    labels = result["controllers"]
    lines = [f"# Adaptive controllers on the course ({result['course']}, {result['trials']} "
             f"trials per controller, seed {result['seed']})", "",
             "Trial i is the same robot for every controller. Fixed controllers: "
             + (f"from {result['fixed_from']}" if result["fixed_from"] else "run here") + ".",
             "", "## The paper's claims with each controller in the DIL's role", "",
             "| claim | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for c in PAPER_CLAIMS:
        lines.append(f"| {c.text} | " + " | ".join(result["claims"][lab][c.key]
                                                  for lab in labels) + " |")
    lines += ["", "## Rise, settled straight, slow-motor zone (mean +- std over trials)", "",
              "| | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    names = {"rise_time_s": f"rise: within {RISE_BAND:.0%} of the settled-straight mean "
                            "from (s)",
             "settled_std_hz": "frequency std on the settled straight (Hz)",
             "zone_delay_s": f"slow zone: {DROP_FRACTION:.0%} below the 1.5 m before it after "
                             "(s)",
             "zone_drop_hz": "slow zone: zone mean - the 1.5 m before (Hz)",
             "zone_recovery_hz": "recovery: the 1.5 m after - zone mean (Hz)"}
    for k, name in names.items():
        lines.append(f"| {name} | " + " | ".join(_ms(result["dynamics"][lab][k])
                                                 for lab in labels) + " |")
    lines += ["", "## Per phase (means over trials)", "",
              "| phase | metric | " + " | ".join(labels) + " |",
              "|---|---|" + "---|" * len(labels)]
    for phase in VS_PHASES:
        for m in ("speed_mps", "mean_frequency_hz", *VS_METRICS):
            lines.append(f"| {phase} | {m} | " + " | ".join(
                _g(result["phases"][lab][phase][m], 4) for lab in labels) + " |")
    lines += ["", "## Against the DIL (paired signed-rank, Holm within each controller and "
                  "phase: its six metrics; TOST at 10 % of the DIL's mean)", "",
              "| controller | phase | metric | mean | DIL | diff [95% CI] | p (Holm) | "
              "p TOST | vs DIL |", "|---|---|---|---|---|---|---|---|---|"]
    for r in result["vs_dil"]:
        ci = r["ci"]
        lines.append(f"| {r['controller']} | {r['phase']} | {r['metric']} | {_g(r['mean'], 4)} "
                     f"| {_g(r['mean_dil'], 4)} | {_g(r['diff'], 3)} [{_g(ci[0], 3)}, "
                     f"{_g(ci[1], 3)}] | {_g(r['p_holm'], 3)} | {_g(r['p_tost'], 3)} | "
                     f"{r['versus_dil']} |")
    return "\n".join(lines) + "\n"


def _figure(path: Path, curves: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
            layout: CourseLayout) -> None:
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_s) = plt.subplots(1, 2, figsize=(11, 3.6))
    for label, (t, s, f) in curves.items():
        ax_t.plot(t, f, label=label, lw=1)
        ax_s.plot(s, f, label=label, lw=1)
    for z in layout.slow_zones:
        ax_s.axvspan(z.start_m, z.end_m, color="0.85", zorder=0)
    for sec in layout.sections[1:]:
        ax_s.axvline(sec.start_m, color="0.6", lw=0.5, ls=":")
    ax_t.set_xlabel("time (s)")
    ax_s.set_xlabel("distance along the path (m; grey: slow motors)")
    for ax in (ax_t, ax_s):
        ax.set_ylabel("CPG frequency (Hz)")
    ax_t.set_title("frequency against time (trial 0)")
    ax_s.set_title("... against distance, sections dotted")
    ax_t.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
