"""The two arithmetics the law moments are written over: mpmath numbers and SymPy expressions.

Takes nothing from the rest of the compiler; gives `NUMERIC` and `SYMBOLIC`, two objects with the same
small protocol that `characteristic` writes each family's E[w^k e^{i omega w}] over once:

- reals are the arithmetic's own numbers (`real` lifts an exact parameter: an mpmath mpf at the current
  working precision, or the SymPy expression itself), combined with +, -, *, / and ** as usual;
- complex values (`complex`, `zero`, `expi`, `i_power`, and the results of the special functions) support
  `+` between them and `*` with each other or with a real (the complex value on the left);
- special functions that an arithmetic computes its own stable way, or refuses (`NoRunTimeClosedForm`)
  where no closed form is accurate in floating point at run time: (1 - i s)^-a, 1F1 and the uniform's
  E[V^j e^{itV}].

A numeric complex value carries, besides its value, the size of its computation: the same formula with every
term replaced by its absolute value. Its rounding error is at most size * 10^-digits, which is what
`distributions._char_moment` raises the precision by until it is below the result's natural size.
"""
from __future__ import annotations

from math import comb
from typing import Dict, Tuple

import mpmath
import sympy
from sympy.codegen.cfunctions import log1p

UNIFORM_SERIES_BELOW = 20       # |t| below which E[V^j e^{itV}] of V uniform on [-1, 1] is a power series


class NoRunTimeClosedForm(Exception):
    """A moment that would have to be evaluated at run time has no closed form treeringc can print."""

    def __init__(self, family: str, key: str, reason: str):
        super().__init__(reason)
        self.family, self.key, self.reason = family, key, reason


def _mp(value) -> mpmath.mpf:
    """An exact parameter at the current working precision (parameters may be expressions such as pi/2)."""
    if isinstance(value, sympy.Rational) or isinstance(value, int):
        value = sympy.Rational(value)
        return mpmath.mpf(int(value.p)) / int(value.q)
    return mpmath.mpf(sympy.Float(value.evalf(mpmath.mp.dps + 10), mpmath.mp.dps + 10)._mpf_)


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


# --- complex values of either arithmetic -----------------------------------------------------------

class _TwoParts:
    """Two numbers that add componentwise (a complex value's parts, or a value and its size); the subclass
    says how they multiply."""

    __slots__ = ("first", "second")

    def __init__(self, first, second):
        self.first, self.second = first, second

    def __add__(self, other):
        return type(self)(self.first + other.first, self.second + other.second)

    def __mul__(self, other):
        """By another value of the same kind, or by a real of the arithmetic (on the right)."""
        return self._times(other) if isinstance(other, _TwoParts) else self._scaled(other)


# --- numbers: mpmath at the working precision, with the size of the computation ---------------------

class Sized(_TwoParts):
    """An mpmath complex value and the size of the terms that made it (>= |value|)."""

    __slots__ = ()
    value = property(lambda self: self.first)
    size = property(lambda self: self.second)

    def _times(self, other: "Sized") -> "Sized":
        return Sized(self.value * other.value, self.size * other.size)

    def _scaled(self, real) -> "Sized":
        return Sized(self.value * real, self.size * abs(real))


