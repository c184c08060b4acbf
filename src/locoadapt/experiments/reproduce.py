"""``locoadapt reproduce``: the paper in one command, written up in ``DIR/report.md``.

1. Weights: the shipped ones (default; said so in the report) or, with ``--learn``, learned
   anew with the paper's protocol (walk, then steer and climb on the frozen base).
2. The course with fixed 0.30 Hz, the DIL and fixed 1.6 Hz, 10 trials each, with
   trial-to-trial variation (``--variation``).
3. Each of the paper's claims judged on the part of the course it is about (heading error
   on the steering phase, getting stuck on the steps, CoT on the whole course and on the
   settled straight, the others on the whole course): two-sided Mann-Whitney U tests (a
   Fisher exact test for the stuck counts) between the controllers the paper orders, Holm's
   correction over all comparisons of the report, and a verdict per comparison:
   "reproduced" (the paper's direction and corrected p < 0.05), "same direction, not
   significant" or "opposite". Tables, Fig. 2 (learning curves), Fig. 3 (frequency and
   error), Fig. 4 (bar charts).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from locoadapt.control.cpg import hz_to_phi
from locoadapt.control.dil import DualIntegralLearner
from locoadapt.experiments.course import (
    COURSE,
    DIL,
    FIXED_HIGH,
    FIXED_LOW,
    ControllerSpec,
    CourseConfig,
    CourseRun,
    run_course,
    summarize,
    write_outputs,
)
from locoadapt.io import save_figure, write_text_atomic
from locoadapt.learn.weights import WeightSet, load_shipped, merge_learned, shipped_weights_dir
from locoadapt.robots.calibration import calibration_lines
from locoadapt.sim.randomize import DEFAULT_VARIATION, Variation
from locoadapt.tasks import learning_order
from locoadapt.tasks.course import SETTLED_STRAIGHT, STEERING, STEPS, default_course

CONTROLLERS: tuple[ControllerSpec, ...] = (FIXED_LOW, DIL, FIXED_HIGH)
"""The paper's comparison (section 3.3): fixed 0.30 Hz, the DIL, fixed 1.6 Hz."""

ALPHA = 0.05
"""Family-wise significance level of the verdicts (Holm's correction over all comparisons)."""

PAPER_FREQUENCY_HZ = 1.13
"""The DIL's settled frequency walking straight in the paper."""


@dataclass(frozen=True)
class Claim:
    """One of the paper's statements about a metric: in each ``(lower, higher)`` pair the
    paper finds ``metric(lower) < metric(higher)``; in each ``same`` pair it finds no
    significant difference. Judged on each of ``phases`` (a course phase or "course")."""

    metric: str
    phases: tuple[str, ...]
    ordered: tuple[tuple[ControllerSpec, ControllerSpec], ...]
    text: str
    same: tuple[tuple[ControllerSpec, ControllerSpec], ...] = ()


PAPER_CLAIMS: tuple[Claim, ...] = (
    Claim("cost_of_transport", (COURSE, SETTLED_STRAIGHT),
          ((DIL, FIXED_LOW), (DIL, FIXED_HIGH), (FIXED_HIGH, FIXED_LOW)),
          "CoT lowest with the DIL, then 1.6 Hz, highest at 0.30 Hz (Fig. 4A)"),
    Claim("tracking_error_delayed", (COURSE,),
          ((FIXED_LOW, DIL), (FIXED_LOW, FIXED_HIGH), (DIL, FIXED_HIGH)),
          "tracking error 0.30 Hz < DIL < 1.6 Hz (Fig. 4B)"),
    Claim("heading_error", (STEERING,), ((DIL, FIXED_LOW), (DIL, FIXED_HIGH)),
          "heading error lowest with the DIL (Fig. 4C)"),
    Claim("roll", (COURSE,), ((FIXED_LOW, DIL), (FIXED_LOW, FIXED_HIGH), (DIL, FIXED_HIGH)),
          "roll 0.30 Hz < DIL < 1.6 Hz (Fig. 4D)"),
    Claim("tilt", (COURSE,), ((FIXED_LOW, DIL), (FIXED_LOW, FIXED_HIGH), (DIL, FIXED_HIGH)),
          "tilt 0.30 Hz < DIL < 1.6 Hz (Fig. 4E)"),
    Claim("slippage", (COURSE,), ((FIXED_LOW, DIL), (FIXED_LOW, FIXED_HIGH)),
          "slippage lowest at 0.30 Hz, DIL ~ 1.6 Hz (Fig. 4F)", same=((DIL, FIXED_HIGH),)),
)

