"""Probability laws and their mixed polynomial-trigonometric moments, from characteristic functions.

Every moment E[w^k prod cos(a w)^m sin(b w)^n] is a finite sum of E[w^k e^{i omega w}] (expand cos and sin
into exponentials), and E[w^k e^{i omega w}] = (-i)^k Phi^(k)(omega) is known in closed form for each family
(a convergent series for the bounded beta and uniform laws). Everything runs in mpmath at WORKING_DIGITS
digits and is rounded to a double only when the moment system is emitted.
"""
from __future__ import annotations

from dataclasses import dataclass, field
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
    # run-time conditions on parameter-dependent values: (key, value, ">" or ">=" 0, what must hold)
    checks: Tuple[Tuple[str, object, str, str], ...] = field(default=(), compare=False)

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


# --- closed forms in SymPy, for laws and frequencies that depend on run-time parameters ----------------
#
# The same characteristic-function formulas as above, written over SymPy expressions and complex numbers kept
# as (real, imaginary) pairs of real expressions, so that the generated code evaluates them at run time. With
# every parameter replaced by a number they evaluate (at 50 digits) to `mixed_moment`'s values
# (tests/test_parameters.py checks this on every family). The bounded laws are closed forms only where the
# formula is stable in floating point: beta's characteristic function has no elementary form, and the
# uniform law's E[w^k e^{i s w}] for k >= 1 cancels catastrophically at small s; those are refused
# (`NoRunTimeClosedForm`) when a parameter would make them run-time values.

class NoRunTimeClosedForm(Exception):
    """A moment that would have to be evaluated at run time has no closed form treeringc can print."""

    def __init__(self, family: str, key: str, reason: str):
        super().__init__(reason)
        self.family, self.key, self.reason = family, key, reason


_ZERO, _ONE = sympy.Integer(0), sympy.Integer(1)


def _c_mul(a, b):
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def _c_add(a, b):
    return (a[0] + b[0], a[1] + b[1])


def _c_scale(a, factor):
    return (a[0] * factor, a[1] * factor)


def _c_i_power(p: int):
    return ((_ONE, _ZERO), (_ZERO, _ONE), (-_ONE, _ZERO), (_ZERO, -_ONE))[p % 4]


def _c_expi(x):
    return (_ONE, _ZERO) if x == 0 else (sympy.cos(x), sympy.sin(x))


def _s_normal_char(k: int, t):
    """Standard normal: E[Z^k e^{i t Z}] = e^{-t^2/2} sum_{l even} C(k, l) (i t)^(k-l) (l-1)!!."""
    total = (_ZERO, _ZERO)
    for l in range(0, k + 1, 2):
        weight = comb(k, l) * sympy.factorial2(l - 1) * t ** (k - l)
        total = _c_add(total, _c_scale(_c_i_power(k - l), weight))
    return _c_scale(total, sympy.exp(-t ** 2 / 2)) if t != 0 else total


def _s_one_minus_i_power(s, exponent):
    """(1 - i s)^(-exponent)."""
    if s == 0:
        return (_ONE, _ZERO)
    if exponent.is_Integer:
        n = int(exponent)
        # (1 + i s)^n / (1 + s^2)^n: a polynomial over a power, no branch cuts
        total = (_ZERO, _ZERO)
        for j in range(n + 1):
            total = _c_add(total, _c_scale(_c_i_power(j), comb(n, j) * s ** j))
        return _c_scale(total, (1 + s ** 2) ** -n)
    modulus = (1 + s ** 2) ** (-exponent / 2)
    angle = exponent * sympy.atan(s)
    return (modulus * sympy.cos(angle), modulus * sympy.sin(angle))


def _s_gamma_char(shape, k: int, s):
    """Gamma(shape, scale 1): (shape)_k (1 - i s)^-(shape + k)."""
    rising = sympy.Mul(*[shape + r for r in range(k)])
    return _c_scale(_s_one_minus_i_power(s, sympy.sympify(shape + k)), rising)


def _s_laplace_char(k: int, s):
    total = (_ZERO, _ZERO)
    for r in range(k + 1):
        term = _c_mul(_s_gamma_char(_ONE, r, s), _s_gamma_char(_ONE, k - r, -s))
        total = _c_add(total, _c_scale(term, comb(k, r) * (-1) ** (k - r)))
    return total


