"""Central coordinates take a disturbance's central moments from its spread (issue 30).

A disturbance enters the central form as E[w] + (w - E[w]) (treeringc.algebra.central), so what a step adds to
the central moments is the law's central moments, computed from its spread: a closed form in the spread
parameters for a parametric law, the exact value for a law of numbers. Each family is put far from 0 with a tiny
spread, where any difference of raw moments (E[w^2] - E[w]^2) would keep no digit, and one step of
`v: 0.5*v + c*w` is compared with mpmath at 60 digits: mean(v) = c E[w], C[v^k] = c^k E[(w - E w)^k], in Python,
C, C++ and JAX. Also: a discrete law with parametric probabilities inside cos (it crashed), and a parametric
gamma inside cos at large shapes (1 - i s)^-k keeps its digits.
"""
from __future__ import annotations

import mpmath
import numpy as np
import pytest

from conftest import import_generated, system_of
from test_parameters_c import _compile, _floats, _run
from treeringc.pipeline import Options

CENTRAL = Options(central=True)
mp = mpmath.mpf


def _moments(samples):
    """mean and E[(w - E w)^k], k = 2, 3, 4, of a finite law given as (value, probability) pairs at 60 digits."""
    mean = mpmath.fsum(p * v for v, p in samples)
    return mean, [mpmath.fsum(p * (v - mean) ** k for v, p in samples) for k in (2, 3, 4)]


def _oracle(family, values, constants=()):
    """mean and central moments 2..4 of the law, from closed forms in mpmath (60 digits): a parameter is the
    double the code is given, a constant of the spec (named in `constants`) its exact decimal."""
    with mpmath.workdps(60):
        v = {k: mp(str(x)) if k in constants else mp(float(x)) for k, x in values.items()}
        if family == "normal":
            s2 = v["b"] ** 2
            return v["mu"], [s2, mp(0), 3 * s2 ** 2]
        if family == "uniform":
            h = (v["hi"] - v["lo"]) / 2
            return (v["hi"] + v["lo"]) / 2, [h ** 2 / 3, mp(0), h ** 4 / 5]
        if family == "laplace":
            b = v["b"]
            return v["mu"], [2 * b ** 2, mp(0), 24 * b ** 4]
        if family == "gamma":
            k, t = v["k"], v["th"]
            return k * t, [k * t ** 2, 2 * k * t ** 3, 3 * k * (k + 2) * t ** 4]
        if family == "exponential":
            r = v["r"]
            return 1 / r, [1 / r ** 2, 2 / r ** 3, 9 / r ** 4]
        if family == "beta":     # raw moments (alpha)_k / (alpha + beta)_k at 120 digits, then centred
            with mpmath.workdps(120):
                a, b = v["al"], v["be"]
                raw = [mpmath.rf(a, j) / mpmath.rf(a + b, j) for j in range(5)]
                mean = raw[1]
                central = [mpmath.fsum(mpmath.binomial(k, j) * raw[j] * (-mean) ** (k - j) for j in range(k + 1))
                           for k in (2, 3, 4)]
            return +mean, [+c for c in central]
        if family == "discrete":
            return _moments([(v["v1"], v["p"]), (v["v2"], 1 - v["p"])])
    raise AssertionError(family)


# (family, law text, parameter values): far from 0, tiny spreads
PARAMETRIC = [
    ("normal", "{dist: normal, mean: 0.27, std: b}", {"mu": 0.27, "b": 1e-7}),
    ("normal", "{dist: normal, mean: mu, std: b}", {"mu": 1e4, "b": 1e-9}),
    ("uniform", "{dist: uniform, low: lo, high: hi}", {"lo": 9999.999, "hi": 10000.001}),
    ("laplace", "{dist: laplace, loc: 0.27, scale: b}", {"mu": 0.27, "b": 1e-7}),
    ("laplace", "{dist: laplace, loc: mu, scale: b}", {"mu": 1e4, "b": 1e-6}),
    ("gamma", "{dist: gamma, shape: k, scale: th}", {"k": 1e8, "th": 1e-4}),
    ("exponential", "{dist: exponential, rate: r}", {"r": 1e-4}),
    ("beta", "{dist: beta, alpha: al, beta: be}", {"al": 1e6, "be": 3e6}),
    ("discrete", "{dist: discrete, values: [9999.999, 10000.001], probs: [p, 1 - p]}",
     {"v1": 9999.999, "v2": 10000.001, "p": 0.3}),
    ("discrete", "{dist: discrete, values: [v1, v2], probs: [p, 1 - p]}",
     {"v1": 9999.999, "v2": 10000.001, "p": 0.3}),
]


def _spec(law: str, parameters: dict) -> str:
    params = "".join(f"  {name}: {value!r}\n" for name, value in parameters.items())
    return (f"treeringc: 1\nname: spread\nparameters:\n  c: 1.5\n{params}states:\n  v: 0.5*v + c*w\n"
            f"disturbances:\n  w: {law}\ninitial:\n  v: 0\nmoments: [v, v^2, v^3, v^4]\n")


def _used(law: str, values: dict) -> dict:
    """The parameters the law text reads (the oracle's values include its constants)."""
    names = law.replace("{", " ").replace("}", " ").replace(",", " ").replace(":", " ").replace("[", " ")
    names = set(names.replace("]", " ").replace("-", " ").split())
    return {k: v for k, v in values.items() if k in names}


def _expected(family, values, constants=(), c=1.5):
    mean, central = _oracle(family, values, constants)
    with mpmath.workdps(60):
        return np.array([float(c * mean)] + [float(mp(c) ** k * m) for k, m in zip((2, 3, 4), central)])


def _check(row, expected, what):
    """Each entry to 1e-12 relative to its size (an exact zero to 1e-12 of the variance's scale)."""
    scale = np.abs(expected).copy()
    scale[2] = max(scale[2], abs(expected[1]) ** 1.5)     # C[v^3] of a symmetric law is 0
    assert np.all(np.abs(row - expected) <= 1e-12 * scale), f"{what}: {row} != {expected}"


@pytest.mark.parametrize("family, law, values", PARAMETRIC, ids=[f"{f}-{i}" for i, (f, _, _) in enumerate(PARAMETRIC)])
def test_parametric_law_far_from_zero_python(family, law, values, tmp_path):
    params = _used(law, values)
    module = import_generated(system_of(_spec(law, params), CENTRAL), tmp_path)
    assert module.MOMENTS == ("mean(v)", "C[v^2]", "C[v^3]", "C[v^4]")
    params = {"c": 1.5, **params}
    row = module.propagate(module.initial_moments(params=params), 1, params=params)[1]
    _check(row, _expected(family, values, set(values) - set(params)), f"{family} {law}")