STUCK_TEXT = ("stuck on the steps in 66.67% of climbs at 1.6 Hz, never with the DIL or at "
              "0.30 Hz (section 3.3)")

P_CONVENTION = (
    "The paper's p-values run the other way (\"p > 0.999\" where an ordering is "
    "significant): they read as the probability that the ordering holds, i.e. one minus a "
    "one-sided p; here p is the usual two-sided p of the test, small when significant.")


@dataclass(frozen=True)
class ReproduceConfig:
    """``locoadapt reproduce``: relearn the weights first (``learn``), or use the shipped
    ones; ``quick`` is the small CI version; trial-to-trial ``variation``; ``seed`` of the
    course trials; ``threads`` 0 uses every core."""

    out: Path = Path("runs/reproduce")
    quick: bool = False
    learn: bool = False
    variation: Variation = DEFAULT_VARIATION
    seed: int = 0
    threads: int = 0
    physics_timestep_s: float | None = None
    """MuJoCo timestep of the course trials (None: the robot's)."""


@dataclass
class Comparison:
    """One test of the report: ``lower`` vs ``higher`` (or ``same``) on ``metric`` in
    ``phase``; ``p`` two-sided, ``p_adjusted`` after Holm's correction."""

    claim: Claim
    phase: str
    a: ControllerSpec
    b: ControllerSpec
    expect: str                    # "lower" (a < b) or "same"
    mean_a: float | None
    mean_b: float | None
    p: float
    test: str
    p_adjusted: float = float("nan")

    @property
    def verdict(self) -> str:
        if self.mean_a is None or self.mean_b is None or not np.isfinite(self.p):
            return "not testable"
        significant = self.p_adjusted < ALPHA
        if self.expect == "same":
            return "no significant difference (as the paper)" if not significant else \
                "differs (the paper finds no difference)"
        if self.mean_a < self.mean_b:
            return "reproduced" if significant else "same direction, not significant"
        return "opposite (significant)" if significant else "opposite, not significant"


def _values(summary: dict, c: ControllerSpec, phase: str, metric: str) -> list[float]:
    entry = summary[c.label].get(phase, {}).get(metric)
    return [] if entry is None else [v for v in entry["values"] if v is not None]


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def mann_whitney(x: list[float], y: list[float]) -> float:
    """Two-sided Mann-Whitney U p-value (exact for small untied samples); NaN if not
    testable (fewer than 2 values, or all values equal)."""
    if len(x) < 2 or len(y) < 2 or np.ptp(x + y) == 0:
        return float("nan")
    return float(stats.mannwhitneyu(x, y, alternative="two-sided").pvalue)


def holm(p: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (NaN stays NaN and is not counted)."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    order = idx[np.argsort(p[idx])]
    m, running = len(order), 0.0
    for rank, k in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[k]))
        out[k] = running
    return out.tolist()


def comparisons(summary: dict) -> list[Comparison]:
    """Every test of the report, Holm-adjusted together: the claims' pairs on their phases,
    and the stuck counts on the steps (Fisher's exact test on stuck / not stuck risers)."""
    out = []
    for claim in PAPER_CLAIMS:
        for phase in claim.phases:
            pairs = [(a, b, "lower") for a, b in claim.ordered] + \
                    [(a, b, "same") for a, b in claim.same]
            for a, b, expect in pairs:
                x = _values(summary, a, phase, claim.metric)
                y = _values(summary, b, phase, claim.metric)
                out.append(Comparison(claim, phase, a, b, expect, _mean(x), _mean(y),
                                      mann_whitney(x, y), "Mann-Whitney U"))
    stuck_claim = Claim("stuck_rate", (STEPS,), ((DIL, FIXED_HIGH), (FIXED_LOW, FIXED_HIGH)),
                        STUCK_TEXT)
    for a, b in stuck_claim.ordered:
        out.append(_fisher_stuck(summary, stuck_claim, a, b))
    adjusted = holm([c.p for c in out])
    for c, p in zip(out, adjusted, strict=True):
        c.p_adjusted = p
    return out