class Numeric:
    """mpmath numbers at the current working precision (mpmath.workdps of the caller)."""

    @property
    def zero(self) -> Sized:
        return Sized(mpmath.mpc(0), mpmath.mpf(0))

    def real(self, value) -> mpmath.mpf:
        return _mp(value)

    def complex(self, real) -> Sized:
        return Sized(mpmath.mpc(real), abs(real))

    def is_zero(self, x) -> bool:
        return not x

    def sqrt(self, x):
        return mpmath.sqrt(x)

    def exp(self, x):
        return mpmath.exp(x)

    def double_factorial(self, n: int):
        return _double_factorial(n)

    def product(self, factors):
        result = mpmath.mpf(1)      # a product by hand: mpmath.rf(1e120, 1) is 1.0
        for factor in factors:
            result *= factor
        return result

    def probabilities(self, probs):
        """A numeric law's probabilities as given: the loader checked that they sum to 1."""
        return [_mp(p) for p in probs]

    def expi(self, x) -> Sized:
        return Sized(_exp_i(x), mpmath.mpf(1))

    def i_power(self, p: int) -> Sized:
        return Sized((mpmath.mpc(1), mpmath.mpc(0, 1), mpmath.mpc(-1), mpmath.mpc(0, -1))[p % 4], mpmath.mpf(1))

    def one_minus_i_power(self, s, exponent) -> Sized:
        """(1 - is)^-exponent as modulus and phase, so that huge exponents keep their digits:
        |1 - is|^-a = exp(-a/2 log1p(s^2)), arg = a atan(s)."""
        extra = int(mpmath.log10(max(mpmath.mpf(1), abs(exponent * s)))) + 5
        with mpmath.extradps(extra):
            modulus = mpmath.exp(-exponent / 2 * mpmath.log1p(s * s))
            value = modulus * _exp_i(exponent * mpmath.atan(s))
        return Sized(+value, +modulus)

    def hyp1f1(self, a, b, s) -> Sized:
        """1F1(a; b; is): mpmath raises the precision of the hypergeometric sum as far as its cancellation
        needs, so its size is its modulus."""
        value = mpmath.hyp1f1(a, b, mpmath.mpc(0, s))
        return Sized(value, abs(value))

    def uniform_unit(self, j: int, t) -> Sized:
        """E[V^j e^{itV}] for V uniform on [-1, 1]."""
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
                        return Sized(total, magnitude)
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
        return Sized(total, magnitude)


# --- closed forms: SymPy expressions, complex values as (real, imaginary) pairs of real expressions ---

_ZERO, _ONE = sympy.Integer(0), sympy.Integer(1)


class Pair(_TwoParts):
    """A complex SymPy value as real and imaginary parts, both real expressions of the parameters."""

    __slots__ = ()
    re = property(lambda self: self.first)
    im = property(lambda self: self.second)

    def _times(self, other: "Pair") -> "Pair":
        return Pair(self.re * other.re - self.im * other.im, self.re * other.im + self.im * other.re)

    def _scaled(self, real) -> "Pair":
        return Pair(self.re * real, self.im * real)


class Symbolic:
    """SymPy expressions of the run-time parameters, which the generated code evaluates."""

    zero = Pair(_ZERO, _ZERO)

    def real(self, value):
        return sympy.sympify(value)

    def complex(self, real) -> Pair:
        return Pair(real, _ZERO)

    def is_zero(self, x) -> bool:
        return x == 0

    def sqrt(self, x):
        return sympy.sqrt(x)

    def exp(self, x):
        return sympy.exp(x)

    def double_factorial(self, n: int):
        return sympy.factorial2(n)

    def product(self, factors):
        return sympy.Mul(*factors)

    def probabilities(self, probs):
        """Parametric probabilities sum to 1 only to 10^-12 (checked at run time): the moments normalise."""
        total = sum(probs, _ZERO)
        return [p / total for p in probs]

    def expi(self, x) -> Pair:
        return Pair(_ONE, _ZERO) if x == 0 else Pair(sympy.cos(x), sympy.sin(x))

    def i_power(self, p: int) -> Pair:
        return Pair(*((_ONE, _ZERO), (_ZERO, _ONE), (-_ONE, _ZERO), (_ZERO, -_ONE))[p % 4])

    def one_minus_i_power(self, s, exponent) -> Pair:
        """(1 - is)^-exponent: for an integer exponent n, (1 + is)^n / (1 + s^2)^n, a polynomial over a power
        without branch cuts; else modulus and angle."""
        exponent = sympy.sympify(exponent)
        if s == 0:
            return Pair(_ONE, _ZERO)
        if exponent.is_Integer:
            n = int(exponent)
            total = self.zero
            for j in range(n + 1):
                total = total + self.i_power(j) * (comb(n, j) * s ** j)
            return total * (1 + s ** 2) ** -n
        # |1 - is|^-a = exp(-a/2 log1p(s^2)): (1 + s^2)^(-a/2) would carry the rounding of 1 + s^2 times a/2
        # (3e-9 relative at a = 1e8, nothing left where s^2 is below an ulp of 1 and a s^2 is not)
        if s.free_symbols:
            logarithm = log1p(s ** 2)
        else:     # a number: log1p at 60 digits (SymPy's evalf of log1p(1e-40) is 0)
            with mpmath.workdps(60):
                logarithm = sympy.Float(mpmath.log1p(_mp(s) ** 2), 40)
        modulus = sympy.exp(-exponent / 2 * logarithm)
        angle = exponent * sympy.atan(s)
        return Pair(modulus * sympy.cos(angle), modulus * sympy.sin(angle))

    def hyp1f1(self, a, b, s) -> Pair:
        raise NoRunTimeClosedForm("beta", "alpha/beta", "the characteristic function of a beta law has no "
                                  "elementary closed form")

    def uniform_unit(self, j: int, t) -> Pair:
        """E[V^j e^{itV}] for V uniform on [-1, 1], in a form stable in floating point: at t = 0 a number, for
        j = 0 the sinc, for 1 <= j <= UNIFORM_RUNTIME_MOST_POWER the integral's power series below
        |t| = uniform_switch(j) and its closed form (integration by parts, which cancels as t -> 0) above."""
        if t == 0:
            return Pair(sympy.Rational(1, j + 1) if j % 2 == 0 else _ZERO, _ZERO)
        if j == 0:
            return Pair(sympy.sinc(t), _ZERO)
        if j > UNIFORM_RUNTIME_MOST_POWER:
            raise NoRunTimeClosedForm("uniform", "low/high", f"E[w^k cos/sin(...)] at a run-time frequency is "
                                      f"built for k <= {UNIFORM_RUNTIME_MOST_POWER} (here k = {j})")
        value = uniform_half_integral(j, t)
        return Pair(value, _ZERO) if j % 2 == 0 else Pair(_ZERO, value)


