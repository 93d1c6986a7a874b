"""Probability laws and their mixed polynomial-trigonometric moments, from characteristic functions.

Every moment E[w^k prod cos(a w)^m sin(b w)^n] is a finite sum of E[w^k e^{i omega w}] (expand cos and sin
into exponentials), and E[w^k e^{i omega w}] = (-i)^k Phi^(k)(omega) is known in closed form for each family
(uniform: by parts about the midpoint; beta: 1F1). Each is correct to WORKING_DIGITS digits relative to
E|w|^k, at a working precision chosen from the magnitudes of its terms and phases, and is rounded to a double
only when the moment system is emitted.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from math import comb
from typing import Callable, Dict, Optional, Tuple

import mpmath
import sympy

from ..errors import Location
from ..frontend.expr import decide_sign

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
    """An exact parameter at the current working precision (parameters may be expressions such as pi/2)."""
    if isinstance(value, sympy.Rational) or isinstance(value, int):
        value = sympy.Rational(value)
        return mpmath.mpf(int(value.p)) / int(value.q)
    return mpmath.mpf(sympy.Float(value.evalf(mpmath.mp.dps + 10), mpmath.mp.dps + 10)._mpf_)


# --- E[X^k e^{i s X}] for each family ---------------------------------------------------------------
#
# Each family returns (value, magnitude, scale): `magnitude` bounds the terms the computation added (so
# magnitude * 10^-digits bounds its rounding error) and `scale` is a lower bound on E[|X|^k], the natural
# size of the result. `_char_moment` reruns at a higher precision until the rounding error is below
# 10^-(WORKING_DIGITS + GUARD_DIGITS) * scale: wide laws and high frequencies cancel many digits.

GUARD_DIGITS = 5
FIRST_DIGITS = WORKING_DIGITS + 20
MAX_DIGITS = 20_000
UNIFORM_SERIES_BELOW = 20       # |t| below which E[V^j e^{itV}] of V uniform on [-1, 1] is a power series


def _rising(a, k: int):
    """(a)_k as a product: mpmath.rf(1e120, 1) is 1.0."""
    result = mpmath.mpf(1)
    for r in range(k):
        result *= a + r
    return result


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


def _exp_i(x):
    return mpmath.mpc(mpmath.cos(x), mpmath.sin(x))


def _point(p, k: int, s):
    v = _mp(p["value"])
    size = abs(v) ** k
    return v ** k * _exp_i(s * v), size, size


def _discrete(p, k: int, s):
    total, size = mpmath.mpc(0), mpmath.mpf(0)
    for v, pr in zip(p["values"], p["probs"]):
        v, pr = _mp(v), _mp(pr)
        total += pr * v ** k * _exp_i(s * v)
        size += pr * abs(v) ** k
    return total, size, size


def _normal(p, k: int, s):
    """E[(mu + sigma Z)^k e^{is(mu + sigma Z)}] = e^{is mu - s^2 var / 2} E[(c + sigma Z)^k], c = mu + i s var."""
    mu, var = _mp(p["mean"]), _mp(p["var"])
    sigma = mpmath.sqrt(var)
    c = mpmath.mpc(mu, s * var)
    damping = mpmath.exp(-s * s * var / 2)
    total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
    for j in range(0, k + 1, 2):
        term = comb(k, j) * c ** (k - j) * sigma ** j * _double_factorial(j - 1)
        total += term
        magnitude += abs(term)
    # Anderson's inequality: E|mu + sigma Z|^k >= max(|mu|^k, sigma^k E|Z|^k)
    absolute_z = 2 ** mpmath.mpf(k / 2) * mpmath.gamma(mpmath.mpf(k + 1) / 2) / mpmath.sqrt(mpmath.pi)
    scale = max(abs(mu) ** k, sigma ** k * absolute_z)
    return _exp_i(s * mu) * damping * total, damping * magnitude, scale


def _uniform_unit(j: int, t):
    """E[V^j e^{itV}] for V uniform on [-1, 1], with the magnitude of its terms."""
    if abs(t) < UNIFORM_SERIES_BELOW:
        # sum_n (it)^n / n! E[V^(j+n)], E[V^m] = 1/(m+1) for even m, 0 for odd m
        total, magnitude, power = mpmath.mpc(0), mpmath.mpf(0), mpmath.mpc(1)
        eps = mpmath.mpf(10) ** (-mpmath.mp.dps - 5)
        n = 0
        while True:
            if (j + n) % 2 == 0:
                term = power / (j + n + 1)
                total += term
                magnitude += abs(term)
                if n > abs(t) and abs(term) < eps:
                    return total, magnitude
            n += 1
            power *= 1j * t / n
    # by parts: (1/2) [e^{itv} sum_i (-1)^i j!/(j-i)! v^(j-i) / (it)^(i+1)] from v = -1 to 1
    total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
    falling, inverse = mpmath.mpf(1), 1 / mpmath.mpc(0, t)
    ends = (_exp_i(t), _exp_i(-t))
    for i in range(j + 1):
        sign_minus = -1 if (j - i) % 2 else 1        # (-1)^(j-i): v^(j-i) at v = -1
        term = (-1) ** i * falling * inverse ** (i + 1) * (ends[0] - sign_minus * ends[1]) / 2
        total += term
        magnitude += falling * abs(inverse) ** (i + 1)
        falling *= j - i
    return total, magnitude


def _uniform(p, k: int, s):
    """U = c + h V, c the midpoint and h the half-width (both exact), V uniform on [-1, 1]."""
    low, high = p["low"], p["high"]
    c, h = _mp((low + high) / 2), _mp((high - low) / 2)
    t = s * h
    total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
    for j in range(k + 1):
        unit, unit_magnitude = _uniform_unit(j, t)
        factor = comb(k, j) * c ** (k - j) * h ** j
        total += factor * unit
        magnitude += abs(factor) * unit_magnitude
    a, b = abs(_mp(low)), abs(_mp(high))
    if decide_sign(low) * decide_sign(high) < 0:
        scale = (a ** (k + 1) + b ** (k + 1)) / ((k + 1) * (a + b))
    else:   # (b^(k+1) - a^(k+1)) / ((k+1)(b-a)) as a sum of positive terms
        scale = sum((a ** r * b ** (k - r) for r in range(k + 1)), mpmath.mpf(0)) / (k + 1)
    return _exp_i(s * c) * total, magnitude, scale


def _beta(p, k: int, s):
    """E[B^k e^{isB}] = (alpha)_k / (alpha + beta)_k 1F1(alpha + k; alpha + beta + k; is)."""
    alpha, beta = _mp(p["alpha"]), _mp(p["beta"])
    raw = mpmath.mpf(1)
    for r in range(k):
        raw *= (alpha + r) / (alpha + beta + r)
    if not s:
        return mpmath.mpc(raw), raw, raw
    # mpmath raises the precision of the hypergeometric sum itself as far as its cancellation needs
    value = raw * mpmath.hyp1f1(alpha + k, alpha + beta + k, mpmath.mpc(0, s))
    return value, abs(value), raw


def _gamma_standard(shape, k: int, s):
    """Gamma(shape, scale 1): (shape)_k (1 - is)^-(shape + k), the power as modulus and phase so that huge
    shapes keep their digits: |1 - is|^-(a) = exp(-a/2 log1p(s^2)), arg = a atan(s)."""
    exponent = shape + k
    extra = int(mpmath.log10(max(mpmath.mpf(1), abs(exponent * s)))) + 5
    with mpmath.extradps(extra):
        modulus = mpmath.exp(-exponent / 2 * mpmath.log1p(s * s))
        phase = exponent * mpmath.atan(s)
        value = _rising(shape, k) * modulus * _exp_i(phase)
    return +value


def _gamma(p, k: int, s):
    shape, scale = _mp(p["shape"]), _mp(p["scale"])
    moment = _rising(shape, k) * scale ** k
    return scale ** k * _gamma_standard(shape, k, s * scale), moment, moment


def _exponential(p, k: int, s):
    scale = 1 / _mp(p["rate"])
    moment = mpmath.factorial(k) * scale ** k
    return scale ** k * _gamma_standard(mpmath.mpf(1), k, s * scale), moment, moment


def _laplace(p, k: int, s):
    """loc + b L, L = +-E with E ~ Exp(1) and a fair sign: E[L^j e^{itL}] = j!/2 ((1-it)^-(j+1) + (-1)^j (1+it)^-(j+1))."""
    mu, b = _mp(p["loc"]), _mp(p["scale"])
    t = s * b
    total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
    for j in range(k + 1):
        unit = mpmath.factorial(j) / 2 * ((1 - 1j * t) ** -(j + 1) + (-1) ** j * (1 + 1j * t) ** -(j + 1))
        factor = comb(k, j) * mu ** (k - j) * b ** j
        total += factor * unit
        magnitude += abs(factor) * mpmath.factorial(j) * abs(1 - 1j * t) ** -(j + 1)
    scale = max(abs(mu) ** k, b ** k * mpmath.factorial(k))
    return _exp_i(s * mu) * total, magnitude, scale


_FAMILY_MOMENTS = {"point": _point, "discrete": _discrete, "normal": _normal, "uniform": _uniform,
                   "beta": _beta, "gamma": _gamma, "exponential": _exponential, "laplace": _laplace}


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
    compute = _FAMILY_MOMENTS[family]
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
            value, magnitude, scale = compute(p, k, s)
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