def _fisher_stuck(summary: dict, claim: Claim, a: ControllerSpec, b: ControllerSpec
                  ) -> Comparison:
    """Stuck risers of ``a`` vs ``b`` over all their trials' climbs (Fisher's exact test on
    the 2 x 2 table stuck / not stuck); NaN when nobody got stuck."""
    table, rates = [], []
    for c in (a, b):
        stuck = int(np.sum(_values(summary, c, STEPS, "stuck_risers")))
        climbs = int(np.sum(_values(summary, c, STEPS, "risers")))
        table.append([stuck, climbs - stuck])
        rates.append(stuck / climbs if climbs else None)
    testable = table[0][0] + table[1][0] > 0 and all(sum(row) for row in table)
    p = float(stats.fisher_exact(table).pvalue) if testable else float("nan")
    return Comparison(claim, STEPS, a, b, "lower", rates[0], rates[1], p, "Fisher exact")


def dil_rise_bound_s(robot_dil, control_rate_hz: float, start_hz: float = 0.30,
                     target_hz: float = PAPER_FREQUENCY_HZ) -> float:
    """Seconds the paper's DIL gains need to raise the frequency from ``start_hz`` to
    ``target_hz`` with zero tracking error (e = -beta every tick): the fastest rise they
    allow, measured by running the learner."""
    dil = DualIntegralLearner(1, hz_to_phi(start_hz, control_rate_hz), robot_dil)
    target = hz_to_phi(target_hz, control_rate_hz)
    zero = np.zeros((1, 1))
    for k in range(int(600 * control_rate_hz)):
        if dil.step(zero, zero)[0] >= target:
            return (k + 1) / control_rate_hz
    return float("nan")


def learn_all(out: Path, quick: bool, threads: int) -> WeightSet:
    """Learn the base (walk), then each module's task (steer, climb) on the frozen base
    (:func:`~locoadapt.tasks.learning_order`); return the combined weights."""
    from locoadapt.experiments.learn import LearnConfig, run_learning

    kw = dict(iterations=3, rollouts=4, runs=1) if quick else {}
    base_task, *module_tasks = learning_order()
    base = run_learning(LearnConfig(task=base_task.name, **kw), out / f"learn-{base_task.name}",
                        threads)
    base_path = str(out / f"learn-{base_task.name}" / "weights.json")
    learned = [(t.learns, run_learning(LearnConfig(task=t.name, base=base_path, **kw),
                                       out / f"learn-{t.name}", threads))
               for t in module_tasks]
    combined = merge_learned(base, learned)
    combined.meta = {"task": "combined", "created_by": "locoadapt reproduce --learn"}
    combined.save(out / "weights_combined.json")
    return combined


def reproduce(cfg: ReproduceConfig) -> Path:
    """The whole paper: weights, the three course controllers, figures and report.md
    (returns its path)."""
    out = cfg.out
    t0 = time.perf_counter()
    if cfg.learn:
        weights = learn_all(out, cfg.quick, cfg.threads)
        source = f"learned in this run ({out}/learn-*)"
        learn_dirs = [out / f"learn-{t.name}" for t in learning_order()]
    else:
        weights = load_shipped()
        source = f"shipped with locoadapt ({shipped_weights_dir()}); pass --learn to relearn"
        learn_dirs = []
        print(f"using the shipped weights: {shipped_weights_dir()} (--learn relearns them)")
    trials = 2 if cfg.quick else 10
    # --quick: a smoke test of the whole pipeline on a short course (8 m straight, 300 s)
    layout = (default_course(straight_m=8.0, settled_m=4.0, max_time_s=300.0) if cfg.quick
              else default_course())
    runs: dict[str, CourseRun] = {}
    for controller in CONTROLLERS:
        run = run_course(CourseConfig(controller=controller, trials=trials, seed=cfg.seed,
                                      variation=cfg.variation, threads=cfg.threads,
                                      physics_timestep_s=cfg.physics_timestep_s),
                         weights, layout)
        runs[controller.label] = run
    write_outputs(out / "course", runs, layout)
    summary = {label: summarize(run) for label, run in runs.items()}
    from locoadapt.experiments.plots_course import fig4_bars

    fig4_bars(out / "fig4.png", summary, {c.metric: c.phases[0] for c in PAPER_CLAIMS})
    fig2 = _learning_figures(out, learn_dirs)
    robot = weights.robot
    bound = dil_rise_bound_s(robot.dil, robot.control_rate_hz)
    standby = robot.motor_model.standby_power_w(robot.n_joints)
    report = render_report(summary, source, trials, time.perf_counter() - t0, fig2, cfg,
                           bound, standby)
    report += "\n".join(["", "## Calibrations (not reproductions)", "",
                          *calibration_lines(robot.calibrations), ""])
    from locoadapt.experiments import delay

    measured = delay.measure(robot)           # the system delay, from the servos' response
    delay.write(out / "delay", measured)
    report += "\n".join(["", delay.render(measured).replace("# ", "## ", 1),
                          "![servo response](delay/servo_response.png)", ""])
    return write_text_atomic(out / "report.md", report)


