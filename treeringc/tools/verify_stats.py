"""The statistics of `treeringc verify`: the z threshold, the Monte Carlo cost, and digits kept.

Takes plain numbers and arrays; gives the two-sided normal tail, the Bonferroni threshold for a family-wise
false-alarm rate, the samples a relative error on a variance needs, and the significant digits one series of
covariance matrices keeps against another. (Why these are the right measures: treeringc.tools.verify.)
"""
from __future__ import annotations

import math

import numpy as np

FAMILY_WISE_RATE = 1e-3
RELATIVE_ERROR_TARGET = 0.01


def normal_tail(z: float) -> float:
    """P(|Z| > z) for Z ~ N(0, 1)."""
    return math.erfc(z / math.sqrt(2.0))


def bonferroni_threshold(comparisons: int, rate: float = FAMILY_WISE_RATE) -> float:
    """The z with P(|Z| > z) = rate / comparisons (bisection; the tail is monotone)."""
    target = rate / max(comparisons, 1)
    low, high = 0.0, 40.0
    for _ in range(200):
        middle = (low + high) / 2
        if normal_tail(middle) > target:
            low = middle
        else:
            high = middle
    return high


def samples_needed(kurtosis: float, relative_error: float = RELATIVE_ERROR_TARGET) -> float:
    """N for a relative standard error `relative_error` on a sample variance: (kappa - 1) / r^2."""
    return (kurtosis - 1.0) / relative_error ** 2


def significant_digits(value: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per step: the fewest significant digits of the covariance matrices `value` against `reference`,
    each entry measured against sqrt(Var_a Var_b) of the reference (16 where they agree exactly). An entry of
    a deterministic variable (reference variance 0) is measured against the largest such scale of the step,
    and a step where every variable is deterministic (a point start, before any noise has reached them) has
    no digits to lose: E[x^2] - E[x]^2 of a point is a rounding residue of 0 there, which the comparison of
    the variances with Monte Carlo judges."""
    variance = np.diagonal(reference, axis1=-2, axis2=-1)
    scale = np.sqrt(np.maximum(variance[..., :, None] * variance[..., None, :], 0.0))
    largest = np.max(scale.reshape(scale.shape[0], -1), axis=1)[:, None, None] if scale.size else scale
    scale = np.where(scale > 0, scale, largest)
    error = np.abs(value - reference)
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(scale > 0, error / np.where(scale > 0, scale, 1.0), 0.0)
    worst = np.max(relative.reshape(relative.shape[0], -1), axis=1)
    return np.clip(-np.log10(np.maximum(worst, 1e-16)), 0.0, 16.0)
