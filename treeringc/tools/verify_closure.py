"""`treeringc verify` of an approximate closure: relative errors against Monte Carlo, not only z-scores.

An approximation is never exact, so a z-score fails it once the sample is large enough; what a user needs is
how far it is. Takes the output variables of a verify run (exact, i.e. closed, and Monte Carlo means and
variances over t) and whether the closed step broke down (check_closure's message); gives a `ClosureCheck`:
per output moment (each variable's mean and variance) the worst relative error over t = 1..steps, and the
verdict against RELATIVE_THRESHOLD. A mean's error is relative to max(|MC mean|, MC standard deviation), so a
mean near 0 is judged against the spread; a variance's relative to the MC variance.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

# The verdict: every output mean and variance within 5 % of Monte Carlo over the whole horizon.
RELATIVE_THRESHOLD = 0.05


@dataclass(frozen=True)
class ClosureCheck:
    label: str                                  # MomentSystem.closure.summary
    names: Tuple[str, ...]                      # "mean(x)", "Var[x]" per output variable
    relative: np.ndarray                        # (steps + 1, len(names)) relative error
    threshold: float = RELATIVE_THRESHOLD
    breakdown: Optional[str] = None             # check_closure's ValueError, when the closed step broke down

    @property
    def worst(self) -> Tuple[float, str, int]:
        """(relative error, moment, t) of the worst comparison (t >= 1; a NaN counts as infinite)."""
        errors = np.where(np.isfinite(self.relative[1:]), self.relative[1:], np.inf)
        if not errors.size:
            return 0.0, self.names[0] if self.names else "", 0
        t, j = divmod(int(np.argmax(errors)), errors.shape[1])
        return float(errors[t, j]), self.names[j], t + 1

    @property
    def passed(self) -> bool:
        return self.breakdown is None and self.worst[0] <= self.threshold

    def per_moment(self):
        """(moment, worst relative error over t, at t) per output moment."""
        rows = []
        for j, name in enumerate(self.names):
            errors = np.where(np.isfinite(self.relative[1:, j]), self.relative[1:, j], np.inf)
            t = int(np.argmax(errors)) if errors.size else 0
            rows.append((name, float(errors[t]) if errors.size else 0.0, t + 1))
        return rows


def closure_check(label: str, variables, breakdown: Optional[str] = None) -> ClosureCheck:
    names, columns = [], []
    with np.errstate(divide="ignore", invalid="ignore"):
        for v in variables:
            scale = np.maximum(np.abs(v.mc_mean), np.sqrt(np.maximum(v.mc_variance, 0.0)))
            names.append(f"mean({v.name})")
            columns.append(np.abs(v.exact_mean - v.mc_mean) / scale)
            names.append(f"Var[{v.name}]")
            columns.append(np.abs(v.exact_variance - v.mc_variance) / v.mc_variance)
    relative = np.stack(columns, axis=1) if columns else np.zeros((1, 0))
    relative[0] = np.where(np.isfinite(relative[0]), relative[0], 0.0)   # t = 0: a point start's 0/0
    return ClosureCheck(label, tuple(names), relative, RELATIVE_THRESHOLD, breakdown)


def format_closure(check: ClosureCheck) -> list:
    lines = [f"closure: {check.label}", "  relative error against Monte Carlo (worst over t = 1..):"]
    for name, error, t in check.per_moment():
        lines.append(f"    {name:<24} {error:.3%} (t = {t})")
    if check.breakdown is not None:
        lines.append(f"  FAIL: {check.breakdown}")
    return lines


def closure_verdict(check: ClosureCheck) -> str:
    error, name, t = check.worst
    if check.breakdown is not None:
        return f"FAIL: the approximate closure broke down ({check.breakdown})"
    word, relation = ("PASS", "<=") if check.passed else ("FAIL", ">")
    return (f"{word}: approximate closure, worst relative error {error:.3%} ({name} at t = {t}) {relation} "
            f"threshold {check.threshold:.0%}")