def _learning_figures(out: Path, learn_dirs: list[Path]) -> list[str]:
    """Fig. 2B/E/I from the learning runs (this run's, or the shipped progress logs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from locoadapt.experiments.plots import reward_curve

    sources = []
    for task in (t.name for t in learning_order()):
        p = next((d / "progress.csv" for d in learn_dirs if d.name == f"learn-{task}"), None)
        if p is None:
            p = shipped_weights_dir() / f"{task}_progress.csv"
        if p.exists():
            sources.append((task, p))
    if not sources:
        return []
    fig, axes = plt.subplots(1, len(sources), figsize=(4 * len(sources), 3.2))
    for ax, (task, p) in zip(np.atleast_1d(axes), sources, strict=True):
        with p.open() as f:
            rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
        reward_curve(ax, rows)
        ax.set_title(f"{task}")
    fig.tight_layout()
    save_figure(fig, out / "fig2_learning.png")
    plt.close(fig)
    return ["fig2_learning.png"]


def _fmt(v: dict | None, digits: int = 4) -> str:
    if not v or v.get("mean") is None:
        return "-"
    return f"{v['mean']:.{digits}g} ± {v['std']:.2g}"


def _p(p: float) -> str:
    return "-" if not np.isfinite(p) else f"{p:.2g}"


def render_report(summary: dict, source: str, trials: int, wall_s: float, fig2: list[str],
                  cfg: ReproduceConfig, rise_bound_s: float, standby_w: float = 0.0) -> str:
    """The Markdown report: per-claim verdicts with means, stds and p-values, the per-phase
    results, the health of the measurement, and the figures."""
    labels = [c.label for c in CONTROLLERS if c.label in summary]
    tests = comparisons(summary)
    lines = ["# locoadapt: reproduction of Thor, Strohmer & Manoonpong (2021)", ""]
    if cfg.quick:
        lines += ["**Quick run** (`--quick`): few trials on a short course; numbers are a "
                  "smoke test of the pipeline, not results.", ""]
    variation = "none" if cfg.variation.is_none else ", ".join(
        f"{k} ±{v:.3g}" for k, v in vars(cfg.variation).items())
    lines += [f"- Weights: {source}", f"- Course trials per controller: {trials} "
              f"(seed {cfg.seed}); trial-to-trial variation: {variation}",
              f"- Wall time: {wall_s:.0f} s", ""]
    lines += ["## The paper's claims", "",
              f"Two-sided tests between the controllers the paper orders; Holm's correction "
              f"over all {sum(np.isfinite(c.p) for c in tests)} testable comparisons of this "
              f"report (family-wise alpha = {ALPHA}). {P_CONVENTION}", "",
              "| paper | phase | means ± std (trials) | comparison | p | p (Holm) | verdict |",
              "|---|---|---|---|---|---|---|"]
    for c in tests:
        metric = c.claim.metric
        means = "; ".join(f"{lab} {_fmt(summary[lab].get(c.phase, {}).get(metric))}"
                          for lab in labels)
        rel = "~" if c.expect == "same" else "<"
        lines.append(f"| {c.claim.text} | {c.phase} | {means} | {c.a.label} {rel} "
                     f"{c.b.label} ({c.test}) | {_p(c.p)} | {_p(c.p_adjusted)} | "
                     f"{c.verdict} |")
    lines += ["", *_claim_summary(tests), ""]
    lines += _disagreements(summary, tests, labels)
    lines += _frequency_section(summary, rise_bound_s)
    lines += _power_and_tracking(summary, labels, standby_w)
    lines += _phase_tables(summary, labels)
    lines += _health(summary, labels, tests)
    lines += ["## Figures", ""]
    for name in fig2:
        lines.append(f"![Fig. 2 learning curves]({name})")
    lines += [f"![Fig. 3 DIL](course/fig3_{DIL.slug}.png)",
              f"![Fig. 3 DIL by position on the course](course/fig3_{DIL.slug}_by_position.png)",
              "![Fig. 4](fig4.png)", ""]
    lines += ["Replay (3D robot and course, frequency, errors and module outputs on one time "
              "cursor; one offline HTML file): [all three](course/replay.html), "
              + ", ".join(f"[{lab}](course/replay.html#c={lab.replace(' ', '%20')})"
                          for lab in labels)
              + "; other trials: `locoadapt replay DIR --trial N`.", ""]
    lines += ["Raw data: `course/summary.json` (every metric per phase and trial, and the "
              "variation drawn per trial), `course/timeseries.csv`.", ""]
    return "\n".join(lines)


def _claim_summary(tests: list[Comparison]) -> list[str]:
    """One line per claim: its comparisons' verdicts."""
    out = ["### Verdicts by claim", ""]
    seen: dict[str, list[Comparison]] = {}
    for c in tests:
        seen.setdefault(c.claim.text, []).append(c)
    for text, cs in seen.items():
        verdicts = [v for v in (c.verdict for c in cs) if v != "not testable"]
        if not verdicts:
            summary = "not testable in this run"
        elif all(v in ("reproduced", "no significant difference (as the paper)")
                 for v in verdicts):
            summary = "reproduced"
        elif any(v.startswith("opposite (significant)") for v in verdicts):
            summary = "contradicted in part"
        else:
            summary = "partly: " + "; ".join(sorted(set(verdicts)))
        out.append(f"- {text}: **{summary}** ("
                   + ", ".join(f"{c.a.label} vs {c.b.label} on {c.phase}: {c.verdict}"
                               for c in cs) + ")")
    return out


