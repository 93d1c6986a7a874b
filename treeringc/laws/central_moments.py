"""Central moments of the initial laws: what a central state holds at t = 0.

Takes a spec's `Law` of one state (a polynomial state, key (k,), or an angle, key (m, n) for its cos, sin)
or a `JointLaw` of several (normal or a mixture of normals); gives the mean for a key of order 1 and else the
central moment E[(x - E x)^alpha]: as a number at WORKING_DIGITS digits (`central_law_moment`,
`joint_central_moment`) or, for laws of run-time parameters, as a SymPy expression the generated code
evaluates (`symbolic_central_law_moment`, `central_closed_form`). Every route avoids the cancellation
E[x^k] - ... that a large location would cost: location families are centred exactly first, angles are
rotated by their mean angle, mixtures are expanded about the mixture mean with exact offsets.
"""
from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from itertools import product
from math import comb
from typing import Dict, Optional, Tuple

import mpmath
import sympy
from sympy.codegen.cfunctions import expm1

from ..errors import CentralUnavailable, SpecError
from ..frontend.expr import is_parametric
from .arithmetic import _mp
from .distributions import (WORKING_DIGITS, Law, _char_moment_cached, _trig_expansion, mixed_moment,
                            symbolic_mixed_moment)
from .gaussian import closed_form, cov_symbol, mean_symbol, split_key


def sub_indices(alpha: Tuple[int, ...]):
    """Every beta <= alpha (componentwise), alpha itself and 0 included."""
    return product(*(range(e + 1) for e in alpha))


def _binomial(alpha, beta) -> int:
    result = 1
    for a, b in zip(alpha, beta):
        result *= comb(a, b)
    return result



# --- initial laws in central coordinates ------------------------------------------------------------

def _law_mean(law: Law):
    """E[x] exactly (a SymPy number) for the families whose location `_centred_law` removes."""
    if law.family == "normal":
        return law["mean"]
    if law.family == "uniform":
        return (law["low"] + law["high"]) / 2
    if law.family == "laplace":
        return law["loc"]
    if law.family == "point":
        return law["value"]
    if law.family == "discrete":
        return sum(v * p for v, p in zip(law["values"], law["probs"]))
    return None


def _centred_law(law: Law) -> Optional[Law]:
    """The law of x - E[x] for location families (exact parameters), so that their central moments are
    computed without the cancellation E[x^k] - ... that a large location would cost even at 50 digits."""
    mean = _law_mean(law)
    if mean is None:
        return None
    if law.family == "normal":
        params = (("mean", 0), ("var", law["var"]))
    elif law.family == "uniform":
        half = (law["high"] - law["low"]) / 2
        params = (("low", -half), ("high", half))
    elif law.family == "laplace":
        params = (("loc", 0), ("scale", law["scale"]))
    elif law.family == "point":
        params = (("value", 0),)
    else:
        params = (("values", tuple(v - mean for v in law["values"])), ("probs", law["probs"]))
    return Law(law.family, tuple((k, sympy.sympify(v) if not isinstance(v, tuple) else v) for k, v in params),
               law.location)