def _s_affine(loc, scale, k: int, omega, standard: Callable):
    total = (_ZERO, _ZERO)
    for j in range(k + 1):
        total = _c_add(total, _c_scale(standard(j, omega * scale), comb(k, j) * loc ** (k - j) * scale ** j))
    return _c_mul(_c_expi(omega * loc), total)


def _s_char_moment(family: str, p, k: int, omega):
    """E[X^k e^{i omega X}] as a (real, imaginary) pair of SymPy expressions."""
    if family == "point":
        v = p["value"]
        return _c_scale(_c_expi(omega * v), v ** k)
    if family == "discrete":
        total = sum(p["probs"], _ZERO)
        result = (_ZERO, _ZERO)
        for v, pr in zip(p["values"], p["probs"]):
            result = _c_add(result, _c_scale(_c_expi(omega * v), (pr / total) * v ** k))
        return result
    if family == "normal":
        return _s_affine(p["mean"], sympy.sqrt(p["var"]), k, omega, _s_normal_char)
    if family == "gamma":
        shape = p["shape"]
        return _s_affine(_ZERO, p["scale"], k, omega, lambda j, s: _s_gamma_char(shape, j, s))
    if family == "exponential":
        return _s_affine(_ZERO, 1 / p["rate"], k, omega, lambda j, s: _s_gamma_char(_ONE, j, s))
    if family == "laplace":
        return _s_affine(p["loc"], p["scale"], k, omega, _s_laplace_char)
    if family == "uniform":
        low, high = p["low"], p["high"]
        if omega == 0:
            width = high - low
            return (sum((comb(k, j) * low ** (k - j) * width ** j / (j + 1) for j in range(k + 1)), _ZERO), _ZERO)
        if k == 0:
            # E[e^{i omega X}] = e^{i omega c} sinc(omega h), c the centre and h the half-width
            centre, half = (low + high) / 2, (high - low) / 2
            return _c_scale(_c_expi(omega * centre), sympy.sinc(omega * half))
        raise NoRunTimeClosedForm("uniform", "low/high", "E[w^k cos/sin(...)] with k >= 1 has no closed form "
                                  "that is accurate in floating point for small spreads")
    if family == "beta":
        a, b = p["alpha"], p["beta"]
        if omega == 0:
            return (sympy.Mul(*[(a + r) / (a + b + r) for r in range(k)]), _ZERO)
        raise NoRunTimeClosedForm("beta", "alpha/beta", "the characteristic function of a beta law has no "
                                  "elementary closed form")
    raise AssertionError(f"unknown family {family}")


def symbolic_mixed_moment(law: Law, power: int, trig=()) -> sympy.Expr:
    """E[w^power * prod cos(f w)^m sin(f w)^n] for w ~ law as a real SymPy expression of the parameters; the
    frequencies f may be expressions of parameters. Structural zeros (odd moments of a law centred at a fixed
    0) come out as exactly 0."""
    params = dict(law.params)
    terms: Dict[object, Tuple[Fraction, Fraction]] = {_ZERO: (Fraction(1), Fraction(0))}
    half = Fraction(1, 2)
    for freq, m, n in trig:
        freq = sympy.Rational(freq.numerator, freq.denominator) if isinstance(freq, Fraction) else freq
        factors = [((freq, (half, Fraction(0))), (-freq, (half, Fraction(0))))] * m
        factors += [((freq, (Fraction(0), -half)), (-freq, (Fraction(0), half)))] * n
        for factor in factors:
            product: Dict[object, Tuple[Fraction, Fraction]] = {}
            for omega, (re, im) in terms.items():
                for shift, (fre, fim) in factor:
                    key = sympy.expand(omega + shift)
                    ore, oim = product.get(key, (Fraction(0), Fraction(0)))
                    product[key] = (ore + re * fre - im * fim, oim + re * fim + im * fre)
            terms = {k: v for k, v in product.items() if v != (0, 0)}
    total = _ZERO
    for omega, (re, im) in sorted(terms.items(), key=lambda item: sympy.srepr(item[0])):
        value = _s_char_moment(law.family, params, power, omega)
        total += sympy.Rational(re.numerator, re.denominator) * value[0]
        total -= sympy.Rational(im.numerator, im.denominator) * value[1]
    return sympy.expand(total)