def _disagreements(summary: dict, tests: list[Comparison], labels: list[str]) -> list[str]:
    """For each comparison that is not reproduced, the run's own numbers that bear on it;
    a cause is named only where those numbers establish it."""
    out = ["## Where the simulation disagrees with the paper", ""]
    failed = [c for c in tests if c.verdict not in
              ("reproduced", "no significant difference (as the paper)")]
    if not failed:
        return out + ["Every comparison of the paper is reproduced in this run.", ""]
    by_claim: dict[str, list[Comparison]] = {}
    for c in failed:
        by_claim.setdefault(c.claim.text, []).append(c)

    def mean(lab: str, phase: str, key: str) -> float | None:
        return (summary[lab].get(phase, {}).get(key) or {}).get("mean")

    for text, cs in by_claim.items():
        claim = cs[0].claim
        pairs = "; ".join(f"{c.a.label} vs {c.b.label} on {c.phase}: {c.verdict} "
                          f"(p {_p(c.p)}, Holm {_p(c.p_adjusted)})" for c in cs)
        line = f"- **{text}**: {pairs}."
        if claim.metric == "cost_of_transport":
            for c in cs:
                pa, pb = (mean(x.label, c.phase, "mean_power_w") for x in (c.a, c.b))
                va, vb = (mean(x.label, c.phase, "speed_mps") for x in (c.a, c.b))
                if None not in (pa, pb, va, vb) and pb > 0 and vb > 0:
                    line += (f" On {c.phase}, {c.a.label} uses {pa / pb:.2f}x the mechanical "
                             f"power of {c.b.label} at {va / vb:.2f}x its speed, so its CoT "
                             f"(P / (m g v)) is {pa / pb / (va / vb):.2f}x.")
        elif claim.metric == "stuck_rate":
            line += " Cause not established by this run."
        else:
            phase = claim.phases[0]
            context = "; ".join(
                f"{lab}: {mean(lab, phase, 'mean_frequency_hz') or float('nan'):.2f} Hz, "
                f"tracking error {mean(lab, phase, 'tracking_error_delayed') or float('nan'):.4f}"
                f" rad" for lab in labels)
            line += (f" On {phase} ({context}). Cause not established by this run.")
        out.append(line)
    return out + [""]


def _frequency_section(summary: dict, rise_bound_s: float) -> list[str]:
    dil = summary.get(DIL.label, {}).get(COURSE, {})
    f, rise = dil.get("frequency_straight_hz"), dil.get("rise_time_s")
    err = summary.get(DIL.label, {}).get("straight", {}).get("mean_filtered_error")
    return ["## The DIL's frequency", "",
            f"- Settled on the straight (mean of the last 2 s before the steering phase): "
            f"{_fmt(f, 3)} Hz (paper: {PAPER_FREQUENCY_HZ} Hz).",
            f"- Rise time from 0.30 Hz (to 90% of the rise): {_fmt(rise, 3)} s. The paper's "
            f"gains with zero tracking error (e = -beta every tick) rise from 0.30 to "
            f"{PAPER_FREQUENCY_HZ} Hz in {rise_bound_s:.0f} s, the fastest they allow; on the "
            f"straight the DIL's filtered error averaged {_fmt(err, 3)} rad against beta = "
            f"0.02 rad, and eq. 3 raises the frequency at a rate set by beta minus that error.",
            ""]


