"""Probability laws and their mixed polynomial-trigonometric moments, numbers and closed forms.

Takes a `Law` (a family and exact parameters, validated by the front end), a power k and a trigonometric part
prod cos(a w)^m sin(a w)^n; gives E[w^k prod cos^m sin^n] either as a number correct to WORKING_DIGITS digits
(`mixed_moment`, for laws of numbers) or as a real SymPy expression of the run-time parameters
(`symbolic_mixed_moment`). Both expand the trigonometric part into exponentials (one `_trig_expansion`) and
sum E[w^k e^{i omega w}] from the one formula per family in `characteristic`: numerically at a working
precision chosen from the size of its terms and its phases, relative to E|w|^k, rounded to a double only
when the moment system is emitted; symbolically, refused (`NoRunTimeClosedForm`) where the family has no
closed form that is accurate in floating point at run time.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from typing import Dict, Optional, Tuple

import mpmath
import sympy

from ..errors import Location
from ..frontend.expr import decide_sign
from .arithmetic import NUMERIC, SYMBOLIC, NoRunTimeClosedForm, _double_factorial, _mp  # noqa: F401 (API)
from .characteristic import characteristic_moment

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


# --- E[X^k e^{i s X}] as a number -------------------------------------------------------------------
#
# `characteristic_moment` in NUMERIC gives the value and the size of its terms (so size * 10^-digits bounds
# its rounding error); `_natural_size` is a lower bound on E[|X|^k], the natural size of the result.
# `_char_moment` reruns at a higher precision until the rounding error is below
# 10^-(WORKING_DIGITS + GUARD_DIGITS) * that size: wide laws and high frequencies cancel many digits.

GUARD_DIGITS = 5
FIRST_DIGITS = WORKING_DIGITS + 20
MAX_DIGITS = 20_000


def _natural_size(family: str, p, k: int) -> mpmath.mpf:
    """A lower bound on E|w|^k at the working precision."""
    if family == "point":
        return abs(_mp(p["value"])) ** k
    if family == "discrete":
        return sum((_mp(pr) * abs(_mp(v)) ** k for v, pr in zip(p["values"], p["probs"])), mpmath.mpf(0))
    if family == "normal":
        # Anderson's inequality: E|mu + sigma Z|^k >= max(|mu|^k, sigma^k E|Z|^k)
        mu, sigma = _mp(p["mean"]), mpmath.sqrt(_mp(p["var"]))
        absolute_z = 2 ** mpmath.mpf(k / 2) * mpmath.gamma(mpmath.mpf(k + 1) / 2) / mpmath.sqrt(mpmath.pi)
        return max(abs(mu) ** k, sigma ** k * absolute_z)
    if family == "uniform":
        low, high = p["low"], p["high"]
        a, b = abs(_mp(low)), abs(_mp(high))
        if decide_sign(low) * decide_sign(high) < 0:
            return (a ** (k + 1) + b ** (k + 1)) / ((k + 1) * (a + b))
        # (b^(k+1) - a^(k+1)) / ((k+1)(b-a)) as a sum of positive terms
        return sum((a ** r * b ** (k - r) for r in range(k + 1)), mpmath.mpf(0)) / (k + 1)
    if family == "beta":
        return NUMERIC.product([(_mp(p["alpha"]) + r) / (_mp(p["alpha"]) + _mp(p["beta"]) + r) for r in range(k)])
    if family == "gamma":
        shape = _mp(p["shape"])
        return NUMERIC.product([shape + r for r in range(k)]) * _mp(p["scale"]) ** k
    if family == "exponential":
        return mpmath.factorial(k) * (1 / _mp(p["rate"])) ** k
    if family == "laplace":
        return max(abs(_mp(p["loc"])) ** k, _mp(p["scale"]) ** k * mpmath.factorial(k))
    raise AssertionError(f"unknown family {family}")


def _reach(family: str, p) -> mpmath.mpf:
    """A typical |w| (a bound for bounded laws): phases omega * w need log10(omega * reach) more digits."""
    if family == "point":
        return abs(_mp(p["value"]))
    if family == "discrete":
        return max(abs(_mp(v)) for v in p["values"])
    if family == "uniform":
        return max(abs(_mp(p["low"])), abs(_mp(p["high"])))
    if family == "normal":
        return abs(_mp(p["mean"])) + mpmath.sqrt(_mp(p["var"]))
    if family == "laplace":
        return abs(_mp(p["loc"])) + _mp(p["scale"])
    if family == "gamma":
        return (_mp(p["shape"]) + 1) * _mp(p["scale"])
    if family == "exponential":
        return 1 / _mp(p["rate"])
    return mpmath.mpf(1)


def _char_moment(family: str, params, k: int, omega: Fraction):
    """E[w^k e^{i omega w}] to WORKING_DIGITS digits relative to E|w|^k, at the precision that needs."""
    p = dict(params)
    phase_digits = 0
    if omega:
        with mpmath.workdps(20):
            phase = abs(mpmath.mpf(omega.numerator) / omega.denominator) * _reach(family, p)
        if phase > 1:
            phase_digits = int(mpmath.log10(phase)) + 1
    digits = FIRST_DIGITS + phase_digits
    while True:
        with mpmath.workdps(digits):
            s = mpmath.mpf(omega.numerator) / omega.denominator
            sized = characteristic_moment(NUMERIC, family, p, k, s)
            value, magnitude, scale = sized.value, sized.size, _natural_size(family, p, k)
            needed = WORKING_DIGITS + GUARD_DIGITS + phase_digits
            if magnitude > scale and scale > 0:
                needed += int(mpmath.ceil(mpmath.log10(magnitude / scale)))
        if needed <= digits:
            with mpmath.workdps(WORKING_DIGITS):
                return +value, +scale
        if needed > MAX_DIGITS:
            raise AssertionError(f"E[w^{k} exp({omega} i w)] of {family}{tuple(p.items())} would need "
                                 f"{needed} digits")
        digits = needed + 10


# --- mixed moments ---------------------------------------------------------------------------------

def _trig_expansion(trig, zero=Fraction(0), add=lambda omega, shift: omega + shift) -> Dict:
    """prod cos(a w)^m sin(a w)^n as sum_omega c_omega e^{i omega w}, coefficients exact (re, im). The
    frequencies are Fractions, or SymPy expressions with `zero` = 0 and an `add` that keeps the keys in
    one form (expanded), so that the terms of one frequency meet."""
    terms: Dict[object, Tuple[Fraction, Fraction]] = {zero: (Fraction(1), Fraction(0))}
    half = Fraction(1, 2)
    for freq, m, n in trig:
        # cos = (e^{ia} + e^{-ia}) / 2 ; sin = (-i/2) e^{ia} + (i/2) e^{-ia}
        factors = [((freq, (half, Fraction(0))), (-freq, (half, Fraction(0))))] * m
        factors += [((freq, (Fraction(0), -half)), (-freq, (Fraction(0), half)))] * n
        for factor in factors:
            product: Dict[object, Tuple[Fraction, Fraction]] = {}
            for omega, (re, im) in terms.items():
                for shift, (fre, fim) in factor:
                    key = add(omega, shift)
                    ore, oim = product.get(key, (Fraction(0), Fraction(0)))
                    product[key] = (ore + re * fre - im * fim, oim + re * fim + im * fre)
            terms = {k: v for k, v in product.items() if v != (0, 0)}
    return terms


@lru_cache(maxsize=None)
def _char_moment_cached(family: str, params, k: int, omega: Fraction):
    return _char_moment(family, params, k, omega)


def mixed_moment(law: Law, power: int, trig: Tuple[Tuple[Fraction, int, int], ...] = ()) -> mpmath.mpf:
    """E[w^power * prod cos(freq w)^m sin(freq w)^n] for w ~ law, to WORKING_DIGITS digits."""
    total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
    with mpmath.workdps(WORKING_DIGITS):
        for omega, (re, im) in sorted(_trig_expansion(trig).items()):
            coefficient = mpmath.mpc(mpmath.mpf(re.numerator) / re.denominator,
                                     mpmath.mpf(im.numerator) / im.denominator)
            value, _ = _char_moment_cached(law.family, law.params, power, omega)
            term = coefficient * value
            total += term
            magnitude += abs(term)
        value = mpmath.re(total)
        # Exact zeros (odd moments of symmetric laws, E[sin w] at mean 0) come out as rounding noise.
        if abs(value) <= magnitude * mpmath.mpf(10) ** (-WORKING_DIGITS + 10):
            return mpmath.mpf(0)
        # |E[w^k cos^m sin^n]| <= E|w|^k (<= 1 without a power): a moment past it is a bug, never output
        if power == 0 and abs(value) > 1 + mpmath.mpf(10) ** -30:
            raise AssertionError(f"E[{_show_trig(trig)}] of {law.describe()} is {mpmath.nstr(value, 10)}, "
                                 f"outside [-1, 1]")
        return +value


def _show_trig(trig) -> str:
    parts = []
    for freq, m, n in trig:
        arg = "w" if freq == 1 else f"{freq}*w"
        parts += [f"cos({arg})^{m}"] * bool(m) + [f"sin({arg})^{n}"] * bool(n)
    return "*".join(parts) or "1"




def symbolic_mixed_moment(law: Law, power: int, trig=()) -> sympy.Expr:
    """E[w^power * prod cos(f w)^m sin(f w)^n] for w ~ law as a real SymPy expression of the parameters; the
    frequencies f may be expressions of parameters. Structural zeros (odd moments of a law centred at a fixed
    0) come out as exactly 0. With every parameter replaced by a number it evaluates (at 50 digits) to
    `mixed_moment`'s value (tests/test_parameters.py checks this on every family)."""
    params = dict(law.params)
    trig = tuple((sympy.Rational(f.numerator, f.denominator) if isinstance(f, Fraction) else f, m, n)
                 for f, m, n in trig)
    terms = _trig_expansion(trig, sympy.Integer(0), lambda omega, shift: sympy.expand(omega + shift))
    total = sympy.Integer(0)
    for omega, (re, im) in sorted(terms.items(), key=lambda item: sympy.srepr(item[0])):
        value = characteristic_moment(SYMBOLIC, law.family, params, power, omega)
        total += sympy.Rational(re.numerator, re.denominator) * value.re
        total -= sympy.Rational(im.numerator, im.denominator) * value.im
    return sympy.expand(total)
