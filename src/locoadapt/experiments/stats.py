"""Statistics and verdicts of ``locoadapt reproduce``: paired tests on trials that share a
variation draw, effect sizes with seeded bootstrap intervals, equivalence (TOST), trial-level
counts, Holm's correction over a named family, power, and the five verdict words.

The course design is paired: every controller runs the same seed, the variation draw comes
first, so trial i is the same simulated robot (friction, servo strengths, mass, start pose,
joint perturbation, sensor noise) for every controller. The primary test of ``a`` vs ``b``
is therefore the Wilcoxon signed-rank test on the per-trial differences ``d_i = a_i - b_i``
(exact over all 2^n sign flips up to :data:`EXACT_MAX_N` non-zero differences, mid-ranks for
ties, zero differences dropped: Wilcoxon's convention); the Mann-Whitney U test of the two
samples as if unpaired is kept as a secondary column.

Verdict of a comparison (paper's ordering ``a < b``, or ``a ~ b``), with the margin ``m``
stated before any number (:func:`margin_for`):

- ordering: **reproduced** when the signed-rank test, corrected within its family, is
  significant in the paper's direction; **opposite** when it is significant the other way;
  otherwise **not reproduced** when TOST shows the difference lies within +-m (the effect
  the paper reports is absent), else **inconclusive**;
- no difference: **reproduced** when TOST shows equivalence within +-m; **not reproduced**
  when the corrected test shows a difference; else **inconclusive**;
- counts the paper gives as a rate (stuck in 66.7% of climbs at 1.6 Hz, never with the DIL):
  :func:`rate_verdict`, with the trial as the unit;
- a figure set to match the paper by a calibrated constant: **calibrated** (not evidence).

A claim's verdict is the worst of its comparisons' (opposite, then not reproduced, then
inconclusive): "reproduced" means every comparison of the claim is.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
OPPOSITE = "opposite"
INCONCLUSIVE = "inconclusive"
CALIBRATED = "calibrated"
VERDICTS = (REPRODUCED, NOT_REPRODUCED, OPPOSITE, INCONCLUSIVE, CALIBRATED)
"""The five verdict words; every claim gets exactly one."""

ALPHA = 0.05
"""Significance level: family-wise (Holm) for the tests, per side for TOST."""
MARGIN_FRACTION = 0.10
"""Equivalence margin: 10% of the reference controller's mean (the second of the pair)."""
BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of the paired differences for the 95% percentile interval of their mean."""
BOOTSTRAP_SEED = 20210
"""Seed of the bootstrap (numpy Generator): the intervals are reproducible."""
EXACT_MAX_N = 16
"""Up to this many non-zero differences the signed-rank p is exact (2^16 sign flips)."""
WILCOXON_ARE = 3.0 / math.pi
"""Asymptotic relative efficiency of the signed-rank test to the paired t test under
normality (0.955): the power analysis divides the t test's n by it."""


def holm(p: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (NaN stays NaN and is not counted in the family)."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    order = idx[np.argsort(p[idx], kind="stable")]
    m, running = len(order), 0.0
    for rank, k in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[k]))
        out[k] = running
    return out.tolist()


def mann_whitney(x: Sequence[float], y: Sequence[float]) -> float:
    """Two-sided Mann-Whitney U p-value of two samples as if unpaired; NaN if not testable
    (fewer than 2 values each, or every value equal)."""
    x, y = list(x), list(y)
    if len(x) < 2 or len(y) < 2 or np.ptp(x + y) == 0:
        return float("nan")
    return float(stats.mannwhitneyu(x, y, alternative="two-sided").pvalue)


