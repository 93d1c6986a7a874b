"""Every law's polynomial, trigonometric and mixed moments against numerical integration (scipy)."""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import sympy
from scipy import integrate, stats

pytestmark = pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")

from treeringc.laws.distributions import Law, mixed_moment
from treeringc.errors import Location

R = sympy.Rational
HERE = Location("test.yaml")

LAWS = [
    (Law("normal", (("mean", R(1, 25)), ("var", R(3, 100))), HERE), stats.norm(0.04, np.sqrt(0.03))),
    (Law("normal", (("mean", R(-1)), ("var", R(4))), HERE), stats.norm(-1, 2)),
    (Law("uniform", (("low", R(-1, 2)), ("high", R(2))), HERE), stats.uniform(-0.5, 2.5)),
    (Law("beta", (("alpha", R(10)), ("beta", R(1000))), HERE), stats.beta(10, 1000)),
    (Law("beta", (("alpha", R(2)), ("beta", R(3, 2))), HERE), stats.beta(2, 1.5)),
    (Law("gamma", (("shape", R(5, 2)), ("scale", R(3, 10))), HERE), stats.gamma(2.5, scale=0.3)),
    (Law("exponential", (("rate", R(2)),), HERE), stats.expon(scale=0.5)),
    (Law("laplace", (("loc", R(3, 10)), ("scale", R(1, 2))), HERE), stats.laplace(0.3, 0.5)),
]

CASES = [
    (0, ()), (1, ()), (2, ()), (3, ()), (4, ()), (6, ()),
    (0, ((Fraction(1), 1, 0),)), (0, ((Fraction(1), 0, 1),)), (0, ((Fraction(1), 3, 0),)),
    (0, ((Fraction(1), 2, 3),)), (0, ((Fraction(1, 2), 1, 0), (Fraction(2), 0, 1))),
    (1, ((Fraction(1), 1, 0),)), (2, ((Fraction(1), 0, 1),)), (3, ((Fraction(3, 2), 1, 1),)),
]


def integrand(power, trig):
    def f(w):
        value = w**power
        for freq, m, n in trig:
            value = value * np.cos(float(freq) * w) ** m * np.sin(float(freq) * w) ** n
        return value
    return f


def numeric(dist, power, trig, absolute=False):
    """Integral of f * pdf: the bulk of the law in pieces (so quad resolves narrow or skewed densities),
    plus the two tails out to the support's ends; with `absolute`, of |f| * pdf (the error scale)."""
    f = integrand(power, trig)
    g = (lambda w: abs(f(w)) * dist.pdf(w)) if absolute else (lambda w: f(w) * dist.pdf(w))
    low, high = dist.support()
    a, b = max(dist.ppf(1e-9), low), min(dist.isf(1e-9), high)
    edges = [low] * bool(low < a) + list(np.linspace(a, b, 17)) + [high] * bool(high > b)
    return sum(integrate.quad(g, lo, hi, epsabs=0, epsrel=1e-12, limit=200)[0]
               for lo, hi in zip(edges[:-1], edges[1:]))


@pytest.mark.parametrize("law,dist", LAWS, ids=[law.describe() for law, _ in LAWS])
@pytest.mark.parametrize("power,trig", CASES, ids=[f"w^{p}{t}" for p, t in CASES])
def test_against_numerical_integration(law, dist, power, trig):
    exact = float(mixed_moment(law, power, trig))
    expected = numeric(dist, power, trig)
    if exact != pytest.approx(expected, rel=1e-7):
        # a small moment from large cancelling contributions: judge it on the scale of E[|f(w)|]
        scale = numeric(dist, power, trig, absolute=True)
        assert exact == pytest.approx(expected, rel=1e-7, abs=1e-9 * scale)


@pytest.mark.parametrize("power,trig", CASES, ids=[f"w^{p}{t}" for p, t in CASES])
def test_discrete_and_point_laws_are_weighted_sums(power, trig):
    values, probs = [R(-1, 10), R(0), R(1, 5)], [R(3, 10), R(1, 2), R(1, 5)]
    law = Law("discrete", (("values", tuple(values)), ("probs", tuple(probs))), HERE)
    f = integrand(power, trig)
    expected = sum(float(p) * f(float(v)) for v, p in zip(values, probs))
    assert float(mixed_moment(law, power, trig)) == pytest.approx(expected, rel=1e-12, abs=1e-15)
    point = Law("point", (("value", R(7, 10)),), HERE)
    assert float(mixed_moment(point, power, trig)) == pytest.approx(f(0.7), rel=1e-12, abs=1e-15)


def test_symmetric_laws_give_exact_zeros():
    law = Law("normal", (("mean", R(0)), ("var", R(1, 10))), HERE)
    assert mixed_moment(law, 3) == 0
    assert mixed_moment(law, 0, ((Fraction(1), 0, 1),)) == 0
    assert mixed_moment(law, 1, ((Fraction(2), 1, 0),)) == 0


@pytest.mark.parametrize("law", [
    Law("uniform", (("low", R(-1, 20)), ("high", R(1, 20))), HERE),
    Law("laplace", (("loc", R(0)), ("scale", R(1, 3))), HERE),
    Law("discrete", (("values", (R(-1), R(1))), ("probs", (R(1, 2), R(1, 2)))), HERE),
], ids=["uniform", "laplace", "discrete"])
def test_odd_moments_of_every_symmetric_family_are_exact_zeros(law):
    """Exact zeros prune the basis, so they must not come out as rounding noise (e.g. 1e-21)."""
    assert mixed_moment(law, 1) == 0
    assert mixed_moment(law, 0, ((Fraction(1), 0, 1),)) == 0
    assert mixed_moment(law, 2, ((Fraction(1, 2), 1, 1),)) == 0