def _power_and_tracking(summary: dict, labels: list[str], standby_w: float) -> list[str]:
    out = ["## Power and tracking error (whole course)", "",
           "| | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for key, name in (("cost_of_transport", "CoT, mechanical (paper's P = sum |tau omega|)"),
                      ("cost_of_transport_electrical", "CoT, electrical (DC-motor model)"),
                      ("cost_of_transport_electrical_no_standby",
                       "CoT, electrical without standby"),
                      ("mean_power_w", "mean mechanical power (W)"),
                      ("mean_electrical_power_w", "mean electrical power (W)"),
                      ("speed_mps", "speed along the path (m/s)"),
                      ("tracking_error_delayed", "tracking error vs the delayed forward "
                                                 "model (rad)"),
                      ("tracking_error", "tracking error, raw (rad)")):
        out.append(f"| {name} | " + " | ".join(_fmt(summary[lab][COURSE].get(key))
                                              for lab in labels) + " |")
    mech = {lab: (summary[lab][COURSE].get("cost_of_transport") or {}).get("mean")
            for lab in labels}
    elec = {lab: (summary[lab][COURSE].get("cost_of_transport_electrical") or {}).get("mean")
            for lab in labels}
    if all(v is not None for v in (*mech.values(), *elec.values())):
        order_m = " < ".join(sorted(labels, key=lambda k: mech[k]))
        order_e = " < ".join(sorted(labels, key=lambda k: elec[k]))
        same = "the same order" if order_m == order_e else "a different order"
        out += ["", f"Mechanical CoT orders the controllers {order_m}; the electrical CoT, "
                    f"which also pays I^2 R for holding torque and the servos' standby "
                    f"current ({standby_w:.2f} W of every electrical power above), orders "
                    f"them {order_e} ({same}). The claims above are judged on the paper's "
                    f"mechanical definition."]
    out.append("")
    return out


PHASE_METRICS = ("speed_mps", "mean_frequency_hz", "cost_of_transport",
                 "cost_of_transport_electrical", "tracking_error_delayed", "tracking_error",
                 "heading_error", "roll", "tilt", "slippage", "slip_distance_m")


def _phase_tables(summary: dict, labels: list[str]) -> list[str]:
    phases = [p for p in summary[labels[0]] if p != "variation"]
    out = ["## Results by phase of the course (mean ± std over trials)", ""]
    for phase in phases:
        out += [f"### {phase}", "", "| metric | " + " | ".join(labels) + " |",
                "|---|" + "---|" * len(labels)]
        keys = list(summary[labels[0]][phase]) if phase == COURSE else PHASE_METRICS
        for key in keys:
            out.append(f"| {key} | " + " | ".join(_fmt(summary[lab][phase].get(key))
                                                 for lab in labels) + " |")
        out.append("")
    return out


def _health(summary: dict, labels: list[str], tests: list[Comparison]) -> list[str]:
    """Does the measurement test anything: trials that differ, p-values above the test's
    floor, no metric pinned at a bound."""
    out = ["## Health of the measurement", ""]
    clones = []
    for lab in labels:
        for key in ("cost_of_transport", "tracking_error", "speed_mps"):
            e = summary[lab][COURSE].get(key)
            if e and e["mean"] and e["std"] is not None and e["std"] < 1e-3 * abs(e["mean"]):
                clones.append(f"{lab} {key}")
    out.append("- Trials that are near clones (std < 0.1% of the mean): "
               + (", ".join(clones) if clones else "none") + ".")
    n = min(len(_values(summary, c, COURSE, "cost_of_transport")) for c in CONTROLLERS
            if c.label in summary)
    if n >= 2:
        floor = mann_whitney(list(range(n)), list(range(n, 2 * n)))
        at_floor = [c for c in tests if np.isfinite(c.p) and c.p <= floor * 1.0001]
        out.append(f"- The two-sided Mann-Whitney floor for {n} vs {n} trials is {floor:.2g}; "
                   f"{len(at_floor)} of {len(tests)} p-values sit at it (complete separation "
                   f"of the two samples).")
    out.append("")
    return out


__all__ = ["CONTROLLERS", "PAPER_CLAIMS", "ReproduceConfig", "comparisons", "holm",
           "mann_whitney", "render_report", "reproduce"]