def signed_rank_p(d: Sequence[float], alternative: str = "two-sided") -> float:
    """Wilcoxon signed-rank p-value of the differences ``d`` against a symmetric
    distribution about 0: ``alternative`` "greater" (d tends positive), "less" or
    "two-sided". Zero differences are dropped; with none left p is 1 (no evidence of a
    difference). Exact up to :data:`EXACT_MAX_N` differences, normal approximation with the
    tie-corrected variance above. NaN for no differences at all."""
    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return float("nan")
    d = d[d != 0]
    if d.size == 0:
        return 1.0
    r = stats.rankdata(np.abs(d))
    t = float(r[d > 0].sum())
    n = d.size
    if n <= EXACT_MAX_N:
        signs = np.array(list(itertools.product((0.0, 1.0), repeat=n)))
        t_all = signs @ r
        eps = 1e-9 * max(1.0, float(r.sum()))
        p_greater = float(np.mean(t_all >= t - eps))
        p_less = float(np.mean(t_all <= t + eps))
    else:
        mean, sd = n * (n + 1) / 4, math.sqrt(float(np.sum(r ** 2)) / 4)
        p_greater = float(stats.norm.sf((t - mean) / sd))
        p_less = float(stats.norm.cdf((t - mean) / sd))
    if alternative == "greater":
        return p_greater
    if alternative == "less":
        return p_less
    if alternative != "two-sided":
        raise ValueError(f"alternative: expected two-sided, greater or less, got {alternative}")
    return min(1.0, 2 * min(p_greater, p_less))


def signed_rank_floor(n: int) -> float:
    """The smallest two-sided signed-rank p that ``n`` pairs can give (all of one sign)."""
    return min(1.0, 2.0 / 2 ** n) if n > 0 else float("nan")


def tost_p(d: Sequence[float], margin: float) -> float:
    """Two one-sided signed-rank tests of ``-margin < mean(d) < margin``: the larger of the
    two one-sided p-values (equivalence at level alpha when it is below alpha). NaN when
    the margin is not positive or there are fewer than 2 differences."""
    d = np.asarray(d, dtype=float)
    if not (np.isfinite(margin) and margin > 0) or d.size < 2:
        return float("nan")
    return max(signed_rank_p(d + margin, "greater"), signed_rank_p(d - margin, "less"))


def bootstrap_ci(d: Sequence[float], seed: int = BOOTSTRAP_SEED,
                 resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95
                 ) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``d`` (seeded: reproducible)."""
    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, (resamples, d.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def rank_biserial(d: Sequence[float]) -> float:
    """Matched-pairs rank-biserial correlation (W+ - W-) / (W+ + W-), in [-1, 1]: +1 when
    every non-zero difference is positive; 0 when none is non-zero."""
    d = np.asarray(d, dtype=float)
    d = d[d != 0]
    if d.size == 0:
        return 0.0
    r = stats.rankdata(np.abs(d))
    return float((r[d > 0].sum() - r[d < 0].sum()) / r.sum())


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial interval of a rate of ``k`` in ``n``."""
    if n <= 0:
        return float("nan"), float("nan")
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def fisher_p(k_a: int, n_a: int, k_b: int, n_b: int) -> float:
    """Two-sided Fisher exact p of ``k_a`` of ``n_a`` against ``k_b`` of ``n_b``; 1 when
    both are 0 (no difference to find); NaN for an empty group."""
    if n_a <= 0 or n_b <= 0:
        return float("nan")
    if k_a + k_b == 0 or k_a + k_b == n_a + n_b:
        return 1.0
    return float(stats.fisher_exact([[k_a, n_a - k_a], [k_b, n_b - k_b]]).pvalue)


def margin_for(reference_mean: float | None, noise_floor_fraction: float = 0.0) -> float:
    """The equivalence margin: the larger of :data:`MARGIN_FRACTION` and the figure's
    relative noise floor, times |reference mean|."""
    if reference_mean is None or not np.isfinite(reference_mean):
        return float("nan")
    return max(MARGIN_FRACTION, noise_floor_fraction) * abs(float(reference_mean))


@dataclass
class Paired:
    """A paired comparison of ``a`` and ``b`` on the trials where both have a value: the
    differences ``a - b``, their mean with a bootstrap 95% interval, the rank-biserial
    effect, the signed-rank p (two-sided), Mann-Whitney p (unpaired, secondary), the
    equivalence margin and TOST p; ``p_adjusted`` is set by the family's correction."""

    n: int
    mean_a: float | None
    mean_b: float | None
    diff: float
    ci: tuple[float, float]
    effect_r: float
    sd_diff: float
    p: float
    p_mann_whitney: float
    margin: float
    p_tost: float
    p_adjusted: float = float("nan")

    @property
    def equivalent(self) -> bool:
        return bool(np.isfinite(self.p_tost) and self.p_tost < ALPHA)

    @property
    def significant(self) -> bool:
        return bool(np.isfinite(self.p_adjusted) and self.p_adjusted < ALPHA)