# E[V^j e^{itV}] at a run-time t: j up to this power (the switch and the series length are tested up to it)
UNIFORM_RUNTIME_MOST_POWER = 8


def uniform_switch(j: int) -> int:
    """|t| below which int_0^1 v^j cos/sin(t v) dv is summed as its power series at run time: above, the
    closed form loses at most a few units in the last place (tests/test_uniform_runtime.py), below, the
    series' alternating terms stay under 4 times its value's scale."""
    return 3 if j <= 6 else 4


def uniform_series_terms(j: int) -> int:
    """Terms of the power series so that the first one left out is below 2^-150 of the value's scale at the
    switch: the series is then as exact as the compile-time moments (40 digits), not only in double."""
    bound, n = uniform_switch(j), 0
    while sympy.Integer(bound) ** (2 * n + 1) / sympy.factorial(2 * n + 1) / (j + 2 * n + 2) > sympy.Rational(
            1, (j + 1) * 2 ** 150):
        n += 1
    return n + 1


def uniform_half_integral(j: int, t) -> sympy.Expr:
    """int_0^1 v^j cos(t v) dv for even j, int_0^1 v^j sin(t v) dv for odd j (= E[V^j cos(tV)], E[V^j
    sin(tV)]), as Piecewise(series at small |t|, closed form elsewhere). The closed form reads t through a
    safe t (about the switch where the series is taken), so it never divides by 0 and its derivative in the
    untaken branch stays finite (JAX differentiates both). The series (degree < 62 in t; a safe t there
    would be a sum whose powers SymPy expands, slowing the compile 20-fold) overflows in its untaken branch
    beyond |t| ~ 1e5: the value stays right (numpy warns), JAX's derivative is NaN there."""
    switch = uniform_switch(j)
    small = sympy.Abs(t) < switch
    series = _ZERO
    for n in reversed(range(uniform_series_terms(j))):
        power = 2 * n + j % 2
        series += (-1) ** n * t ** power / (sympy.factorial(power) * (j + power + 1))
    # t where the closed form is taken, about the switch elsewhere; a sum, since SymPy folds powers (1/t^2)
    # into a Piecewise and would divide by t in both branches
    safe = t + sympy.Piecewise((switch - t, small), (_ZERO, True))
    cosine, sine = sympy.sin(safe) / safe, (1 - sympy.cos(safe)) / safe
    for i in range(1, j + 1):
        cosine, sine = sympy.sin(safe) / safe - i * sine / safe, -sympy.cos(safe) / safe + i * cosine / safe
    return sympy.Piecewise((series, small), (cosine if j % 2 == 0 else sine, True))


NUMERIC = Numeric()
SYMBOLIC = Symbolic()
