"""The statistics behind the verdicts: paired t-tests over folds, Holm's correction, detectable effects.

A paired comparison reduces to its per-fold differences ``d`` (n,) float64, in the metric's units
(one per cross-validation fold, both cells evaluated on that fold's held-out performers or
sequence). The test is the two-sided one-sample Student-t test of mean(d) = 0 with n - 1 degrees
of freedom; its power at a true mean difference ``delta`` comes from the noncentral t
distribution with noncentrality ``delta * sqrt(n) / sd(d)``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats

FAMILY_ALPHA = 0.05
POWER = 0.8


def paired_t_p_value(differences: np.ndarray) -> float:
    """Two-sided p-value of the one-sample t-test of mean(``differences``) = 0.

    Args:
        differences: (n,) per-fold differences.

    Returns:
        The p-value; NaN with fewer than 2 folds or when every difference is 0 (nothing to test),
        0 when the differences are one nonzero constant (the t statistic is infinite).
    """
    d = np.asarray(differences, dtype=np.float64)
    if d.ndim != 1:
        raise ValueError(f"expected (n,) per-fold differences, got shape {d.shape}")
    if d.size < 2:
        return math.nan
    sd = float(d.std(ddof=1))
    mean = float(d.mean())
    if sd == 0.0:
        return 0.0 if mean != 0.0 else math.nan
    t = mean / (sd / math.sqrt(d.size))
    return float(2.0 * stats.t.sf(abs(t), d.size - 1))


def holm_adjusted(p_values: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the order given; a NaN p-value (no test) counts as 1.

    A hypothesis is rejected at family-wise level alpha when its adjusted p-value is <= alpha:
    the k-th smallest p-value (k = 1 .. m) is compared with alpha / (m - k + 1), stepping down
    until the first that fails.
    """
    p = np.array([1.0 if not np.isfinite(v) else float(v) for v in p_values])
    m = p.size
    adjusted = np.empty(m)
    running = 0.0
    for rank, index in enumerate(np.argsort(p, kind="stable")):
        running = max(running, min(1.0, (m - rank) * p[index]))
        adjusted[index] = running
    return adjusted.tolist()


def power(effect: float, sd: float, n: int, alpha: float) -> float:
    """Probability that the two-sided paired t-test at level ``alpha`` rejects with the sign of the
    true mean difference ``effect`` (> 0), with ``n`` folds whose differences have SD ``sd`` (> 0).

    A rejection with the other sign would be the opposite verdict, so it does not count as detecting
    the effect (it is below alpha / 2 anyway).
    """
    df = n - 1
    critical = float(stats.t.ppf(1.0 - alpha / 2.0, df))
    return float(stats.nct.sf(critical, df, effect * math.sqrt(n) / sd))


def minimum_detectable_effect(sd: float, n: int, alpha: float, *, target_power: float = POWER) -> float:
    """The smallest true mean difference (> 0, the units of ``sd``) the paired t-test detects with
    probability ``target_power`` at level ``alpha`` (:func:`power`), given ``n`` folds whose
    differences have SD ``sd``.

    NaN with fewer than 2 folds or a non-finite SD; 0 when the differences have no spread.
    """
    if not 0.0 < alpha < 1.0 or not alpha / 2.0 < target_power < 1.0:
        raise ValueError(f"need 0 < alpha < 1 and alpha / 2 < power < 1, got alpha={alpha}, power={target_power}")
    if n < 2 or not np.isfinite(sd):
        return math.nan
    if sd == 0.0:
        return 0.0
    df = n - 1
    critical = float(stats.t.ppf(1.0 - alpha / 2.0, df))

    def shortfall(noncentrality: float) -> float:
        return float(stats.nct.sf(critical, df, noncentrality)) - target_power

    upper = max(1.0, critical)
    while shortfall(upper) < 0.0:  # the noncentrality needed exceeds the critical value by a few units
        upper *= 2.0
    noncentrality = float(optimize.brentq(shortfall, 0.0, upper, xtol=1e-12, rtol=1e-12))
    return noncentrality * sd / math.sqrt(n)
