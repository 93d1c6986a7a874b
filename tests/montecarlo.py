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


def _worst_z(module, trajectories: dict, sample_path, samples_at, deterministic) -> dict:
    """Largest |z| over all entries and steps of each trajectory (label -> trajectory), against one pass over
    the samples (each entry's mean and standard error computed once): `samples_at(t, variables)` gives the
    per-sample values of an entry by name, `deterministic(error, estimate)` says when they are all one value."""
    worst = {label: (0.0, None, None) for label in trajectories}
    for t, variables in sample_path:
        samples_of = samples_at(t, variables)
        for k, name in enumerate(module.MOMENTS):
            samples = samples_of(name)
            estimate = samples.mean()
            error = samples.std(ddof=1) / np.sqrt(samples.size)
            for label, trajectory in trajectories.items():
                z = _z(trajectory[t, k], estimate, error, deterministic)
                if z > worst[label][0]:
                    worst[label] = (z, name, t)
    return worst


def _z(exact: float, estimate: float, error: float, deterministic) -> float:
    if deterministic(error, estimate):
        return 0.0 if abs(exact - estimate) <= 1e-9 * max(1.0, abs(exact)) else np.inf
    return abs(exact - estimate) / error


def _deterministic_raw(error: float, estimate: float) -> bool:
    # a deterministic moment: the samples are equal, up to the rounding of computing them
    return error <= 1e-13 * max(1.0, abs(estimate))


def _raw_samples(t, variables):
    return lambda name: moment_values(name, variables)


def worst_z(module, trajectory: np.ndarray, sample_path) -> tuple:
    """Largest |z| over all moments and steps; sample_path yields (t, variables) for t = 0..T."""
    return _worst_z(module, {None: trajectory}, sample_path, _raw_samples, _deterministic_raw)[None]


def worst_z_each(module, trajectories: dict, sample_path) -> dict:
    """worst_z of each trajectory of `trajectories` (label -> trajectory) against one pass over `sample_path`:
    the samples' mean and standard error of each moment and step are computed once for all of them (the same
    figures as one worst_z call per trajectory over the same samples)."""
    return _worst_z(module, trajectories, sample_path, _raw_samples, _deterministic_raw)


def lifted(variables: dict, angles=()) -> dict:
    """Add cos(theta)/sin(theta) entries for the angle states."""
    out = dict(variables)
    for angle in angles:
        out[f"cos({angle})"] = np.cos(variables[angle])
        out[f"sin({angle})"] = np.sin(variables[angle])
    return out


def central_samples(name: str, variables: dict, means: dict) -> np.ndarray:
    """Per-sample value of a central-coordinates entry: 'mean(x)' is x, 'C[x^2*y]' is (x - E x)^2 (y - E y),
    centred about the exact means `means` (so that the sample mean is an unbiased estimate of C[...] with
    the usual standard error, whereas centring about the sample mean would bias it and change its error)."""
    if name.startswith("mean(") and name.endswith(")"):
        return variables[name[5:-1]]
    assert name.startswith("C[") and name.endswith("]"), f"cannot read central name {name!r}"
    centred = {key: value - means[key] for key, value in variables.items() if key in means}
    return moment_values(name[2:-1], centred)


def worst_z_central(module, trajectory: np.ndarray, sample_path) -> tuple:
    """Largest |z| over every entry of a central-coordinates trajectory and every step."""
    mean_columns = {name[5:-1]: k for k, name in enumerate(module.MOMENTS) if name.startswith("mean(")}

    def samples_at(t, variables):
        means = {variable: trajectory[t, k] for variable, k in mean_columns.items()}
        return lambda name: central_samples(name, variables, means)

    # exactly zero only: a central moment of a tiny spread has a tiny standard error, and a relative test
    # like worst_z's would wave it through
    return _worst_z(module, {None: trajectory}, sample_path, samples_at, lambda error, estimate: error == 0)[None]
