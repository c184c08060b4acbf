"""``locoadapt reproduce``: the paper in one command, written up in ``DIR/report.md``.

1. Weights: the shipped ones (default; said so in the report) or, with ``--learn``, learned
   anew with the paper's protocol (walk, then steer and climb on the frozen base).
2. The course with fixed 0.30 Hz, the DIL and fixed 1.6 Hz, 10 trials each (``--trials``),
   with trial-to-trial variation (``--variation``), then the frequency-matched fixed
   controller: trial i holds the frequency the DIL's trial i settled at on the straight
   for the whole course (:func:`~locoadapt.experiments.course.matched_to`). Every
   controller runs the same seed, so trial i is the same robot for all four (checked).
3. Each of the paper's claims judged on the part of the course it is about, with the
   statistics of :mod:`locoadapt.experiments.stats`: paired Wilcoxon signed-rank tests with
   Holm's correction within a named family, effect sizes with seeded bootstrap intervals,
   TOST for "no difference", stuck counts with the trial as the unit; one verdict word per
   claim (reproduced / not reproduced / opposite / inconclusive / calibrated).
4. What adaptation adds: the DIL against the matched controller, per claim and phase; the
   DIL's frequency drops within trials (steering, slow motors, steps, recovery); the trials
   needed for 80% power.
5. ``--sensitivity``: the claim table again (no relearning) with the model's uncertain
   constants changed (:data:`SENSITIVITY_VARIANTS`), and a robustness column: in how many
   variants each verdict holds. ``claims.json`` holds the claim table the README's table is
   generated from (:func:`update_readme`); ``data.json`` what the verdicts are computed
   from, so :func:`rejudge` judges a finished run again without simulating.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.control.cpg import hz_to_phi
from locoadapt.control.dil import DualIntegralLearner
from locoadapt.errors import UserError
from locoadapt.experiments import phases
from locoadapt.experiments import stats as st
from locoadapt.experiments.course import (
    COURSE,
    DIL,
    FIXED_HIGH,
    FIXED_LOW,
    MATCHED_LABEL,
    ControllerSpec,
    CourseConfig,
    CourseRun,
    matched_to,
    run_course,
    summarize,
    write_outputs,
)
from locoadapt.experiments.phases import PhaseClock
from locoadapt.io import save_figure, save_json_atomic, write_text_atomic
from locoadapt.learn.weights import (
    WeightSet,
    load_shipped,
    load_weights,
    merge_learned,
    shipped_weights_dir,
)
from locoadapt.robots.calibration import calibration_lines
from locoadapt.sim.randomize import DEFAULT_VARIATION, Variation
from locoadapt.tasks import learning_order
from locoadapt.tasks.course import (
    SETTLED_STRAIGHT,
    STEERING,
    STEPS,
    CourseLayout,
    default_course,
)

CONTROLLERS: tuple[ControllerSpec, ...] = (FIXED_LOW, DIL, FIXED_HIGH)
"""The paper's comparison (section 3.3): fixed 0.30 Hz, the DIL, fixed 1.6 Hz. The
frequency-matched controller (label "matched") runs after the DIL, from its run."""

ALPHA = st.ALPHA
PAPER_FREQUENCY_HZ = 1.13
"""The DIL's settled frequency walking straight in the paper."""
PAPER_STUCK_RATE_HIGH = 2.0 / 3.0
"""The paper: stuck in 66.67% of the climbs at fixed 1.6 Hz (never with the DIL or 0.30 Hz)."""
STUCK_MARGIN_RISERS = 0.3
"""Equivalence margin of the stuck risers per trial: 10% of a trial's 3 risers."""
SLOW_ZONE_LEAD_M = 1.5
"""The slow-motor zone is compared with the 1.5 m before it, its recovery with the 1.5 m
after it (the zone's own length)."""

FAMILY_CLAIMS = "claims"
FAMILY_DROPS = "frequency drops"
FAMILY_MATCHED = "DIL vs matched"
FAMILIES = {
    FAMILY_CLAIMS: "every comparison of the paper's claims against the two fixed "
                   "frequencies (the Fig. 4 metrics on their phases, stuck risers per trial)",
    FAMILY_DROPS: "the DIL's within-trial frequency changes (drops and recoveries)",
    FAMILY_MATCHED: "the DIL against the frequency-matched fixed controller, every claim's "
                    "metric on every phase",
}
"""Holm's correction runs within each family (named in the report)."""


@dataclass(frozen=True)
class Claim:
    """One of the paper's statements: in each ``(lower, higher)`` pair of ``ordered`` the
    paper finds ``metric(lower) < metric(higher)``; in each ``same`` pair no difference;
    ``rates``: (controller, the paper's rate per climb) of a count; judged on each of
    ``phases``. ``calibrated``: the figure was set to match the paper (a constant of the
    model was chosen for it), so it is no evidence; ``drops``: judged by the DIL's
    within-trial frequency drops. ``beside``: a second metric shown with the judged one in
    the claim table, not judged (the paper's literal slippage beside the converged slip
    distance). ``key`` names it in claims.json."""

    key: str
    metric: str
    phases: tuple[str, ...]
    text: str
    ordered: tuple[tuple[ControllerSpec, ControllerSpec], ...] = ()
    same: tuple[tuple[ControllerSpec, ControllerSpec], ...] = ()
    rates: tuple[tuple[ControllerSpec, float], ...] = ()
    calibrated: bool = False
    drops: bool = False
    beside: str | None = None


_ORDER3 = ((FIXED_LOW, DIL), (FIXED_LOW, FIXED_HIGH), (DIL, FIXED_HIGH))

PAPER_CLAIMS: tuple[Claim, ...] = (
    Claim("frequency", "frequency_straight_hz", (COURSE,),
          f"DIL raises the frequency from 0.30 Hz and settles (paper: {PAPER_FREQUENCY_HZ} Hz)",
          calibrated=True),
    Claim("lowering", "mean_frequency_hz", (STEERING, STEPS),
          "DIL lowers the frequency while steering, in the slow-motor zone and climbing",
          drops=True),
    Claim("cot", "cost_of_transport", (COURSE, SETTLED_STRAIGHT),
          "CoT lowest with the DIL, then 1.6 Hz, highest at 0.30 Hz (Fig. 4A)",
          ordered=((DIL, FIXED_LOW), (DIL, FIXED_HIGH), (FIXED_HIGH, FIXED_LOW))),
    Claim("tracking", "tracking_error_delayed", (COURSE,),
          "tracking error 0.30 Hz < DIL < 1.6 Hz (Fig. 4B)", ordered=_ORDER3),
    Claim("heading", "heading_error", (STEERING,), "heading error lowest with the DIL (Fig. 4C)",
          ordered=((DIL, FIXED_LOW), (DIL, FIXED_HIGH))),
    Claim("roll", "roll", (COURSE,), "roll 0.30 Hz < DIL < 1.6 Hz (Fig. 4D)", ordered=_ORDER3),
    Claim("tilt", "tilt", (COURSE,), "tilt 0.30 Hz < DIL < 1.6 Hz (Fig. 4E)", ordered=_ORDER3),
    # judged on the slip distance per stance, the slippage figure that converges in the
    # timestep (README, Convergence): the paper's literal one (a thresholded count of
    # contact samples) moves by +13% at 0.30 Hz between 1/480 and 1/1920 s; shown beside
    Claim("slippage", "slip_distance_m", (COURSE,),
          "slippage lowest at 0.30 Hz, DIL ~ 1.6 Hz (Fig. 4F)",
          ordered=((FIXED_LOW, DIL), (FIXED_LOW, FIXED_HIGH)), same=((DIL, FIXED_HIGH),),
          beside="slippage"),
    Claim("stuck", "stuck_risers", (STEPS,),
          "stuck on the steps in 66.67% of climbs at 1.6 Hz, never with the DIL or at 0.30 Hz "
          "(section 3.3)",
          ordered=((DIL, FIXED_HIGH), (FIXED_LOW, FIXED_HIGH)),
          rates=((FIXED_HIGH, PAPER_STUCK_RATE_HIGH), (DIL, 0.0), (FIXED_LOW, 0.0))),
)