def central_law_moment(law: Law, kind: str, key: Tuple[int, ...]) -> float:
    """What a central state holds at t = 0 under `law`: the mean for a key of order 1, else the central
    moment (for an angle, of the pair cos, sin), computed at 50 digits and rounded once."""
    with mpmath.workdps(WORKING_DIGITS):
        if kind == "poly":
            (k,) = key
            if k == 1:
                return float(mixed_moment(law, 1))
            if law.family == "normal":   # closed form: var^(k/2) (k - 1)!! for even k
                if k % 2:
                    return 0.0
                var = _mp(law["var"])
                return float(var ** (k // 2) * mpmath.fac2(k - 1))
            centred = _centred_law(law)
            if centred is not None:
                return float(mixed_moment(centred, k))
            mu = mixed_moment(law, 1)
            return float(sum(comb(k, j) * mixed_moment(law, j) * (-mu) ** (k - j) for j in range(k + 1)))
        m, n = key
        if m + n == 1:
            return float(mixed_moment(law, 0, ((Fraction(1), m, n),)))
        if law.family == "point":    # exactly 0, not a 50-digit residual of cos^2 - cos*cos
            return 0.0
        return float(_central_angle(law, m, n))


def symbolic_central_law_moment(law: Law, kind: str, key: Tuple[int, ...], state: str) -> sympy.Expr:
    """`central_law_moment` of a law that depends on parameters, as a SymPy expression of them that the
    generated code evaluates (MomentSystem.initial_laws) without subtracting large numbers:
    - a polynomial state: the mean, or the moments of the centred law x - E[x] (location families), or else
      the binomial expansion over raw moments with the cancellation done by SymPy (gamma: k theta^2);
    - an angle whose law is a location (normal, uniform, laplace, point) with only the location a
      parameter: theta = L + eps, so (cos theta - E cos, sin theta - E sin) is the rotation by L of the
      centred (cos eps, sin eps), whose central moments are numbers computed at 50 digits; the run time
      only rotates. A normal with a parametric spread takes `central_closed_form` (its zero at a zero spread
      factored out exactly); another family's parametric spread would make those moments differences of
      O(1) terms that cancel at small spreads, and is refused."""
    if kind == "poly":
        (k,) = key
        if k == 1:
            return symbolic_mixed_moment(law, 1)
        centred = _centred_law(law)
        if centred is not None:
            return _placeholder_moment(centred, k)
        mu = symbolic_mixed_moment(law, 1)
        total = sum(comb(k, j) * symbolic_mixed_moment(law, j) * (-mu) ** (k - j) for j in range(k + 1))
        return sympy.cancel(sympy.expand(total))
    centred = _centred_law(law) if law.family != "discrete" else None
    parametric_spread = centred is None or any(is_parametric(v) for _, value in centred.params
                                               for v in (value if isinstance(value, tuple) else (value,)))
    if parametric_spread and law.family == "normal":    # the normal closed form, stable at small spreads
        return central_closed_form(("angle",), key).xreplace({mean_symbol(0): law["mean"],
                                                             cov_symbol(0, 0): law["var"]})
    if parametric_spread:
        raise CentralUnavailable(law.location, f"the {law.family} initial law of angle '{state}' depends on "
                                 "parameters in its spread, which central coordinates do not take yet",
                                 "in central coordinates an angle's law may have a parametric spread only when it is a "
                                 "normal (whose central moments of cos/sin have a closed form stable at small "
                                 "spreads); for other laws only the location may be a parameter: give the spread "
                                 "as a number, or compile with --raw (central: false)")
    location = sympy.sympify(_law_mean(law))
    c, s = sympy.cos(location), sympy.sin(location)
    m, n = key
    with mpmath.workdps(WORKING_DIGITS):
        def number(a, b):
            if a + b == 0:
                return sympy.Integer(1)
            if a + b == 1:
                return sympy.Float(mixed_moment(centred, 0, ((Fraction(1), a, b),)), 30)
            return sympy.Float(mpmath.mpf(_central_angle(centred, a, b)), 30)

        if m + n == 1:   # E[cos theta] = cos L E[cos eps] - sin L E[sin eps], E[sin theta] likewise
            ec, es = number(1, 0), number(0, 1)
            return c * ec - s * es if m else s * ec + c * es
        # E[(c A - s B)^m (s A + c B)^n] with A, B the centred cos eps, sin eps
        a_, b_ = sympy.symbols("A B")
        polynomial = sympy.Poly(sympy.expand((c * a_ - s * b_) ** m * (s * a_ + c * b_) ** n), a_, b_)
        total = sympy.Integer(0)
        for (a, b), coefficient in polynomial.terms():
            if a + b == 1:
                continue           # first-order central moments are zero
            total += coefficient * number(a, b)
        return total


def _placeholder_moment(law: Law, k: int) -> sympy.Expr:
    """E[x^k] of a centred law whose parameters are expressions of the parameters (a uniform's half-width
    (hi - lo)/2): computed over one symbol per such expression, substituted afterwards, so that SymPy's
    expansion of the closed form never multiplies out (hi - lo)^k into powers of hi and lo that cancel."""
    names: Dict[str, sympy.Symbol] = {}
    values = {}

    def placeholder(value):
        if not is_parametric(value):
            return value
        key = sympy.srepr(value)
        if key not in names:
            names[key] = sympy.Symbol(f"_centred{len(names)}", positive=law.family != "discrete")
            values[names[key]] = value
        return names[key]

    params = tuple((key, tuple(placeholder(v) for v in value) if isinstance(value, tuple) else placeholder(value))
                   for key, value in law.params)
    return symbolic_mixed_moment(Law(law.family, params, law.location), k).xreplace(values)


def _central_angle(law: Law, m: int, n: int):
    """E[(cos x - E cos x)^m (sin x - E sin x)^n] at the working precision."""
    unit = Fraction(1)
    mc = mixed_moment(law, 0, ((unit, 1, 0),))
    ms = mixed_moment(law, 0, ((unit, 0, 1),))
    total = mpmath.mpf(0)
    for a in range(m + 1):
        for b in range(n + 1):
            raw = mixed_moment(law, 0, ((unit, a, b),)) if a + b else mpmath.mpf(1)
            total += comb(m, a) * comb(n, b) * raw * (-mc) ** (m - a) * (-ms) ** (n - b)
    return total


# --- disturbances in central coordinates: moments of w - E[w] -----------------------------------------
#
# The central form writes a disturbance as E[w] + (w - E[w]) (treeringc.algebra.central), so the moments its
# updates need are E[(w - E w)^k T(w)] (T a product of cos/sin of w). They come from the law's spread, never
# from E[w^k] - ...: a difference of raw moments keeps no digit of a variance far below the mean squared.

def disturbance_mean(law: Law) -> sympy.Expr:
    """E[w] exactly (a SymPy number, or an expression of the parameters)."""
    if law.family == "discrete" and law_has_parameters(law):
        total = sum(law["probs"], sympy.Integer(0))     # parametric probabilities are normalised (arithmetic)
        return sum(v * p for v, p in zip(law["values"], law["probs"])) / total
    mean = _law_mean(law)
    if mean is not None:
        return sympy.sympify(mean)
    if law.family == "gamma":
        return law["shape"] * law["scale"]
    if law.family == "exponential":
        return 1 / law["rate"]
    if law.family == "beta":
        return law["alpha"] / (law["alpha"] + law["beta"])
    raise AssertionError(f"unknown family {law.family}")


def law_has_parameters(law: Law) -> bool:
    return any(is_parametric(v) for _, value in law.params
               for v in (value if isinstance(value, tuple) else (value,)))


def symbolic_central_mixed_moment(law: Law, power: int, trig=()) -> sympy.Expr:
    """E[(w - E w)^power prod cos(f w)^m sin(f w)^n] as a SymPy expression (exact for a law of numbers)
    that floating point evaluates without cancellation at any spread:
    - power 0: the raw trigonometric moment;
    - a location family (normal, uniform, Laplace, point): the moments of the centred law, its spread a
      placeholder so that (hi - lo)^k of a uniform is never multiplied out;
    - discrete: sum q_i d_i^k over the deviations d_i = sum_l q_l (v_i - v_l), which hold no large number;
    - gamma, exponential, beta: the binomial expansion with the cancellation done by SymPy (gamma: k theta^2,
      2 k theta^3, 3 k (k + 2) theta^4, ...: positive terms);
    - a power times cos/sin: the binomial expansion, the location's terms cancelled by SymPy."""
    if power == 0:
        return symbolic_mixed_moment(law, 0, trig)
    if not trig:
        if law.family in ("normal", "uniform", "laplace", "point"):
            return _placeholder_moment(_centred_law(law), power)
        if law.family == "discrete":
            return _discrete_central(law, power)
    mean = disturbance_mean(law)
    total = sum(comb(power, j) * (-mean) ** (power - j) * symbolic_mixed_moment(law, j, trig)
                for j in range(power + 1))
    return sympy.expand(total) if trig else sympy.factor(sympy.expand(total))


def _discrete_central(law: Law, power: int) -> sympy.Expr:
    probs = law["probs"]
    total = sum(probs, sympy.Integer(0))
    q = [p / total for p in probs]
    values = law["values"]
    deviations = [sum((ql * (vi - vl) for ql, vl in zip(q, values) if vi != vl), sympy.Integer(0))
                  for vi in values]
    return sum((qi * d ** power for qi, d in zip(q, deviations)), sympy.Integer(0))


def central_mixed_moment(law: Law, power: int, trig=()) -> mpmath.mpf:
    """`symbolic_central_mixed_moment` of a law of numbers at WORKING_DIGITS digits: without cos/sin, its exact
    value rounded once; with them, the centred law's E[(w - m)^k e^{i omega (w - m)}] rotated by e^{i omega m}
    (location families and discrete), else the binomial expansion over 50-digit raw moments."""
    with mpmath.workdps(WORKING_DIGITS):
        if power == 0:
            return mixed_moment(law, 0, trig)
        if not trig:
            exact = symbolic_central_mixed_moment(law, power)
            return mpmath.mpf(0) if exact == 0 else _mp(exact)
        centred = _centred_law(law)
        mean = disturbance_mean(law)
        if centred is None:
            m = _mp(mean)
            return mpmath.fsum(comb(power, j) * (-m) ** (power - j) * mixed_moment(law, j, trig)
                               for j in range(power + 1))
        terms = []
        for omega, (re, im) in sorted(_trig_expansion(trig).items()):
            shift = sympy.Rational(omega.numerator, omega.denominator) * mean
            with mpmath.workdps(WORKING_DIGITS + 10 + int(mpmath.log10(abs(_mp(shift)) + 1))):
                phase = _mp(shift)
                rotation = mpmath.mpc(mpmath.cos(phase), mpmath.sin(phase))
            value, _ = _char_moment_cached(centred.family, centred.params, power, omega)
            terms.append(mpmath.mpc(_mp(sympy.Rational(re.numerator, re.denominator)),
                                    _mp(sympy.Rational(im.numerator, im.denominator))) * rotation * value)
        real = mpmath.re(mpmath.fsum(terms))
        # an exact zero (an odd moment of a symmetric law) comes out as rounding noise of the terms
        noise = mpmath.fsum(abs(t) for t in terms) * mpmath.mpf(10) ** (10 - WORKING_DIGITS)
        return mpmath.mpf(0) if abs(real) <= noise else +real


# --- joint normal laws in central coordinates --------------------------------------------------------

@lru_cache(maxsize=None)
def central_closed_form(kinds: Tuple[str, ...], key: Tuple[int, ...]) -> sympy.Expr:
    """What a central state holds for `key` (flattened as in gaussian.split_key) when the states of `kinds`
    are jointly normal: the mean for a key of order 1, else the central moment, as an expression in mean{i}
    and cov{i}_{j} that never subtracts a large number:
    - polynomial deviations x - E x are N(0, S): Isserlis over the centred normal, no mean enters;
    - an angle theta_j = mu_j + eps_j: (cos theta_j - E cos, sin theta_j - E sin) is the rotation by mu_j of
      (A_j, B_j) = (cos eps_j - exp(-S_jj/2), sin eps_j), so the mean angle enters only through cos mu_j and
      sin mu_j, and the moments of (x - E x, eps) are those of a normal of mean 0."""
    if sum(key) == 1:
        return closed_form(kinds, key)
    k = len(kinds)
    zero = {mean_symbol(i): 0 for i in range(k)}
    powers, trig = split_key(kinds, key)
    angles = [i for i, kind in enumerate(kinds) if kind == "angle"]
    a_symbols = sympy.symbols(f"A0:{len(angles)}")
    b_symbols = sympy.symbols(f"B0:{len(angles)}")
    rotated = sympy.Integer(1)
    for j, (i, (m, n)) in enumerate(zip(angles, trig)):
        c, s = sympy.cos(mean_symbol(i)), sympy.sin(mean_symbol(i))
        rotated *= (c * a_symbols[j] - s * b_symbols[j]) ** m * (s * a_symbols[j] + c * b_symbols[j]) ** n
    generators = a_symbols + b_symbols
    terms = sympy.Poly(sympy.expand(rotated), *generators).terms() if generators else [((), rotated)]
    total = sympy.Integer(0)
    for monomial, coefficient in terms:
        p, q = monomial[:len(angles)], monomial[len(angles):]
        inner = sympy.Integer(0)
        for r in product(*(range(e + 1) for e in p)):
            flat, pi, ai = [], 0, 0
            for kind in kinds:
                if kind == "angle":
                    flat += [r[ai], q[ai]]
                    ai += 1
                else:
                    flat.append(powers[pi])
                    pi += 1
            value = closed_form(kinds, tuple(flat)).xreplace(zero)
            if value == 0:
                continue
            for j, i in enumerate(angles):
                value *= comb(p[j], r[j]) * (-sympy.exp(-cov_symbol(i, i) / 2)) ** (p[j] - r[j])
            inner += value
        if len(angles) == 1:
            inner = _stable_in_spread(inner, cov_symbol(angles[0], angles[0]))
        total += coefficient * inner
    return total


def _stable_in_spread(expr: sympy.Expr, variance: sympy.Symbol) -> sympy.Expr:
    """A centred moment E[(x - E x)^a A^p B^q] of one angle's deviation, with the zero it has at a zero
    angle spread taken out exactly. Its exponentials are powers of u = exp(-S/2) (S the angle's variance), so
    it is a polynomial P(u) with coefficients in the other covariance entries; P(u) = (u - 1)^k Q(u) exactly,
    and (u - 1)^k = expm1(-S/2)^k is evaluated without cancellation, where P(u) itself would be a difference
    of numbers near 1 (Var[cos eps] = (1 - exp(-S))^2 / 2, about S^2 / 2, computed from 1/2 + exp(-2S)/2 -
    exp(-S) keeps no digit at S = 1e-8)."""
    u = sympy.Dummy("u")

    def power(e):
        ratio = sympy.nsimplify(e.args[0] / variance)
        if not (ratio.is_Rational and (-2 * ratio).is_Integer and -2 * ratio >= 0):
            raise ValueError
        return u ** int(-2 * ratio)

    try:
        replaced = expr.replace(lambda e: isinstance(e, sympy.exp), power)
    except ValueError:
        return expr
    if replaced.has(sympy.exp) or variance in replaced.free_symbols and not replaced.is_polynomial(u):
        return expr
    polynomial = sympy.Poly(sympy.expand(replaced), u)
    order = 0
    while polynomial.degree() > 0:
        quotient, remainder = sympy.div(polynomial, sympy.Poly(u - 1, u))
        if not remainder.is_zero:
            break
        polynomial, order = quotient, order + 1
    if order == 0:
        return expr
    return expm1(-variance / 2) ** order * polynomial.as_expr().xreplace({u: sympy.exp(-variance / 2)})


def joint_central_moment(law, kinds: Tuple[str, ...], key: Tuple[int, ...]) -> mpmath.mpf:
    """`central_closed_form` of the spec's joint law (a JointLaw, states in `kinds` order) at WORKING_DIGITS
    digits. A mixture's central moments are about the mixture mean: each component contributes its own
    central moments shifted by its offset from the mixture mean, d = mean_k - mean (exact rationals for
    polynomial states, 50-digit differences of E[cos], E[sin] for angles), so no large location cancels."""
    with mpmath.workdps(WORKING_DIGITS):
        slots = [(i, None) if kind != "angle" else (i, c) for i, kind in enumerate(kinds)
                 for c in ((None,) if kind != "angle" else (0, 1))]
        components = []
        for component in law.components:
            values = {mean_symbol(i): sympy.sympify(v) for i, v in enumerate(component.mean)}
            values.update({cov_symbol(i, j): sympy.sympify(component.cov[i][j])
                           for i in range(len(kinds)) for j in range(i, len(kinds))})
            components.append((_mp(component.weight), values))

        def evaluate(expr, values):
            return _mp(sympy.sympify(expr).xreplace(values))

        def unit(position):
            return tuple(1 if p == position else 0 for p in range(len(slots)))

        means = []
        for _, values in components:
            means.append([evaluate(closed_form(kinds, unit(p)), values) for p in range(len(slots))])
        exact_means = []       # polynomial means stay exact, for exact offsets
        for component in law.components:
            exact_means.append([sympy.sympify(component.mean[i]) for i, c in slots])
        if sum(key) == 1:
            position = key.index(1)
            if slots[position][1] is None:
                return _mp(sum(sympy.sympify(c.weight) * m[position] for c, m in zip(law.components, exact_means)))
            return mpmath.fsum(w * m[position] for (w, _), m in zip(components, means))
        mixture = []
        for p, (i, c) in enumerate(slots):
            if c is None:
                mixture.append(sum(sympy.sympify(comp.weight) * m[p] for comp, m in zip(law.components, exact_means)))
            else:
                mixture.append(mpmath.fsum(w * m[p] for (w, _), m in zip(components, means)))
        total = mpmath.mpf(0)
        for (weight, values), m, exact in zip(components, means, exact_means):
            offsets = [_mp(exact[p] - mixture[p]) if c is None else m[p] - mixture[p]
                       for p, (i, c) in enumerate(slots)]
            for beta in sub_indices(key):
                order = sum(beta)
                if order == 1:
                    continue
                central = mpmath.mpf(1) if order == 0 else evaluate(central_closed_form(kinds, beta), values)
                if not central:
                    continue
                shift = mpmath.mpf(_binomial(key, beta))
                for p, (e, b) in enumerate(zip(key, beta)):
                    if e > b:
                        shift *= offsets[p] ** (e - b)
                total += weight * shift * central
        return +total