def paired(a: Sequence[float | None], b: Sequence[float | None], margin: float | None = None,
           noise_floor_fraction: float = 0.0) -> Paired:
    """Compare per-trial values ``a[i]`` and ``b[i]`` (same trial = same robot). Trials
    where either is None or NaN drop out as a pair. ``margin`` default: :func:`margin_for`
    of b's mean."""
    if len(a) != len(b):
        raise ValueError(f"paired samples of different lengths ({len(a)}, {len(b)}): trial i "
                         f"must be the same robot for both")
    keep = [(float(x), float(y)) for x, y in zip(a, b, strict=True)
            if x is not None and y is not None and np.isfinite(x) and np.isfinite(y)]
    xa = np.array([k[0] for k in keep])
    xb = np.array([k[1] for k in keep])
    d = xa - xb
    mean_a = float(xa.mean()) if keep else None
    mean_b = float(xb.mean()) if keep else None
    m = margin_for(mean_b, noise_floor_fraction) if margin is None else float(margin)
    return Paired(
        n=len(keep), mean_a=mean_a, mean_b=mean_b,
        diff=float(d.mean()) if keep else float("nan"),
        ci=bootstrap_ci(d), effect_r=rank_biserial(d),
        sd_diff=float(d.std(ddof=1)) if d.size > 1 else float("nan"),
        p=signed_rank_p(d) if d.size >= 2 else float("nan"),
        p_mann_whitney=mann_whitney(xa.tolist(), xb.tolist()),
        margin=m, p_tost=tost_p(d, m))


def adjust(family: Sequence[Paired]) -> None:
    """Holm's correction of the signed-rank p-values over ``family`` (in place)."""
    for t, p in zip(family, holm([t.p for t in family]), strict=True):
        t.p_adjusted = p


def ordering_verdict(t: Paired) -> str:
    """The paper finds a < b (see the module docstring)."""
    if t.significant:
        return REPRODUCED if t.diff < 0 else OPPOSITE
    if t.equivalent:
        return NOT_REPRODUCED
    return INCONCLUSIVE


def difference_word(t: Paired) -> str:
    """A comparison without a claim in words: "lower" / "higher" (Holm-significant, by more
    than the margin or not shown to be within it), "slightly lower" / "slightly higher"
    (significant and TOST-equivalent: a difference smaller than the margin), "equivalent"
    (TOST only), "indistinguishable" (neither), "not testable"."""
    if not np.isfinite(t.p):
        return "not testable"
    if t.significant:
        word = "lower" if t.diff < 0 else "higher"
        return f"slightly {word}" if t.equivalent else word
    if t.equivalent:
        return "equivalent"
    return "indistinguishable"


def same_verdict(t: Paired) -> str:
    """The paper finds no difference between a and b."""
    if t.equivalent:
        return REPRODUCED
    if t.significant:
        return NOT_REPRODUCED
    return INCONCLUSIVE


@dataclass(frozen=True)
class Rate:
    """A rate with the trial as the unit: ``trials_with`` of ``trials`` had the event (any
    stuck riser); ``per_trial``: the fraction per trial (stuck risers / risers); the exact
    interval of the trial-level rate and the bootstrap interval of the mean per-trial
    fraction."""

    trials_with: int
    trials: int
    per_trial_mean: float
    trial_ci: tuple[float, float]
    per_trial_ci: tuple[float, float]


def rate(per_trial: Sequence[float | None]) -> Rate:
    """A :class:`Rate` of per-trial fractions (None / NaN trials dropped)."""
    v = np.array([float(x) for x in per_trial if x is not None and np.isfinite(x)])
    k = int(np.sum(v > 0))
    return Rate(k, v.size, float(v.mean()) if v.size else float("nan"),
                clopper_pearson(k, v.size), bootstrap_ci(v))