NOISE_FLOOR_FRACTION = {"slippage": 0.032}
"""Noise floors measured elsewhere (relative): slippage 2.7-3.2% between 40 x 90 s walks
(``locoadapt physics-study``); below the 10% margin, so the margin stays 10%."""

P_CONVENTION = (
    "The paper's p-values run the other way (\"p > 0.999\" where an ordering is "
    "significant): they read as the probability that the ordering holds, i.e. one minus a "
    "one-sided p; here p is the usual two-sided p of the test, small when significant.")

MATCHED_PHASES = (SETTLED_STRAIGHT, STEERING, STEPS, COURSE)
"""The phases on which the DIL is compared with the frequency-matched controller."""


@dataclass(frozen=True)
class Variant:
    """A change of the model's uncertain constants for the sensitivity sweep (no
    relearning): the servo's position error at full PWM (None: the robot's), a factor on
    every half width of the trial variation, a factor on every geom's sliding friction
    (MuJoCo takes the larger coefficient of a contact's two geoms, so all are scaled), and
    an offset of the seed."""

    name: str
    full_pwm_error_rad: float | None = None
    variation_scale: float = 1.0
    friction_scale: float = 1.0
    seed_offset: int = 0

    @property
    def slug(self) -> str:
        return "".join(c if c.isalnum() else "_" for c in self.name.lower()).strip("_")


SENSITIVITY_VARIANTS: tuple[Variant, ...] = (
    Variant("servo error 0.18 rad", full_pwm_error_rad=0.18),
    Variant("servo error 0.26 rad", full_pwm_error_rad=0.26),
    Variant("variation x2", variation_scale=2.0),
    Variant("friction x0.7", friction_scale=0.7),
    Variant("friction x1.3", friction_scale=1.3),
    Variant("seed +1", seed_offset=1),
    Variant("seed +2", seed_offset=2),
)
"""Issue 17 item 7: full-PWM error 0.18 and 0.26 rad (0.22 in the model), the variation
ranges doubled, friction 0.7 and 1.3, and three seeds (the base run's and two more)."""
SENSITIVITY_COMMAND = "locoadapt reproduce --sensitivity --out runs/reproduce"


@dataclass(frozen=True)
class ReproduceConfig:
    """``locoadapt reproduce``: relearn the weights first (``learn``), or use the shipped
    ones; ``quick`` is the small CI version; ``trials`` per controller (None: 10, quick 2);
    trial-to-trial ``variation``; ``seed`` of the course trials; ``threads`` 0 uses every
    core; ``sensitivity``: also run :data:`SENSITIVITY_VARIANTS` (``variants``)."""

    out: Path = Path("runs/reproduce")
    quick: bool = False
    learn: bool = False
    variation: Variation = DEFAULT_VARIATION
    seed: int = 0
    threads: int = 0
    physics_timestep_s: float | None = None
    """MuJoCo timestep of the course trials (None: the robot's)."""
    trials: int | None = None
    sensitivity: bool = False
    variants: tuple[Variant, ...] = SENSITIVITY_VARIANTS
    layout: CourseLayout | None = None
    """The course (None: the paper's, or with ``quick`` :func:`quick_course`)."""
    weights: Path | None = None
    """The weights the controllers run (a weights file or folder; None: the shipped ones,
    or with ``learn`` the ones learned in this run)."""

    @property
    def n_trials(self) -> int:
        return self.trials if self.trials is not None else (2 if self.quick else 10)

    def course(self) -> CourseLayout:
        """The course the controllers run: ``layout``, else the quick or the paper's."""
        if self.layout is not None:
            return self.layout
        return quick_course() if self.quick else default_course()


# ----------------------------------------------------------------------------- running


def variant_model(task, variant: Variant, nominal_error_rad: float):
    """The task's compiled scene with ``variant``'s servo gain and friction: the servos'
    P gain is stall torque / full-PWM error, so it scales by nominal / new error (the
    position actuators' gain and bias); every geom's sliding friction x the factor."""
    model = task.build_model()
    if variant.full_pwm_error_rad is not None:
        if not variant.full_pwm_error_rad > 0:
            raise ValueError(f"full_pwm_error_rad: expected > 0, got {variant.full_pwm_error_rad}")
        k = nominal_error_rad / variant.full_pwm_error_rad
        model.actuator_gainprm[:, 0] *= k
        model.actuator_biasprm[:, 1] *= k
    if variant.friction_scale != 1.0:
        model.geom_friction[:, 0] *= variant.friction_scale
    return model


def scaled_variation(variation: Variation, scale: float) -> Variation:
    """Every half width of ``variation`` x ``scale``."""
    return Variation(**{k: v * scale for k, v in vars(variation).items()})


def run_controllers(weights: WeightSet, layout: CourseLayout, trials: int, seed: int,
                    variation: Variation, threads: int, variant: Variant | None = None,
                    progress: bool = True,
                    physics_timestep_s: float | None = None,
                    clock: PhaseClock | None = None) -> dict[str, CourseRun]:
    """The paper's three controllers, then the DIL's frequency-matched one, on ``layout``
    with the same seed (trial i = the same robot for all four), optionally in a
    sensitivity ``variant``; each controller's trials a phase of ``clock``."""
    build = None
    if variant is not None:
        seed += variant.seed_offset
        variation = scaled_variation(variation, variant.variation_scale)
        nominal = weights.robot.servo.full_pwm_error_rad
        build = (lambda task: variant_model(task, variant, nominal))  # noqa: E731
    runs: dict[str, CourseRun] = {}

    def one(controller: ControllerSpec) -> None:
        with clock.phase(f"course: {controller.label} ({trials} trials)") if clock \
                else contextlib.nullcontext():
            runs[controller.label] = run_course(
                CourseConfig(controller=controller, trials=trials, seed=seed,
                             variation=variation, threads=threads,
                             physics_timestep_s=physics_timestep_s),
                weights, layout, progress=progress,
                build_model=build)

    for controller in CONTROLLERS:
        one(controller)
    one(matched_to(runs[DIL.label]))
    return runs


def _window_mean(run: CourseRun, i: int, lo: float, hi: float) -> float | None:
    end = int(run.end_tick[i])
    prog, freq = run["progress_m"][i, :end], run["frequency_hz"][i, :end]
    mask = (prog >= lo) & (prog < hi)
    if run.result.unstable[i] or mask.sum() < 2:
        return None
    return float(freq[mask].mean())


def frequency_windows(run: CourseRun) -> dict[str, list[float | None]]:
    """Per trial, the mean CPG frequency in the windows of the within-trial drops: the
    settled straight, the steering phase, the 1.5 m before the slow-motor zone, the zone,
    the 1.5 m after it, the approach to the steps, the steps, the finish after them
    (by the trial's progress along the path; None where it never got there)."""
    layout = run.layout
    sec = {z.name: z for z in layout.sections}
    phase_span: dict[str, tuple[float, float]] = {}
    for z in layout.sections:
        lo, hi = phase_span.get(z.phase or z.name, (z.start_m, z.end_m))
        phase_span[z.phase or z.name] = (min(lo, z.start_m), max(hi, z.end_m))
    windows: dict[str, tuple[float, float]] = {}
    for name in (SETTLED_STRAIGHT, STEERING, STEPS):
        if name in phase_span:
            windows[name] = phase_span[name]
    if layout.slow_zones:
        zone = layout.slow_zones[0]
        windows["before slow zone"] = (zone.start_m - SLOW_ZONE_LEAD_M, zone.start_m)
        windows["slow zone"] = (zone.start_m, zone.end_m)
        windows["after slow zone"] = (zone.end_m, zone.end_m + SLOW_ZONE_LEAD_M)
    for name in ("approach", "finish"):
        if name in sec:
            windows[name] = (sec[name].start_m, sec[name].end_m)
    return {name: [_window_mean(run, i, lo, hi) for i in range(run.config.trials)]
            for name, (lo, hi) in windows.items()}


