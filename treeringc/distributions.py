"""Probability laws and their mixed polynomial-trigonometric moments, from characteristic functions.

Every moment E[w^k prod cos(a w)^m sin(b w)^n] is a finite sum of E[w^k e^{i omega w}] (expand cos and sin
into exponentials), and E[w^k e^{i omega w}] = (-i)^k Phi^(k)(omega) is known in closed form for each family
(a convergent series for the bounded beta and uniform laws). Everything runs in mpmath at WORKING_DIGITS
digits and is rounded to a double only when the moment system is emitted.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from math import comb
from typing import Callable, Dict, Optional, Tuple

import mpmath
import sympy

from .errors import Location

WORKING_DIGITS = 50


@dataclass(frozen=True)
class Param:
    name: str
    required: bool = True
    default: Optional[int] = None
    is_list: bool = False
    positive: bool = False          # must be > 0 (checked by the loader, stated in the JSON Schema)


@dataclass(frozen=True)
class Family:
    name: str
    params: Tuple[Param, ...]
    summary: str
    # Exactly one of each group must be given (e.g. std or var).
    alternatives: Tuple[Tuple[str, ...], ...] = ()


FAMILIES: Dict[str, Family] = {
    "normal": Family("normal", (Param("mean", False, 0), Param("std", False, positive=True), Param("var", False, positive=True)),
                     "normal with mean and std or var", (("std", "var"),)),
    "uniform": Family("uniform", (Param("low"), Param("high")), "uniform on [low, high]"),
    "beta": Family("beta", (Param("alpha", positive=True), Param("beta", positive=True)), "beta(alpha, beta) on [0, 1]"),
    "gamma": Family("gamma", (Param("shape", positive=True), Param("scale", positive=True)), "gamma with shape and scale"),
    "exponential": Family("exponential", (Param("rate", positive=True),), "exponential with rate"),
    "laplace": Family("laplace", (Param("loc", False, 0), Param("scale", positive=True)), "laplace with loc and scale"),
    "discrete": Family("discrete", (Param("values", is_list=True), Param("probs", is_list=True)),
                       "finitely many values with probabilities"),
    "point": Family("point", (Param("value"),), "a point mass"),
}


@dataclass(frozen=True)
class Law:
    """A validated law; parameter values are exact SymPy numbers (tuples for list parameters)."""

    family: str
    params: Tuple[Tuple[str, object], ...]
    location: Location

    def __getitem__(self, name: str):
        return dict(self.params)[name]

    def describe(self) -> str:
        def show(value):
            if isinstance(value, tuple):
                return "[" + ", ".join(show(v) for v in value) + "]"
            return str(value)
        return f"{self.family}(" + ", ".join(f"{k}={show(v)}" for k, v in self.params) + ")"

    @property
    def key(self):
        return (self.family, self.params)


def point_law(value, location: Location) -> Law:
    return Law("point", (("value", value),), location)


def _mp(value) -> mpmath.mpf:
    # parameters may be exact expressions of constants such as pi/2, which sympy.Float does not take
    if isinstance(value, sympy.Basic) and not value.is_Number:
        value = value.evalf(WORKING_DIGITS + 10)
    return mpmath.mpf(sympy.Float(value, WORKING_DIGITS + 10)._mpf_)


# --- E[X^k e^{i s X}] for the standard variable of each family -------------------------------------

def _gamma_char(shape, k: int, s):
    """Gamma(shape, scale 1): (shape)_k (1 - i s)^-(shape + k)."""
    return mpmath.rf(shape, k) * mpmath.power(1 - 1j * s, -(shape + k))


def _normal_char(k: int, s):
    """Standard normal: Phi(s) E[(i s + Z)^k]."""
    shift = 1j * s
    total = mpmath.mpc(0)
    for j in range(0, k + 1, 2):
        total += comb(k, j) * shift ** (k - j) * _double_factorial(j - 1)
    return mpmath.exp(-s * s / 2) * total


_DOUBLE_FACTORIALS: Dict[Tuple[int, int], mpmath.mpf] = {}


def _double_factorial(n: int) -> mpmath.mpf:
    """n!! (1 for n <= 0) at the working precision: the exact integer, correctly rounded, which is what
    mpmath.fac2 returns too, without its gamma-function evaluation on every call of the O(k^2) sums."""
    key = (n, mpmath.mp.prec)
    found = _DOUBLE_FACTORIALS.get(key)
    if found is None:
        exact = 1
        for factor in range(n, 1, -2):
            exact *= factor
        found = _DOUBLE_FACTORIALS[key] = mpmath.mpf(exact)
    return found


def _beta_char(alpha, beta, k: int, s):
    """Beta on [0, 1]: sum_n (i s)^n / n! E[B^(k+n)], entire and fast since 0 <= B <= 1."""
    alpha, beta = mpmath.mpf(alpha), mpmath.mpf(beta)
    raw = mpmath.mpf(1)
    for r in range(k):
        raw *= (alpha + r) / (alpha + beta + r)
    total = mpmath.mpc(0)
    term_scale = mpmath.mpc(1)
    eps = mpmath.mpf(10) ** (-mpmath.mp.dps - 5)
    n = 0
    while True:
        term = term_scale * raw
        total += term
        if n > abs(s) and abs(term) < eps * (abs(total) + eps):
            return total
        raw *= (alpha + k + n) / (alpha + beta + k + n)
        n += 1
        term_scale *= 1j * s / n


def _laplace_char(k: int, s):
    """Standard Laplace L = E1 - E2 with E1, E2 independent exponentials of rate 1."""
    total = mpmath.mpc(0)
    for r in range(k + 1):
        total += comb(k, r) * (-1) ** (k - r) * _gamma_char(1, r, s) * _gamma_char(1, k - r, -s)
    return total


def _affine(loc, scale, k: int, omega, standard: Callable):
    """E[(loc + scale X)^k e^{i omega (loc + scale X)}] from the standard variable's E[X^j e^{i s X}]."""
    total = mpmath.mpc(0)
    for j in range(k + 1):
        total += comb(k, j) * loc ** (k - j) * scale ** j * standard(j, omega * scale)
    return mpmath.exp(1j * omega * loc) * total if loc else total