def rate_verdict(r: Rate, paper_rate: float) -> str:
    """The paper's rate of an event per climb (0 for "never"), against trial-level data.

    "never" (``paper_rate`` 0): reproduced when no trial had the event, not reproduced
    otherwise. A positive rate: the riser-level rate of a trial is at most the chance that
    the trial has the event at all, so when the exact interval of the trial-level rate lies
    below the paper's rate, the paper's rate is excluded: not reproduced; reproduced when
    the bootstrap interval of the per-trial fraction contains it; otherwise (the data put
    the rate above the paper's, or cannot place it) not reproduced or inconclusive."""
    if r.trials == 0:
        return INCONCLUSIVE
    if paper_rate == 0:
        return REPRODUCED if r.trials_with == 0 else NOT_REPRODUCED
    if r.trial_ci[1] < paper_rate:
        return NOT_REPRODUCED
    lo, hi = r.per_trial_ci
    if lo - 1e-9 <= paper_rate <= hi + 1e-9:
        return REPRODUCED
    if lo - 1e-9 > paper_rate:
        return NOT_REPRODUCED
    return INCONCLUSIVE


_SEVERITY = (OPPOSITE, NOT_REPRODUCED, INCONCLUSIVE, REPRODUCED)


def claim_verdict(verdicts: Sequence[str], calibrated: bool = False) -> str:
    """One verdict for a claim: "calibrated" if its figure was set to match the paper;
    otherwise the worst of its comparisons' (opposite > not reproduced > inconclusive >
    reproduced); inconclusive with no comparison."""
    if calibrated:
        return CALIBRATED
    if not verdicts:
        return INCONCLUSIVE
    for word in _SEVERITY:
        if word in verdicts:
            return word
    raise ValueError(f"unknown verdicts {sorted(set(verdicts))}; expected {VERDICTS}")


def paired_n_for_power(effect: float, sd: float, alpha: float = ALPHA, power: float = 0.8,
                       n_max: int = 10_000) -> int | None:
    """Pairs needed for a two-sided signed-rank test at ``alpha`` to detect a mean
    difference ``effect`` with ``power``, from the paired t test's power (noncentral t)
    divided by :data:`WILCOXON_ARE`, and at least the n whose exact floor is below alpha.
    None when ``effect`` is 0 or the inputs are not finite; ``n_max + 1`` when above."""
    if not (np.isfinite(effect) and np.isfinite(sd)) or effect == 0:
        return None
    floor_n = next(n for n in range(1, 64) if signed_rank_floor(n) < alpha)
    if sd == 0:
        return floor_n
    dz = abs(effect) / sd
    for n in range(2, n_max + 1):
        crit = stats.t.ppf(1 - alpha / 2, n - 1)
        nc = dz * math.sqrt(n)
        achieved = stats.nct.sf(crit, n - 1, nc) + stats.nct.cdf(-crit, n - 1, nc)
        if achieved >= power:
            return max(floor_n, math.ceil(n / WILCOXON_ARE))
    return n_max + 1


def fisher_n_for_power(rate_a: float, rate_b: float, alpha: float = ALPHA,
                       power: float = 0.8, n_max: int = 60) -> int | None:
    """Trials per group for a two-sided Fisher exact test at ``alpha`` to tell a rate
    ``rate_a`` from ``rate_b`` with ``power`` (exact: sum over every outcome)."""
    if rate_a == rate_b:
        return None
    for n in range(2, n_max + 1):
        pa, pb = stats.binom.pmf(np.arange(n + 1), n, rate_a), stats.binom.pmf(
            np.arange(n + 1), n, rate_b)
        achieved = sum(pa[i] * pb[j] for i in range(n + 1) for j in range(n + 1)
                       if pa[i] * pb[j] > 1e-12 and fisher_p(i, n, j, n) < alpha)
        if achieved >= power:
            return n
    return n_max + 1


__all__ = ["ALPHA", "CALIBRATED", "INCONCLUSIVE", "MARGIN_FRACTION", "NOT_REPRODUCED",
           "OPPOSITE", "Paired", "REPRODUCED", "Rate", "VERDICTS", "adjust", "bootstrap_ci",
           "claim_verdict", "clopper_pearson", "fisher_n_for_power", "fisher_p", "holm",
           "mann_whitney", "margin_for", "ordering_verdict", "paired", "paired_n_for_power",
           "rank_biserial", "rate", "rate_verdict", "same_verdict", "signed_rank_floor",
           "signed_rank_p", "tost_p"]
