"""The statistics of the verdicts on samples of known structure: the exact signed-rank
test against scipy's, Holm, TOST, the bootstrap's seed, exact intervals, power."""

import numpy as np
import pytest
from scipy import stats as sps

from locoadapt.experiments import stats as st


def test_signed_rank_matches_scipy_exact_without_ties():
    rng = np.random.default_rng(3)
    for n in (4, 7, 10, 13):
        d = rng.normal(0.4, 1.0, n)
        for alt in ("two-sided", "greater", "less"):
            assert st.signed_rank_p(d, alt) == pytest.approx(
                sps.wilcoxon(d, alternative=alt, method="exact").pvalue, rel=1e-9)


def test_signed_rank_edge_cases():
    assert st.signed_rank_p(np.zeros(10)) == 1.0        # identical pairs: no evidence
    assert np.isnan(st.signed_rank_p([]))
    assert st.signed_rank_p(np.ones(10)) == pytest.approx(st.signed_rank_floor(10))
    assert st.signed_rank_floor(10) == pytest.approx(2 / 1024)
    # ties (mid-ranks) and a large sample (normal approximation) stay in (0, 1]
    assert 0 < st.signed_rank_p([1, 1, 1, -1, 2, 2]) <= 1
    big = np.random.default_rng(0).normal(0.5, 1.0, 40)
    assert st.signed_rank_p(big) == pytest.approx(
        sps.wilcoxon(big, method="approx").pvalue, rel=1e-6)
    with pytest.raises(ValueError, match="alternative"):
        st.signed_rank_p([1.0, 2.0], "bigger")


def test_holm_and_mann_whitney():
    np.testing.assert_allclose(st.holm([0.01, 0.04, 0.03, float("nan")])[:3],
                               [0.03, 0.06, 0.06])
    assert np.isnan(st.holm([float("nan")])[0])
    assert st.mann_whitney(list(range(10)), list(range(10, 20))) < 1e-3
    assert np.isnan(st.mann_whitney([1.0, 1.0], [1.0, 1.0]))


def test_tost_margin_and_bootstrap_seed():
    d = np.array([0.05, -0.04, 0.03, -0.02, 0.01, 0.02, -0.03, 0.04, -0.01, 0.0])
    assert st.tost_p(d, 1.0) < 0.05                     # well inside +-1
    assert st.tost_p(d, 0.01) > 0.05                    # not inside +-0.01
    assert np.isnan(st.tost_p(d, 0.0))                  # no margin, no equivalence test
    assert st.bootstrap_ci(d) == st.bootstrap_ci(d)     # seeded
    lo, hi = st.bootstrap_ci(d)
    assert lo < d.mean() < hi
    assert st.margin_for(2.0) == pytest.approx(0.2)
    assert st.margin_for(2.0, noise_floor_fraction=0.25) == pytest.approx(0.5)


def test_rates_and_intervals():
    assert st.clopper_pearson(0, 10)[1] == pytest.approx(1 - 0.025 ** (1 / 10))
    r = st.rate([0.0] * 10)
    assert (r.trials_with, r.trials) == (0, 10)
    assert st.rate_verdict(r, 0.0) == st.REPRODUCED            # never, as the paper
    assert st.rate_verdict(r, 2 / 3) == st.NOT_REPRODUCED      # 66.7% excluded: absent
    hit = st.rate([2 / 3, 1 / 3, 1.0, 2 / 3, 2 / 3, 1 / 3, 1.0, 2 / 3, 2 / 3, 2 / 3])
    assert st.rate_verdict(hit, 2 / 3) == st.REPRODUCED
    assert st.rate_verdict(hit, 0.0) == st.NOT_REPRODUCED
    assert st.fisher_p(0, 10, 0, 10) == 1.0


def test_claim_verdict_is_the_worst():
    rep, nrep, opp, inc = st.REPRODUCED, st.NOT_REPRODUCED, st.OPPOSITE, st.INCONCLUSIVE
    assert st.claim_verdict([rep, rep]) == rep
    assert st.claim_verdict([rep, inc]) == inc
    assert st.claim_verdict([rep, nrep, inc]) == nrep
    assert st.claim_verdict([rep, opp, nrep]) == opp
    assert st.claim_verdict([rep], calibrated=True) == st.CALIBRATED
    assert st.claim_verdict([]) == inc


def test_power():
    # d_z = 1 at 80% power: the paired t test needs 10 pairs; / 0.955 -> 11
    assert st.paired_n_for_power(1.0, 1.0) == 11
    assert st.paired_n_for_power(0.1, 1.0) > 500
    assert st.paired_n_for_power(0.0, 1.0) is None
    n = st.fisher_n_for_power(2 / 3, 0.0)
    assert 5 <= n <= 12
