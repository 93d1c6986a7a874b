"""Independent Monte Carlo oracle: hand-written numpy simulators compare against generated moments.

Every moment in the basis and every step is checked by a z-score against the Monte Carlo standard error.
With K comparisons the largest |z| of a correct system is about sqrt(2 ln K) (about 3.7 for K = 1000);
Z_LIMIT = 5.5 keeps the chance of a false alarm per test below 1e-4 while catching real errors, which
show up as z in the tens or hundreds at these sample sizes.
"""
from __future__ import annotations

import re

import numpy as np

Z_LIMIT = 5.5
_FACTOR = re.compile(r"((?:cos|sin)\(\w+\)|\w+)(?:\^(\d+))?")


def moment_values(name: str, variables: dict) -> np.ndarray:
    """Per-sample value of the monomial `name` (canonical syntax: factors joined by '*', 'v^k')."""
    value = None
    for part in name.split("*"):
        match = _FACTOR.fullmatch(part)
        assert match, f"cannot read moment name {name!r}"
        base = variables[match.group(1)]
        term = base ** int(match.group(2) or 1)
        value = term if value is None else value * term
    return value


def worst_z(module, trajectory: np.ndarray, sample_path) -> tuple:
    """Largest |z| over all moments and steps; sample_path yields (t, variables) for t = 0..T."""
    worst = (0.0, None, None)
    for t, variables in sample_path:
        for k, name in enumerate(module.MOMENTS):
            samples = moment_values(name, variables)
            estimate = samples.mean()
            error = samples.std(ddof=1) / np.sqrt(samples.size)
            exact = trajectory[t, k]
            # a deterministic moment: the samples are equal, up to the rounding of computing them
            if error <= 1e-13 * max(1.0, abs(estimate)):
                z = 0.0 if abs(exact - estimate) <= 1e-9 * max(1.0, abs(exact)) else np.inf
            else:
                z = abs(exact - estimate) / error
            if z > worst[0]:
                worst = (z, name, t)
    return worst


def lifted(variables: dict, angles=()) -> dict:
    """Add cos(theta)/sin(theta) entries for the angle states."""
    out = dict(variables)
    for angle in angles:
        out[f"cos({angle})"] = np.cos(variables[angle])
        out[f"sin({angle})"] = np.sin(variables[angle])
    return out