def collect(runs: Mapping[str, CourseRun]) -> dict[str, Any]:
    """What the verdicts are computed from (JSON-able): per controller the summary (every
    metric per phase and trial, the variation drawn), the DIL's frequency windows, and the
    matched controller's per-trial frequencies."""
    dil = runs[DIL.label]
    matched = runs.get(MATCHED_LABEL)
    return {"trials": dil.config.trials, "seed": dil.config.seed,
            "summary": {label: summarize(run) for label, run in runs.items()},
            "windows": frequency_windows(dil),
            "matched_hz": None if matched is None
            else list(matched.config.controller.trial_frequencies_hz)}


def check_paired(summary: Mapping[str, Any]) -> int:
    """Trial i must be the same robot for every controller: the same number of trials and
    the same variation drawn per trial (the seed fixes the rest). Returns the number of
    trials; ValueError naming the controller that differs."""
    labels = list(summary)
    ref = summary[labels[0]]
    n = len(ref[COURSE]["speed_mps"]["values"])
    for lab in labels[1:]:
        s = summary[lab]
        if len(s[COURSE]["speed_mps"]["values"]) != n:
            raise ValueError(f"controller {lab}: {len(s[COURSE]['speed_mps']['values'])} "
                             f"trials, {labels[0]} has {n}: the trials are not paired")
        if s.get("variation") != ref.get("variation"):
            raise ValueError(f"controller {lab}: its trials drew another variation than "
                             f"{labels[0]}'s: trial i is not the same robot, the design is "
                             f"not paired")
    return n


# ----------------------------------------------------------------------------- judging


@dataclass
class Row:
    """One paired comparison: ``a`` vs ``b`` on ``metric`` in ``phase``, in ``family``;
    ``relation`` "<" (the paper finds a < b), "~" (no difference) or "vs" (no claim: the
    DIL against the matched controller, or a recovery); the test's numbers in ``t``."""

    family: str
    claim: str
    phase: str
    a: str
    b: str
    relation: str
    metric: str
    t: st.Paired

    @property
    def key(self) -> str:
        return f"{self.claim} | {self.phase} | {self.a} {self.relation} {self.b}"

    @property
    def verdict(self) -> str | None:
        if self.relation == "<":
            return st.ordering_verdict(self.t)
        if self.relation == "~":
            return st.same_verdict(self.t)
        return None

    def to_json(self) -> dict[str, Any]:
        t = self.t
        return {"key": self.key, "family": self.family, "claim": self.claim,
                "phase": self.phase, "a": self.a, "b": self.b, "relation": self.relation,
                "metric": self.metric, "n": t.n, "mean_a": t.mean_a, "mean_b": t.mean_b,
                "diff": _num(t.diff), "ci": [_num(t.ci[0]), _num(t.ci[1])],
                "rank_biserial": _num(t.effect_r), "sd_diff": _num(t.sd_diff),
                "p": _num(t.p), "p_holm": _num(t.p_adjusted),
                "p_mann_whitney": _num(t.p_mann_whitney), "margin": _num(t.margin),
                "p_tost": _num(t.p_tost), "verdict": self.verdict}


@dataclass(frozen=True)
class RateRow:
    """A count judged against the paper's rate, with the trial as the unit."""

    claim: str
    controller: str
    paper_rate: float
    rate: st.Rate

    @property
    def key(self) -> str:
        return f"{self.claim} | rate | {self.controller}"

    @property
    def verdict(self) -> str:
        return st.rate_verdict(self.rate, self.paper_rate)


@dataclass
class ClaimResult:
    claim: Claim
    rows: list[Row] = field(default_factory=list)
    rates: list[RateRow] = field(default_factory=list)

    @property
    def verdict(self) -> str:
        return st.claim_verdict([r.verdict for r in self.rows if r.verdict is not None]
                                + [r.verdict for r in self.rates], self.claim.calibrated)


@dataclass
class Judgement:
    """Every comparison of a run: the claims (family "claims" and, for the frequency
    drops, "frequency drops"), the recoveries, and the DIL against the matched controller."""

    trials: int
    claims: list[ClaimResult]
    drops: list[Row]
    matched: list[Row]
    stuck_trials: dict[str, tuple[int, int]]
    fisher: dict[str, float]

    def verdicts(self) -> dict[str, str]:
        """Comparison key -> verdict, and ``claim:KEY`` -> the claim's verdict."""
        out = {f"claim:{c.claim.key}": c.verdict for c in self.claims}
        for c in self.claims:
            out.update({r.key: r.verdict for r in c.rows if r.verdict is not None})
            out.update({r.key: r.verdict for r in c.rates})
        return out