def _char_moment(family: str, params, k: int, omega):
    p = dict(params)
    if family == "point":
        v = _mp(p["value"])
        return v ** k * mpmath.exp(1j * omega * v)
    if family == "discrete":
        return sum((_mp(pr) * _mp(v) ** k * mpmath.exp(1j * omega * _mp(v))
                    for v, pr in zip(p["values"], p["probs"])), mpmath.mpc(0))
    if family == "normal":
        return _affine(_mp(p["mean"]), mpmath.sqrt(_mp(p["var"])), k, omega, _normal_char)
    if family == "uniform":
        low, high = _mp(p["low"]), _mp(p["high"])
        return _affine(low, high - low, k, omega, lambda j, s: _beta_char(1, 1, j, s))
    if family == "beta":
        a, b = _mp(p["alpha"]), _mp(p["beta"])
        return _beta_char(a, b, k, omega)
    if family == "gamma":
        shape = _mp(p["shape"])
        return _affine(0, _mp(p["scale"]), k, omega, lambda j, s: _gamma_char(shape, j, s))
    if family == "exponential":
        return _affine(0, 1 / _mp(p["rate"]), k, omega, lambda j, s: _gamma_char(1, j, s))
    if family == "laplace":
        return _affine(_mp(p["loc"]), _mp(p["scale"]), k, omega, _laplace_char)
    raise AssertionError(f"unknown family {family}")


# --- mixed moments ---------------------------------------------------------------------------------

def _trig_expansion(trig: Tuple[Tuple[Fraction, int, int], ...]) -> Dict[Fraction, Tuple[Fraction, Fraction]]:
    """prod cos(a w)^m sin(a w)^n as sum_omega c_omega e^{i omega w}, coefficients exact (re, im)."""
    terms: Dict[Fraction, Tuple[Fraction, Fraction]] = {Fraction(0): (Fraction(1), Fraction(0))}
    half = Fraction(1, 2)
    for freq, m, n in trig:
        # cos = (e^{ia} + e^{-ia}) / 2 ; sin = (-i/2) e^{ia} + (i/2) e^{-ia}
        factors = [((freq, (half, Fraction(0))), (-freq, (half, Fraction(0))))] * m
        factors += [((freq, (Fraction(0), -half)), (-freq, (Fraction(0), half)))] * n
        for factor in factors:
            product: Dict[Fraction, Tuple[Fraction, Fraction]] = {}
            for omega, (re, im) in terms.items():
                for shift, (fre, fim) in factor:
                    key = omega + shift
                    ore, oim = product.get(key, (Fraction(0), Fraction(0)))
                    product[key] = (ore + re * fre - im * fim, oim + re * fim + im * fre)
            terms = {k: v for k, v in product.items() if v != (0, 0)}
    return terms


@lru_cache(maxsize=None)
def _char_moment_cached(family: str, params, k: int, omega: Fraction):
    with mpmath.workdps(WORKING_DIGITS):
        return _char_moment(family, params, k, mpmath.mpf(omega.numerator) / omega.denominator)


def mixed_moment(law: Law, power: int, trig: Tuple[Tuple[Fraction, int, int], ...] = ()) -> mpmath.mpf:
    """E[w^power * prod cos(freq w)^m sin(freq w)^n] for w ~ law, to WORKING_DIGITS digits."""
    total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
    with mpmath.workdps(WORKING_DIGITS):
        for omega, (re, im) in sorted(_trig_expansion(trig).items()):
            coefficient = mpmath.mpc(mpmath.mpf(re.numerator) / re.denominator,
                                     mpmath.mpf(im.numerator) / im.denominator)
            term = coefficient * _char_moment_cached(law.family, law.params, power, omega)
            total += term
            magnitude += abs(term)
        value = mpmath.re(total)
        # Exact zeros (odd moments of symmetric laws, E[sin w] at mean 0) come out as rounding noise.
        if abs(value) <= magnitude * mpmath.mpf(10) ** (-WORKING_DIGITS + 10):
            return mpmath.mpf(0)
        return +value