def _num(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _values(summary: Mapping[str, Any], label: str, phase: str, metric: str
            ) -> list[float | None]:
    entry = summary.get(label, {}).get(phase, {}).get(metric)
    n = len(summary[label][COURSE]["speed_mps"]["values"])
    return [None] * n if entry is None else list(entry["values"])


DROPS = (
    ("steering vs settled straight", STEERING, SETTLED_STRAIGHT, "<"),
    ("slow zone vs the 1.5 m before it", "slow zone", "before slow zone", "<"),
    ("steps vs approach", STEPS, "approach", "<"),
    ("1.5 m after the slow zone vs the zone (recovery)", "after slow zone", "slow zone", "vs"),
    ("finish vs steps (recovery)", "finish", STEPS, "vs"),
)
"""The DIL's within-trial frequency comparisons: (name, later window, earlier window,
relation), each tested on later - earlier. For a drop the paper's claim is later <
earlier; a recovery (no claim of the paper) is a rise: a positive difference."""


def judge(data: Mapping[str, Any]) -> Judgement:
    """Every verdict of a run's data (:func:`collect`), Holm-corrected within each family."""
    summary = data["summary"]
    n = check_paired(summary)
    claims = [ClaimResult(c) for c in PAPER_CLAIMS]
    drops: list[Row] = []
    windows = data.get("windows") or {}
    for name, later, earlier, rel in DROPS:
        if later in windows and earlier in windows:
            t = st.paired(windows[later], windows[earlier])
            drops.append(Row(FAMILY_DROPS, "lowering", name, later, earlier, rel,
                             "mean_frequency_hz", t))
    for res in claims:
        c = res.claim
        if c.drops:
            res.rows = [r for r in drops if r.relation == "<"]
            continue
        for phase in c.phases:
            for pairs, rel in ((c.ordered, "<"), (c.same, "~")):
                for a, b in pairs:
                    if a.label not in summary or b.label not in summary:
                        continue
                    xa = _values(summary, a.label, phase, c.metric)
                    xb = _values(summary, b.label, phase, c.metric)
                    if c.metric == "stuck_risers":
                        t = st.paired(xa, xb, margin=STUCK_MARGIN_RISERS)
                    else:
                        t = st.paired(xa, xb, noise_floor_fraction=NOISE_FLOOR_FRACTION.get(
                            c.metric, 0.0))
                    res.rows.append(Row(FAMILY_CLAIMS, c.key, phase, a.label, b.label, rel,
                                        c.metric, t))
        for ctrl, paper_rate in c.rates:
            if ctrl.label in summary:
                res.rates.append(RateRow(c.key, ctrl.label, paper_rate,
                                         st.rate(_values(summary, ctrl.label, STEPS,
                                                         "stuck_rate"))))
    st.adjust([r.t for res in claims if not res.claim.drops for r in res.rows])
    st.adjust([r.t for r in drops])
    matched: list[Row] = []
    if MATCHED_LABEL in summary:
        for c in PAPER_CLAIMS:
            if c.calibrated or c.drops:
                continue
            phases = (STEPS,) if c.metric == "stuck_risers" else MATCHED_PHASES
            for phase in phases:
                xa = _values(summary, DIL.label, phase, c.metric)
                xb = _values(summary, MATCHED_LABEL, phase, c.metric)
                margin = STUCK_MARGIN_RISERS if c.metric == "stuck_risers" else None
                matched.append(Row(FAMILY_MATCHED, c.key, phase, DIL.label, MATCHED_LABEL,
                                   "vs", c.metric, st.paired(xa, xb, margin=margin)))
        st.adjust([r.t for r in matched])
    stuck_trials, fisher = {}, {}
    for lab in summary:
        v = [x for x in _values(summary, lab, STEPS, "stuck_risers") if x is not None]
        stuck_trials[lab] = (int(sum(x > 0 for x in v)), len(v))
    for a, b in ((DIL, FIXED_HIGH), (FIXED_LOW, FIXED_HIGH), (DIL, FIXED_LOW)):
        if a.label in stuck_trials and b.label in stuck_trials:
            fisher[f"{a.label} vs {b.label}"] = st.fisher_p(*stuck_trials[a.label],
                                                           *stuck_trials[b.label])
    return Judgement(n, claims, drops, matched, stuck_trials, fisher)


def matched_class(r: Row) -> str:
    """DIL vs matched in words (:func:`locoadapt.experiments.stats.difference_word`)."""
    return st.difference_word(r.t)


def adaptation_sentence(j: Judgement, claim: ClaimResult) -> tuple[str, str]:
    """One sentence on what adaptation adds beyond the frequency it settles at, for a
    claim (lower is better for every metric of the paper's), and a short form. Judged on
    the phases; the whole course is named apart, since it includes the DIL's rise from
    0.30 Hz, during which it walks slower than the matched controller."""
    rows = [r for r in j.matched if r.claim == claim.claim.key]
    c = claim.claim
    if c.calibrated:
        return ("The settled frequency is what the matched controller holds; it is "
                "calibrated, not a result.", "n/a (calibrated)")
    if c.drops:
        d = [r for r in claim.rows if np.isfinite(r.t.diff)]
        if not d:
            return "No drop was measurable in this run.", "not testable"
        txt = "; ".join(f"{r.phase}: {r.t.diff:+.3f} Hz [{r.t.ci[0]:+.3f}, {r.t.ci[1]:+.3f}]"
                        for r in d)
        return (f"The matched controller cannot change its frequency; the DIL's own "
                f"within-trial changes are {txt}.", "the drops themselves")
    if not rows:
        return "The matched controller was not run.", "not run"
    by = {r.phase: matched_class(r) for r in rows if r.phase != COURSE}
    whole = next((matched_class(r) for r in rows if r.phase == COURSE), None)
    groups: dict[str, list[str]] = {}
    for phase, k in by.items():
        groups.setdefault(k, []).append(phase)
    words = {"lower": "lower than the matched fixed controller on",
             "slightly lower": "lower by less than the margin on",
             "higher": "higher on", "slightly higher": "higher by less than the margin on",
             "equivalent": "equivalent within the margin on",
             "indistinguishable": "not distinguishable on", "not testable": "not testable on"}
    what = "; ".join(f"{words[k]} {', '.join(groups[k])}" for k in words if k in groups)
    vs_fixed = [r for r in claim.rows if DIL.label in (r.a, r.b)]
    dil_wins_fixed = any(r.verdict == st.REPRODUCED and r.a == DIL.label for r in vs_fixed)
    if "lower" in groups:
        tail = "adaptation adds a lower value there, beyond its settled frequency"
        short = f"lower on {', '.join(groups['lower'])}"
    elif "slightly lower" in groups:
        tail = ("adaptation adds a small improvement there (below the 10% margin), beyond "
                "its settled frequency")
        short = f"slightly lower on {', '.join(groups['slightly lower'])}"
    elif "higher" in groups or "slightly higher" in groups:
        tail = "adaptation costs there, against its own settled frequency held fixed"
        short = "higher on " + ", ".join(groups.get("higher", []) +
                                         groups.get("slightly higher", []))
    elif dil_wins_fixed:
        tail = ("the DIL's advantage exists only against the two far-away fixed frequencies: "
                "its settled frequency, held fixed, does as well")
        short = "none (only vs the far-away fixed ones)"
    else:
        tail = "nothing measurable is added beyond the settled frequency"
        short = "none measured"
    course = (f" (On the whole course, which includes the DIL's rise from 0.30 Hz, it is "
              f"{whole}.)" if whole else "")
    return f"The DIL's {c.metric} is {what}: {tail}.{course}", short


# ----------------------------------------------------------------------------- the run


def reproduce(cfg: ReproduceConfig) -> Path:
    """The whole paper: weights, the course controllers, the verdicts, figures, report.md
    and claims.json (returns report.md's path); with ``cfg.sensitivity`` the variants too."""
    from locoadapt.io import deferred_interrupts

    out = cfg.out
    t0 = time.perf_counter()
    clock = PhaseClock()
    if cfg.learn:
        weights = learn_all(out, cfg.quick, cfg.threads, clock)
        source = f"learned in this run ({out}/learn-*)"
        learn_dirs = [out / f"learn-{t.name}" for t in learning_order()]
    else:
        weights, source = given_weights(cfg)
        learn_dirs = []
        print(f"using the given weights: {cfg.weights}" if cfg.weights is not None else
              f"using the shipped weights: {shipped_weights_dir()} (--learn relearns them)")
    trials = cfg.n_trials
    layout = cfg.course()
    key = variant_key(cfg, layout, Variant("base"), weights)
    data = None if cfg.learn else saved_base(out, key)
    if data is not None:
        print(f"the course trials of {out / 'data.json'} (the same settings and weights) "
              f"are reused; delete it to run them again")
    else:
        runs = run_controllers(weights, layout, trials, cfg.seed, cfg.variation, cfg.threads,
                               physics_timestep_s=cfg.physics_timestep_s, clock=clock)
        with clock.phase("course outputs (tables, figures, replay)"):
            write_outputs(out / "course", runs, layout)
        data = collect(runs)
        save_json_atomic(out / "data.json", {"key": key, "data": data})
    from locoadapt.experiments import delay

    with clock.phase("servo delay (measured response)"):
        delay.write(out / "delay", delay.measure(weights.robot))   # from the servos' response
    sens = None
    if cfg.sensitivity:
        with clock.phase(f"sensitivity ({len(cfg.variants)} variants)"):
            sens = sensitivity(cfg, weights, layout, out)
    from locoadapt.experiments.plots_course import fig4_bars

    with deferred_interrupts():
        with clock.phase("figures and report"):
            fig4_bars(out / "fig4.png",
                      {c.label: data["summary"][c.label] for c in CONTROLLERS},
                      {c.metric: c.phases[0] for c in PAPER_CLAIMS
                       if not (c.calibrated or c.drops or c.rates)})
            fig2 = _learning_figures(out, learn_dirs)
        save_json_atomic(out / "timing.json", clock.to_json())
        return write_report(out, data, cfg, weights.robot, source,
                            time.perf_counter() - t0, fig2, sens)


def given_weights(cfg: ReproduceConfig) -> tuple[WeightSet, str]:
    """The weights of a run without ``learn`` (``cfg.weights``, else the shipped ones) and
    the report's words for where they came from."""
    if cfg.weights is not None:
        return load_weights(cfg.weights), f"given ({cfg.weights})"
    return (load_shipped(), f"shipped with locoadapt ({shipped_weights_dir()}); pass --learn "
            f"to relearn")


def weights_digest(weights: WeightSet) -> str:
    """SHA-256 of the weights' values (base, then the modules by name): a saved run is
    reused only for the weights it ran."""
    h = hashlib.sha256(np.ascontiguousarray(weights.base, dtype=np.float64).tobytes())
    for name in sorted(weights.modules):
        h.update(name.encode())
        h.update(np.ascontiguousarray(weights.modules[name], dtype=np.float64).tobytes())
    return h.hexdigest()


def saved_base(out: Path, key: Mapping[str, Any]) -> dict[str, Any] | None:
    """The data of ``out``'s earlier run when it was made with ``key`` (the same settings,
    course and weights) and its course outputs are there; else None."""
    path = out / "data.json"
    if not (path.exists() and (out / "course" / "summary.json").exists()):
        return None
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return saved.get("data") if isinstance(saved, dict) and saved.get("key") == key else None


def write_report(out: Path, data: Mapping[str, Any], cfg: ReproduceConfig, robot, source: str,
                 wall_s: float, fig2: list[str], sens) -> Path:
    """Judge ``data`` (and the sensitivity variants ``sens``) and write claims.json,
    verdicts.json and report.md; returns report.md's path."""
    j = judge(data)
    robust = robustness(j, sens)
    bound = dil_rise_bound_s(robot.dil, robot.control_rate_hz)
    standby = robot.motor_model.standby_power_w(robot.n_joints)
    table = claims_table(data, j, robust, cfg, sens)
    save_json_atomic(out / "claims.json", table)
    save_json_atomic(out / "verdicts.json", {
        "claims": [{"key": c.claim.key, "verdict": c.verdict,
                    "comparisons": [r.to_json() for r in c.rows]} for c in j.claims],
        "matched": [r.to_json() for r in j.matched],
        "frequency_drops": [r.to_json() for r in j.drops],
        "sensitivity": None if sens is None else {v.name: vj.verdicts() for v, vj in sens}})
    report = render_report(data, j, source, wall_s, fig2, cfg, bound, standby, robust, sens,
                           table)
    report += "\n".join(["", "## Calibrations (not reproductions)", "",
                          *calibration_lines(robot.calibrations), ""])
    timing = out / "timing.json"                # written by reproduce (kept by a rejudge)
    if timing.exists():
        report += "\n".join(["", *phases.render(json.loads(timing.read_text()))])
    measured = out / "delay" / "delay.json"     # written by reproduce (absent: rejudge only)
    if measured.exists():
        from locoadapt.experiments import delay

        report += "\n".join(["", delay.render(json.loads(measured.read_text()))
                              .replace("# ", "## ", 1),
                              "![servo response](delay/servo_response.png)", ""])
    return write_text_atomic(out / "report.md", report)


def rejudge(cfg: ReproduceConfig) -> Path:
    """Judge a finished run again without simulating (after the verdict code changed):
    ``cfg.out``'s data.json and whichever sensitivity variants of ``cfg.variants`` were
    saved there with the same settings; rewrites claims.json, verdicts.json, report.md."""
    from locoadapt.io import deferred_interrupts

    out = cfg.out
    saved = json.loads((out / "data.json").read_text())
    layout = cfg.course()
    weights, _ = given_weights(cfg)
    if saved.get("key") != variant_key(cfg, layout, Variant("base"), weights):
        raise UserError(f"{out / 'data.json'}: made with other settings (seed, trials, "
                        f"variation, course, timestep or weights) than these")
    sens = []
    for v in cfg.variants:
        path = out / "sensitivity" / f"{v.slug}.json"
        if path.exists():
            s = json.loads(path.read_text())
            if s.get("key") == variant_key(cfg, layout, v, weights):
                sens.append((v, judge(s["data"])))
    fig2 = ["fig2_learning.png"] if (out / "fig2_learning.png").exists() else []
    with deferred_interrupts():
        return write_report(out, saved["data"], cfg, weights.robot,
                            f"as in the run that wrote {out / 'data.json'} (judged again)",
                            float("nan"), fig2, sens or None)


QUICK_STRAIGHT_M = 3.0
"""``--quick``'s straight (its last :data:`QUICK_SETTLED_M` the settled straight), in m."""
QUICK_SETTLED_M = 1.5
QUICK_MAX_TIME_S = 165.0
"""``--quick``'s time limit in s: on the quick course (shipped weights, seed 0, 2 trials)
the DIL finishes in about 116 s, the frequency-matched controller in about 141 s and
1.60 Hz in about 58 s; the 0.30 Hz controller (about 0.07 m/s) runs to the limit without
finishing, so the limit is most of the quick run's simulation time (the earlier 8 m
straight and 300 s simulated about a third more)."""


def quick_course() -> CourseLayout:
    """``--quick``: a smoke test of the whole pipeline on a short course (3 m straight,
    165 s; the 0.30 Hz controller does not reach the finish in it, nor did it in the
    earlier 8 m / 300 s version)."""
    return default_course(straight_m=QUICK_STRAIGHT_M, settled_m=QUICK_SETTLED_M,
                          max_time_s=QUICK_MAX_TIME_S)


def variant_key(cfg: ReproduceConfig, layout: CourseLayout, v: Variant, weights: WeightSet
                ) -> dict[str, Any]:
    """What a saved run's trials depend on (as JSON reads it back): the variant, trials,
    seed, variation, learning, course, physics timestep and the weights' digest."""
    return json.loads(json.dumps({"variant": vars(v), "trials": cfg.n_trials, "seed": cfg.seed,
            "variation": vars(cfg.variation), "learn": cfg.learn,
            "layout": json.loads(json.dumps(layout.to_json())),
            "physics_timestep_s": cfg.physics_timestep_s,
            "weights": weights_digest(weights)}))


def sensitivity(cfg: ReproduceConfig, weights: WeightSet, layout: CourseLayout, out: Path
                ) -> list[tuple[Variant, Judgement]]:
    """The claim table of every variant of ``cfg.variants`` (no relearning), each judged
    like the base run. Each variant's data goes to ``OUT/sensitivity/SLUG.json`` as it
    finishes; a rerun into the same folder with the same settings reuses them (a killed
    sweep continues where it stopped)."""
    done = []
    for v in cfg.variants:
        path = out / "sensitivity" / f"{v.slug}.json"
        key = variant_key(cfg, layout, v, weights)
        data = None
        if path.exists():
            try:
                saved = json.loads(path.read_text())
                data = saved["data"] if saved.get("key") == key else None
            except (OSError, ValueError, KeyError, TypeError):
                data = None
        if data is None:
            print(f"sensitivity: {v.name}")
            runs = run_controllers(weights, layout, cfg.n_trials, cfg.seed, cfg.variation,
                                   cfg.threads, variant=v,
                                   physics_timestep_s=cfg.physics_timestep_s)
            data = collect(runs)
            save_json_atomic(path, {"key": key, "data": data})
        done.append((v, judge(data)))
    return done


def robustness(j: Judgement, sens: Sequence[tuple[Variant, Judgement]] | None
               ) -> dict[str, tuple[int, int]]:
    """Comparison or claim key -> (variants in which its verdict is the base run's, variants
    run); empty when no sensitivity sweep ran."""
    if not sens:
        return {}
    base = j.verdicts()
    out = {}
    for key, verdict in base.items():
        held = sum(vj.verdicts().get(key) == verdict for _, vj in sens)
        out[key] = (held, len(sens))
    return out


def _robust(robust: Mapping[str, tuple[int, int]], key: str) -> str:
    if key not in robust:
        return "not run"
    k, n = robust[key]
    return f"{k} of {n}"


def _g(x: float | None, digits: int = 3) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _here(data: Mapping[str, Any], j: Judgement, res: ClaimResult) -> str:
    """The claim's measured figures, short (for the claim table)."""
    c, summary = res.claim, data["summary"]
    if c.calibrated:
        v = [x for x in _values(summary, DIL.label, COURSE, c.metric) if x is not None]
        if not v:
            return "-"
        lo, hi = st.bootstrap_ci(v)
        return f"DIL {np.mean(v):.2f} Hz [{lo:.2f}, {hi:.2f}]"
    if c.drops:
        return "; ".join(f"{r.phase.split(' vs ')[0]} {r.t.diff:+.3f} Hz" for r in res.rows
                         if np.isfinite(r.t.diff)) or "-"
    if c.rates:
        return "trials with a stuck riser: " + ", ".join(
            f"{lab} {k}/{n}" for lab, (k, n) in j.stuck_trials.items())
    phase = c.phases[0]
    labels = [x.label for x in CONTROLLERS] + [MATCHED_LABEL]

    def figures(metric: str) -> str:
        parts = []
        for lab in labels:
            if lab in summary:
                e = summary[lab].get(phase, {}).get(metric) or {}
                parts.append(f"{lab} {_g(e.get('mean'))}")
        return ", ".join(parts)

    text = f"{phase}: " + figures(c.metric)
    if c.beside is not None:
        text = (f"{phase}, {c.metric}: {figures(c.metric)}; the paper's {c.beside} (not "
                f"judged): {figures(c.beside)}")
    return text


def claims_table(data: Mapping[str, Any], j: Judgement, robust: Mapping[str, tuple[int, int]],
                 cfg: ReproduceConfig, sens) -> dict[str, Any]:
    """The claim table as data (claims.json; the README's table is rendered from it)."""
    rows = []
    for res in j.claims:
        _, short = adaptation_sentence(j, res)
        rows.append({"key": res.claim.key, "claim": res.claim.text, "here": _here(data, j, res),
                     "verdict": res.verdict, "beyond_matched": short,
                     "robustness": _robust(robust, f"claim:{res.claim.key}")})
    return {"format": "locoadapt-claims-1", "seed": cfg.seed, "trials": j.trials,
            "quick": cfg.quick,
            "variants": None if sens is None else [v.name for v, _ in sens],
            "claims": rows}


README_BEGIN = "<!-- reproduce-table:begin (generated by `locoadapt reproduce --update-readme`) -->"
README_END = "<!-- reproduce-table:end -->"


def render_table(table: Mapping[str, Any]) -> str:
    """The Markdown claim table of a claims.json (the README's and the report's)."""
    lines = ["| paper's claim | here | verdict | DIL beyond its settled frequency (vs matched) "
             "| robustness |", "|---|---|---|---|---|"]
    for r in table["claims"]:
        cells = [r["claim"], r["here"], f"**{r['verdict']}**", r["beyond_matched"],
                 r["robustness"]]
        lines.append("| " + " | ".join(str(x).replace("|", "/") for x in cells) + " |")
    variants = table.get("variants")
    lines.append("")
    lines.append(f"Robustness: in how many of the sensitivity variants the claim's verdict is "
                 f"this run's ({'; '.join(variants)})." if variants else
                 f"Robustness: the sensitivity sweep did not run for this table "
                 f"(`{SENSITIVITY_COMMAND}`).")
    return "\n".join(lines)


def read_claims(path: Path) -> dict[str, Any]:
    """A claims.json, checked (UserError naming the file and what is wrong)."""
    try:
        table = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UserError(f"claims file {path}: not found (run `locoadapt reproduce` first)"
                        ) from None
    except (OSError, ValueError) as err:
        raise UserError(f"claims file {path}: not readable JSON ({err})") from None
    if not isinstance(table, dict) or table.get("format") != "locoadapt-claims-1":
        raise UserError(f"claims file {path}: field 'format': expected 'locoadapt-claims-1'")
    rows = table.get("claims")
    need = ("claim", "here", "verdict", "beyond_matched", "robustness")
    if not isinstance(rows, list) or not all(isinstance(r, dict) and all(
            isinstance(r.get(k), str) for k in need) for r in rows):
        raise UserError(f"claims file {path}: field 'claims': expected a list of rows with "
                        f"the text fields {', '.join(need)}")
    bad = [r["verdict"] for r in rows if r["verdict"] not in st.VERDICTS]
    if bad:
        raise UserError(f"claims file {path}: field 'claims[].verdict': expected one of "
                        f"{', '.join(st.VERDICTS)}, got {bad[0]!r}")
    return table


def readme_table(readme_text: str, name: str = "README.md") -> str:
    """The text between the README's table markers (UserError if they are missing)."""
    if README_BEGIN not in readme_text or README_END not in readme_text:
        raise UserError(f"{name}: no generated claim table (the markers {README_BEGIN!r} and "
                        f"{README_END!r})")
    return readme_text.split(README_BEGIN, 1)[1].split(README_END, 1)[0].strip("\n")


README_CLAIMS_COPY = Path("docs") / "reproduce_claims.json"
"""Where the README's table's source is kept, next to the README (the test of the README
renders it and compares)."""


def update_readme(claims_path: Path, readme: Path) -> Path:
    """Render ``claims_path`` into ``readme`` between the markers and keep a copy of it at
    ``README_CLAIMS_COPY`` beside the README."""
    table = read_claims(claims_path)
    text = readme.read_text()
    readme_table(text, str(readme))
    head, rest = text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    save_json_atomic(readme.parent / README_CLAIMS_COPY, table)
    return write_text_atomic(readme, f"{head}{README_BEGIN}\n{render_table(table)}\n"
                                     f"{README_END}{tail}")


# ----------------------------------------------------------------------------- helpers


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


def learn_all(out: Path, quick: bool, threads: int,
              clock: PhaseClock | None = None) -> WeightSet:
    """Learn the base (walk), then each module's task (steer, climb) on the frozen base
    (:func:`~locoadapt.tasks.learning_order`); return the combined weights. Each task is a
    phase of ``clock``."""
    from locoadapt.experiments.learn import LearnConfig, run_learning

    clock = clock or PhaseClock()
    kw = dict(iterations=3, rollouts=4, runs=1) if quick else {}
    base_task, *module_tasks = learning_order()

    def learn(cfg: LearnConfig):
        with clock.phase(f"learn {cfg.task} ({cfg.runs} runs x {cfg.iterations} iterations "
                         f"x {cfg.rollouts} rollouts)"):
            return run_learning(cfg, out / f"learn-{cfg.task}", threads)

    base = learn(LearnConfig(task=base_task.name, **kw))
    base_path = str(out / f"learn-{base_task.name}" / "weights.json")
    learned = [(t.learns, learn(LearnConfig(task=t.name, base=base_path, **kw)))
               for t in module_tasks]
    combined = merge_learned(base, learned)
    combined.meta = {"task": "combined", "created_by": "locoadapt reproduce --learn"}
    combined.save(out / "weights_combined.json")
    return combined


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




# ----------------------------------------------------------------------------- the report


def _fmt(v: dict | None, digits: int = 4) -> str:
    if not v or v.get("mean") is None:
        return "-"
    return f"{v['mean']:.{digits}g} ± {v['std']:.2g}"


def _p(p: float | None) -> str:
    return "-" if p is None or not np.isfinite(p) else f"{p:.2g}"


def _diff(t: st.Paired) -> str:
    if not np.isfinite(t.diff):
        return "-"
    return f"{t.diff:+.3g} [{t.ci[0]:+.3g}, {t.ci[1]:+.3g}]"


def _method(j: Judgement, n_sens: int) -> list[str]:
    """How the claims are judged, stated before any number."""
    fam = "; ".join(f"**{k}** ({v}, {n} tests)" for (k, v), n in zip(
        FAMILIES.items(), (sum(len(c.rows) for c in j.claims if not c.claim.drops),
                           len(j.drops), len(j.matched)), strict=True))
    return [
        "## How the claims are judged (stated before the numbers)", "",
        f"- **Paired design**: every controller ran the same seed; the variation draw "
        f"comes first, so trial i is the same robot (friction, servo strengths and speeds, "
        f"trunk mass, start pose, joint perturbation, sensor noise) for every controller. "
        f"Checked in the code: the {j.trials} drawn variations are identical for all "
        f"controllers (`check_paired`).",
        "- **Primary test**: two-sided Wilcoxon signed-rank test on the per-trial "
        "differences a - b (exact over every sign flip up to 16 pairs; zero differences "
        "dropped). Mann-Whitney U (two-sided, as if unpaired) is a secondary column.",
        f"- **Correction**: Holm's, within each family: {fam}; family-wise alpha = {ALPHA}.",
        "- **Effect size**: the mean paired difference a - b with its 95% percentile "
        f"bootstrap interval ({st.BOOTSTRAP_RESAMPLES} resamples, seed {st.BOOTSTRAP_SEED}) "
        "and the matched-pairs rank-biserial r (+1: a above b in every trial).",
        f"- **Equivalence margin** (TOST, two one-sided signed-rank tests, each at {ALPHA}): "
        f"+-{st.MARGIN_FRACTION:.0%} of the reference controller's mean (the second of the "
        f"pair), or the figure's noise floor where larger (slippage: 3.2%, smaller); stuck "
        f"risers per trial +-{STUCK_MARGIN_RISERS} (10% of a trial's 3 risers).",
        "- **Verdicts** (one per comparison, one per claim): an ordering a < b is "
        "*reproduced* when the corrected test is significant in the paper's direction, "
        "*opposite* when significant the other way, *not reproduced* when TOST puts the "
        "difference within the margin (the paper's effect is absent), else *inconclusive*; "
        "a \"no difference\" is *reproduced* when TOST shows equivalence, *not reproduced* "
        "when the corrected test shows a difference, else *inconclusive*; a rate of getting "
        "stuck, with the trial as the unit: \"never\" is *reproduced* when no trial got "
        "stuck; the paper's 66.7% of climbs is *not reproduced* when the exact 95% interval "
        "of the trials with any stuck riser lies below it (a trial's riser rate cannot "
        "exceed its chance of getting stuck at all), *reproduced* when the bootstrap "
        "interval of the per-trial riser fraction holds it; a figure set to match the paper "
        "is *calibrated*. A claim's verdict is the worst of its comparisons' (opposite, "
        "not reproduced, inconclusive): reproduced only if every comparison is.",
        "- **Robustness**: " + (f"in how many of the {n_sens} sensitivity variants "
                                f"(below) the verdict is the same." if n_sens else
                                f"the sensitivity sweep did not run with this report; "
                                f"`{SENSITIVITY_COMMAND}` runs it."),
        f"- {P_CONVENTION}", ""]


def _comparison_table(j: Judgement, robust: Mapping[str, tuple[int, int]]) -> list[str]:
    out = ["## Every comparison of the claims", "",
           "| claim | phase | comparison | n | mean a; mean b | a - b [95% CI] | r | "
           "p (signed-rank) | p (Holm) | p (Mann-Whitney) | margin | p (TOST) | verdict | "
           "robustness |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for res in j.claims:
        for r in res.rows:
            t = r.t
            out.append(
                f"| {res.claim.key} | {r.phase} | {r.a} {r.relation} {r.b} | {t.n} | "
                f"{_g(t.mean_a, 4)}; {_g(t.mean_b, 4)} | {_diff(t)} | {t.effect_r:+.2f} | "
                f"{_p(t.p)} | {_p(t.p_adjusted)} | {_p(t.p_mann_whitney)} | "
                f"{_g(t.margin, 2)} | {_p(t.p_tost)} | {r.verdict} | {_robust(robust, r.key)} |")
    return out + [""]


def _stuck_section(j: Judgement, robust: Mapping[str, tuple[int, int]]) -> list[str]:
    res = next(c for c in j.claims if c.claim.rates)
    out = ["## Getting stuck on the steps, with the trial as the unit", "",
           "| controller | trials with a stuck riser | exact 95% CI | stuck risers per "
           "trial, fraction [bootstrap 95% CI] | paper | verdict | robustness |",
           "|---|---|---|---|---|---|---|"]
    for r in res.rates:
        q = r.rate
        out.append(f"| {r.controller} | {q.trials_with} of {q.trials} | "
                   f"{q.trial_ci[0]:.2f}-{q.trial_ci[1]:.2f} | {q.per_trial_mean:.2f} "
                   f"[{q.per_trial_ci[0]:.2f}, {q.per_trial_ci[1]:.2f}] | "
                   f"{r.paper_rate:.1%} of climbs | {r.verdict} | {_robust(robust, r.key)} |")
    others = [lab for lab in j.stuck_trials if lab not in {r.controller for r in res.rates}]
    for lab in others:
        k, n = j.stuck_trials[lab]
        out.append(f"| {lab} | {k} of {n} | - | - | - | (no claim) | - |")
    out += ["", "Fisher's exact test on the trials with a stuck riser (unpaired, secondary): "
            + "; ".join(f"{k}: p {_p(p)}" for k, p in j.fisher.items())
            + ". The paired test of the stuck risers per trial is in the comparison table "
            "(claim `stuck`).", ""]
    return out


def _frequency_section(data: Mapping[str, Any], j: Judgement, rise_bound_s: float
                       ) -> list[str]:
    dil = data["summary"].get(DIL.label, {}).get(COURSE, {})
    f, rise = dil.get("frequency_straight_hz"), dil.get("rise_time_s")
    err = data["summary"].get(DIL.label, {}).get("straight", {}).get("mean_filtered_error")
    out = ["## The DIL's frequency", "",
           f"- Settled on the straight (mean of the last 2 s before the steering phase): "
           f"{_fmt(f, 3)} Hz (paper: {PAPER_FREQUENCY_HZ} Hz). **Calibrated**: the DIL's "
           f"error normalisation (mean over the joints, beta = 0.02 rad) was chosen so that "
           f"it settles near the paper's figure; it is not evidence.",
           f"- Rise time from 0.30 Hz (to 90% of the rise): {_fmt(rise, 3)} s. The paper's "
           f"gains with zero tracking error (e = -beta every tick) rise from 0.30 to "
           f"{PAPER_FREQUENCY_HZ} Hz in {rise_bound_s:.0f} s, the fastest they allow; on the "
           f"straight the DIL's filtered error averaged {_fmt(err, 3)} rad against beta = "
           f"0.02 rad.", "",
           "### Within-trial frequency changes (paired across trials, family "
           f"\"{FAMILY_DROPS}\")", "",
           "| change | n | mean later; earlier (Hz) | later - earlier, Hz [95% CI] | r | "
           "p (signed-rank) | p (Holm) | verdict |", "|---|---|---|---|---|---|---|---|"]
    for r in j.drops:
        t = r.t
        verdict = r.verdict or ("rises back" if t.significant and t.diff > 0 else
                                "falls further" if t.significant else "no change shown")
        out.append(f"| {r.phase} | {t.n} | {_g(t.mean_a, 4)}; {_g(t.mean_b, 4)} | {_diff(t)} | "
                   f"{t.effect_r:+.2f} | {_p(t.p)} | {_p(t.p_adjusted)} | {verdict} |")
    out += ["", "Recoveries are no claim of the paper (a positive difference is a rise "
            "after the zone); their verdict column says what the test shows.", ""]
    return out


def _matched_section(data: Mapping[str, Any], j: Judgement) -> list[str]:
    hz = data.get("matched_hz")
    out = ["## What adaptation adds: the DIL against its own settled frequency", ""]
    if not hz:
        return out + ["The matched controller was not run.", ""]
    out += [f"The frequency-matched fixed controller holds each DIL trial's settled straight "
            f"frequency for the whole course ({min(hz):.3f}-{max(hz):.3f} Hz over the "
            f"{len(hz)} trials), same seed, same robot. Two-sided signed-rank tests, Holm "
            f"within the family \"{FAMILY_MATCHED}\"; DIL - matched, lower is better for "
            f"every metric.", "",
            "| claim | phase | n | DIL; matched | DIL - matched [95% CI] | r | p | p (Holm) | "
            "p (TOST) | DIL is |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in j.matched:
        t = r.t
        out.append(f"| {r.claim} ({r.metric}) | {r.phase} | {t.n} | {_g(t.mean_a, 4)}; "
                   f"{_g(t.mean_b, 4)} | {_diff(t)} | {t.effect_r:+.2f} | {_p(t.p)} | "
                   f"{_p(t.p_adjusted)} | {_p(t.p_tost)} | {matched_class(r)} |")
    out += ["", "One sentence per claim:", ""]
    for res in j.claims:
        sentence, _ = adaptation_sentence(j, res)
        out.append(f"- *{res.claim.text}*: {sentence}")
    return out + [""]


def _power_section(j: Judgement) -> list[str]:
    rows = [r for c in j.claims if not c.claim.drops for r in c.rows]
    m = len(rows)

    def n_floor(m: int) -> int:
        return next(n for n in range(2, 64) if st.signed_rank_floor(n) < ALPHA / max(m, 1))

    floors = "; ".join(f"\"{name}\" ({k} tests): p < {ALPHA / max(k, 1):.2g}, from "
                       f"{n_floor(k)} pairs" for name, k in (
                           (FAMILY_CLAIMS, m), (FAMILY_DROPS, len(j.drops)),
                           (FAMILY_MATCHED, len(j.matched))) if k)
    out = ["## Power: trials needed", "",
           f"The paper's text gives no means for Fig. 4 (only p-values), so its effect "
           f"sizes are not known; the table gives the pairs a two-sided signed-rank test "
           f"needs for 80% power at alpha {ALPHA} / {m} (Holm's strictest step over the family "
           f"\"{FAMILY_CLAIMS}\"), from this run's sd of the paired "
           f"differences, for the effect measured here and for an effect the size of the "
           f"equivalence margin (paired t test's n / {st.WILCOXON_ARE:.3f}, the signed-rank "
           f"test's efficiency). Holm's first step needs, and the exact signed-rank test "
           f"(floor 2 / 2^n) can reach only with enough pairs: {floors}. This run has "
           f"{j.trials}.", "",
           "| claim | phase | comparison | sd of a - b | measured a - b | n (measured effect) "
           "| n (margin-size effect) |", "|---|---|---|---|---|---|---|"]
    alpha_m = ALPHA / max(m, 1)
    for r in rows:
        t = r.t
        n1 = st.paired_n_for_power(t.diff, t.sd_diff, alpha=alpha_m)
        n2 = st.paired_n_for_power(t.margin, t.sd_diff, alpha=alpha_m)
        out.append(f"| {r.claim} | {r.phase} | {r.a} {r.relation} {r.b} | {_g(t.sd_diff, 3)} | "
                   f"{_g(t.diff, 3)} | {'-' if n1 is None else n1} | "
                   f"{'-' if n2 is None else n2} |")
    n_stuck = st.fisher_n_for_power(PAPER_STUCK_RATE_HIGH, 0.0)
    out += ["", f"Getting stuck: to tell the paper's rate (at least 66.7% of trials with a "
            f"stuck riser at 1.6 Hz) from never (0%) with Fisher's exact test at 80% power "
            f"takes {n_stuck} trials per controller.", ""]
    too_few = [r for r in rows if (st.paired_n_for_power(r.t.margin, r.t.sd_diff,
                                                         alpha=alpha_m) or 0) > j.trials]
    out.append(f"- {len(too_few)} of {m} comparisons need more than {j.trials} trials to "
               f"detect a margin-size effect" + (": " + ", ".join(
                   f"{r.claim} {r.phase} {r.a} vs {r.b}" for r in too_few) if too_few else "")
               + ".")
    return out + [""]


def _sensitivity_section(j: Judgement, sens, robust) -> list[str]:
    out = ["## Sensitivity to the model's uncertain constants", ""]
    if not sens:
        return out + [
            f"Not run with this report. `{SENSITIVITY_COMMAND}` reruns the claim table "
            f"(no relearning) in {len(SENSITIVITY_VARIANTS)} variants: "
            + "; ".join(v.name for v in SENSITIVITY_VARIANTS)
            + " (each variant: the four controllers x the same trials; about 30 min on 2 idle "
            "cores), then fills the robustness columns. Variants already run into the same "
            "folder are reused.", ""]
    names = [v.name for v, _ in sens]
    out += ["| claim | this run | " + " | ".join(names) + " | robustness |",
            "|---|---|" + "---|" * len(names) + "---|"]
    for res in j.claims:
        k = f"claim:{res.claim.key}"
        out.append(f"| {res.claim.key} | {res.verdict} | "
                   + " | ".join(vj.verdicts().get(k, "-") for _, vj in sens)
                   + f" | {_robust(robust, k)} |")
    return out + [""]


PHASE_METRICS = ("speed_mps", "mean_frequency_hz", "cost_of_transport",
                 "cost_of_transport_electrical", "tracking_error_delayed", "tracking_error",
                 "heading_error", "roll", "tilt", "slippage")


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


def _health(summary: dict, labels: list[str], j: Judgement) -> list[str]:
    """Does the measurement test anything: trials that differ, p-values above the test's
    floor."""
    out = ["## Health of the measurement", ""]
    clones = []
    for lab in labels:
        for key in ("cost_of_transport", "tracking_error", "speed_mps"):
            e = summary[lab][COURSE].get(key)
            if e and e["mean"] and e["std"] is not None and e["std"] < 1e-3 * abs(e["mean"]):
                clones.append(f"{lab} {key}")
    out.append("- Trials that are near clones (std < 0.1% of the mean): "
               + (", ".join(clones) if clones else "none") + ".")
    rows = [r for c in j.claims for r in c.rows] + j.matched
    at_floor = [r for r in rows if r.t.n >= 2 and np.isfinite(r.t.p)
                and r.t.p <= st.signed_rank_floor(r.t.n) * 1.0001]
    out.append(f"- {len(at_floor)} of {len(rows)} signed-rank p-values sit at the test's "
               f"floor 2 / 2^n (every trial's difference of one sign): there the verdict "
               f"rests on the sign of the differences, the effect size says how large.")
    return out + [""]


def render_report(data: Mapping[str, Any], j: Judgement, source: str, wall_s: float,
                  fig2: list[str], cfg: ReproduceConfig, rise_bound_s: float,
                  standby_w: float = 0.0, robust: Mapping[str, tuple[int, int]] | None = None,
                  sens=None, table: Mapping[str, Any] | None = None) -> str:
    """The Markdown report: how the claims are judged, the claim table (the README's),
    every comparison, the stuck counts per trial, the DIL's frequency and its within-trial
    drops, the DIL against the matched controller, power, sensitivity, the per-phase
    results, the health of the measurement, and the figures."""
    robust = robust or {}
    summary = data["summary"]
    labels = [lab for lab in [c.label for c in CONTROLLERS] + [MATCHED_LABEL] if lab in summary]
    table = table or claims_table(data, j, robust, cfg, sens)
    lines = ["# locoadapt: reproduction of Thor, Strohmer & Manoonpong (2021)", ""]
    if cfg.quick:
        lines += ["**Quick run** (`--quick`): few trials on a short course; numbers are a "
                  "smoke test of the pipeline, not results.", ""]
    variation = "none" if cfg.variation.is_none else ", ".join(
        f"{k} ±{v:.3g}" for k, v in vars(cfg.variation).items())
    course = cfg.course()
    which = ("a layout file (`--layout`)" if cfg.layout is not None else
             "`--quick`'s (the paper's with a short first straight)" if cfg.quick else
             "the paper's")
    lines += [f"- Course: {which}; sections " + ", ".join(x.name for x in course.sections)
              + f"; time limit {course.max_time_s:g} s"]
    lines += [f"- Weights: {source}", f"- Course trials per controller: {j.trials} "
              f"(seed {cfg.seed}); trial-to-trial variation: {variation}; controllers: "
              + ", ".join(labels),
              f"- Wall time: {wall_s:.0f} s" if np.isfinite(wall_s) else
              "- Wall time: judged again from data.json (no simulation)", ""]
    lines += _method(j, len(sens or ()))
    lines += ["## The paper's claims", "", render_table(table), ""]
    lines += _comparison_table(j, robust)
    lines += _stuck_section(j, robust)
    lines += _frequency_section(data, j, rise_bound_s)
    lines += _matched_section(data, j)
    lines += _power_section(j)
    lines += _sensitivity_section(j, sens, robust)
    lines += _power_and_tracking(summary, labels, standby_w)
    lines += _phase_tables(summary, labels)
    lines += _health(summary, labels, j)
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
              "variation drawn per trial), `course/timeseries.csv`, `verdicts.json` (every "
              "comparison's numbers), `claims.json` (the claim table).", ""]
    return "\n".join(lines)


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


__all__ = ["CONTROLLERS", "PAPER_CLAIMS", "SENSITIVITY_VARIANTS", "Claim", "Judgement",
           "ReproduceConfig", "Variant", "check_paired", "claims_table", "collect", "judge",
           "read_claims", "readme_table", "render_report", "render_table", "reproduce",
           "robustness", "run_controllers", "sensitivity", "update_readme"]
