"""The central moment coordinates: means and central moments, exact far from the origin.

Raw moments E[x^2] of a state near 5e6 with a millimetre spread carry the covariance in their last digits:
E[x^2] - E[x]^2 cancels all of them. The central form propagates instead the means mu_i = E[x_i] of the
lifted variables (cos/sin of an angle included) and the central moments C[alpha] = E[delta^alpha],
delta = x - mu, of order >= 2; first-order central moments are structural zeros.

TreeRing runs over the shifted system. With x = mu + delta, each update expands as

    f_i(mu + delta, w, u) = sum over (beta, gamma) of a_{beta,gamma}(mu, u) delta^beta w^gamma,

so the new mean is mu_i' = sum a_{beta,gamma} E[w^gamma] C[beta] (C[0] = 1, C[e_j] = 0) and the new
deviation is

    delta_i' = sum a_{beta,gamma}(mu, u) (delta^beta w^gamma - E[w^gamma] C[beta]).

The term with beta = gamma = 0 (f_i at the means, which holds the large offsets) cancels symbolically, so
no coefficient of delta_i' carries a large number unless the dynamics multiply by one (x' = x*w does). The
new means therefore never enter as run-time values: they are eliminated exactly, which keeps every step
free of the subtraction mu_i' - f_i(mu) that a new-mean atom would need (catastrophic at 5e6).

Ring layout of the shifted system (one monomial per term):

    [delta (n) | disturbances | inputs | constants, then E[w^gamma] (folded) | parameter atoms |
     run-time disturbance moments | mu (n) | C[beta] (K)]

The means mu and the central moments C[beta] are entries of the state vector, so a monomial's mu part
and C part become moment factors of the term (a mean is the order-1 entry of the basis): the step stays a
polynomial map of the state vector, printed by every backend exactly like the raw form's products of
moments. Independence still factors: the central moment of independent groups is the product of their
central moments, and a group of order 1 makes it zero.

Run-time parameters (issue 12) ride along as in the raw form: parameter atoms of the lift are atoms of the
term (like inputs), and a parametric law's E[w^gamma] that a subtracted mean carries is a ring generator
standing for that run-time moment, so that `complete` multiplies the term by it at run time instead of
folding a number (`Shape.runtime_slots`).

The basis is closed downwards (every sub-multi-index of an entry, split into its independent components,
is an entry too), so that `to_raw` and `from_raw` are polynomial maps over the same exponents.
"""
from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from itertools import product
from math import comb
from typing import Callable, Dict, List, Optional, Tuple

import mpmath
import sympy
from sympy.codegen.cfunctions import expm1
from sympy.polys.domains import QQ
from sympy.polys.rings import ring as make_ring

from .dependence import Dependence
from ..laws.distributions import WORKING_DIGITS, Law, _mp, mixed_moment, symbolic_mixed_moment
from ..errors import SpecError
from ..frontend.expr import is_parametric
from ..laws.gaussian import closed_form, cov_symbol, mean_symbol, split_key
from .lift import LiftedSystem
from ..laws.moment_values import DisturbanceMoments
from .treering import Shape, raw_shape


def mean_name(variable: str) -> str:
    return f"mean({variable})"


def central_name(exponents: Tuple[int, ...], names: Tuple[str, ...]) -> str:
    """'mean(x)' for order 1, 'C[x^2*y]' above: brackets and parentheses cannot occur in a state name."""
    parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(names, exponents) if e]
    if sum(exponents) == 1:
        return mean_name(parts[0])
    return "C[" + "*".join(parts) + "]"


def sub_indices(alpha: Tuple[int, ...]):
    """Every beta <= alpha (componentwise), alpha itself and 0 included."""
    return product(*(range(e + 1) for e in alpha))


class CentralAlgebra:
    """Splitting of exponents into independent components, and the downward closure of the basis."""

    def __init__(self, dependence: Dependence, form: str):
        self.dependence = dependence
        self.form = form
        self._components: Dict[tuple, tuple] = {}

    def components(self, exponents: Tuple[int, ...]) -> Tuple[Tuple[int, ...], ...]:
        found = self._components.get(exponents)
        if found is None:
            if not any(exponents):
                found = ()
            elif self.form == "unreduced":
                found = (exponents,)
            else:
                found = self.dependence.components(exponents)
            self._components[exponents] = found
        return found

    def central_factors(self, exponents: Tuple[int, ...]) -> Optional[Tuple[Tuple[int, ...], ...]]:
        """C[exponents] as a product of basis entries; None when it is structurally zero."""
        factors = self.components(exponents)
        if any(sum(f) == 1 for f in factors):
            return None
        return factors

    def closure(self, alpha: Tuple[int, ...]) -> Tuple[Tuple[int, ...], ...]:
        """The entries that `to_raw`/`from_raw` of alpha read: components of every nonzero beta <= alpha."""
        found = set()
        for beta in sub_indices(alpha):
            if any(beta) and beta != alpha:
                found.update(self.components(beta))
        found.update(f for f in self.components(alpha) if f != alpha)
        return tuple(sorted(found, key=lambda e: (sum(e), tuple(-x for x in e))))


def central_shape(system: LiftedSystem, dependence: Dependence, moments: DisturbanceMoments, form: str) -> Shape:
    # DisturbanceMoments caches what it computes at the caller's precision: 50 digits, as in `complete`.
    with mpmath.workdps(50):
        return _central_shape(system, dependence, moments, form)


def _central_shape(system: LiftedSystem, dependence: Dependence, moments: DisturbanceMoments, form: str) -> Shape:
    n = len(system.variables)
    n_dist = len(system.disturbance_atoms)
    n_inputs = len(system.input_atoms)
    n_par = len(system.parameter_atoms)
    raw = raw_shape(system)
    n_const = len(raw.constants)
    dist_end, input_end = n + n_dist, n + n_dist + n_inputs
    algebra = CentralAlgebra(dependence, form)
    parametric = any(moments.parametric)

    def expectation(gamma: tuple):
        """E[w^gamma] as (folded number, run-time moment indices); a number 0: structurally zero."""
        return moments.split_value(gamma) if parametric else (moments.value(gamma), ())

    # 1. f_i(mu + delta, ...) as dicts over [delta | dist | inputs | constants | parameters | mu].
    shifted: List[Dict[tuple, object]] = []
    for update in system.updates:
        terms: Dict[tuple, object] = {}
        for monomial, coefficient in update.items():
            state, rest = monomial[:n], monomial[n:]
            for ks in product(*(range(e + 1) for e in state)):
                scale = 1
                for e, k in zip(state, ks):
                    scale *= comb(e, k)
                key = tuple(ks) + rest + tuple(e - k for e, k in zip(state, ks))
                terms[key] = terms.get(key, QQ(0)) + coefficient * scale
        shifted.append({k: v for k, v in terms.items() if v})

    # 2. The disturbance moments E[w^gamma] (folded part, and run-time factors of parametric laws) and the
    # central moments C[beta] that the subtracted means need.
    gammas: Dict[tuple, int] = {}
    betas: Dict[tuple, int] = {}
    runtime: Dict[int, int] = {}
    for terms in shifted:
        for key in terms:
            beta, gamma = key[:n], key[n:dist_end]
            if sum(beta) == 1:
                continue
            if any(gamma) and gamma not in gammas:
                value, factors = expectation(gamma)
                if value:
                    gammas[gamma] = len(gammas)
                    runtime.update((r, 0) for r in factors)
            if sum(beta) >= 2 and beta not in betas:
                betas[beta] = len(betas)
    gamma_list = sorted(gammas, key=lambda g: g)
    gammas = {g: i for i, g in enumerate(gamma_list)}
    beta_list = sorted(betas, key=lambda b: (sum(b), tuple(-e for e in b)))
    betas = {b: i for i, b in enumerate(beta_list)}
    runtime_list = sorted(runtime)
    runtime = {r: i for i, r in enumerate(runtime_list)}
    n_ew, n_beta, n_rt = len(gamma_list), len(beta_list), len(runtime_list)
    constant_end = input_end + n_const + n_ew
    parameter_end = constant_end + n_par
    mean_start = parameter_end + n_rt
    beta_start = mean_start + n
    n_gens = beta_start + n_beta
    ring = make_ring([f"g{i}" for i in range(n_gens)], QQ)[0]

    def widen(key: tuple) -> tuple:
        """[delta|dist|inputs|const|params|mu] to the full layout (no E[w] constants, run-time moments, C[beta])."""
        return (key[:input_end + n_const] + (0,) * n_ew + key[input_end + n_const:input_end + n_const + n_par]
                + (0,) * n_rt + key[input_end + n_const + n_par:] + (0,) * n_beta)

    mean_updates, updates = [], []
    for terms in shifted:
        mean_updates.append(ring({widen(k): v for k, v in terms.items()}))
        g: Dict[tuple, object] = {}
        for key, coefficient in terms.items():
            wide = widen(key)
            g[wide] = g.get(wide, QQ(0)) + coefficient
            beta, gamma = key[:n], key[n:dist_end]
            if sum(beta) == 1 or (any(gamma) and gamma not in gammas):
                continue
            sub = list(wide)
            sub[:dist_end] = [0] * dist_end
            if any(gamma):
                sub[input_end + n_const + gammas[gamma]] += 1
                for r in expectation(gamma)[1]:
                    sub[parameter_end + runtime[r]] += 1
            if any(beta):
                sub[beta_start + betas[beta]] += 1
            sub = tuple(sub)
            g[sub] = g.get(sub, QQ(0)) - coefficient
        updates.append(ring({k: v for k, v in g.items() if v}))

    constants = raw.constants + tuple(expectation(g)[0] for g in gamma_list)

    def factors(monomial: tuple):
        state = algebra.central_factors(monomial[:n])
        if state is None:
            return None
        found = list(state)
        for j in range(n):
            p = monomial[mean_start + j]
            if p:
                unit = tuple(1 if i == j else 0 for i in range(n))
                found += [unit] * p
        for k in range(n_beta):
            p = monomial[beta_start + k]
            if p:
                parts = algebra.central_factors(beta_list[k])
                if parts is None:
                    return None
                found += list(parts) * p
        return tuple(sorted(found))

    return Shape(ring, tuple(updates), constants, constant_end, factors, tuple(mean_updates),
                 algebra.closure, "central", parameter_end, parameter_end, tuple(runtime_list))


# --- conversions between the central and the raw coordinates of the same exponents ------------------

def _binomial(alpha, beta) -> int:
    result = 1
    for a, b in zip(alpha, beta):
        result *= comb(a, b)
    return result


def to_raw_polynomials(basis: Tuple[Tuple[int, ...], ...], algebra: CentralAlgebra):
    """Per entry: E[x^alpha] = sum_beta binom(alpha, beta) mu^(alpha - beta) C[beta], as (coefficient,
    factor indices) pairs over the central state."""
    return _conversion(basis, algebra, sign=1, central=True)


def from_raw_polynomials(basis: Tuple[Tuple[int, ...], ...], algebra: CentralAlgebra):
    """Per entry: C[alpha] = sum_beta binom(alpha, beta) (-mu)^(alpha - beta) E[x^beta], over the raw
    state of the same exponents (E[x^beta] of independent components is their product)."""
    return _conversion(basis, algebra, sign=-1, central=False)


def _conversion(basis, algebra: CentralAlgebra, sign: int, central: bool):
    index = {e: i for i, e in enumerate(basis)}
    n = len(basis[0]) if basis else 0
    out = []
    for alpha in basis:
        if sum(alpha) == 1:
            out.append(((1, (index[alpha],)),))
            continue
        terms: Dict[tuple, int] = {}
        for beta in sub_indices(alpha):
            if beta == alpha:
                parts = (alpha,)
            elif central:
                parts = algebra.central_factors(beta)
                if parts is None:
                    continue
            else:
                parts = algebra.components(beta)
            rest = [a - b for a, b in zip(alpha, beta)]
            factors = [index[p] for p in parts]
            for j in range(n):
                if rest[j]:     # the means of variables the entry does not contain need not be entries
                    factors += [index[tuple(1 if i == j else 0 for i in range(n))]] * rest[j]
            coefficient = _binomial(alpha, beta) * (sign ** sum(rest))
            key = tuple(sorted(factors))
            terms[key] = terms.get(key, 0) + coefficient
        out.append(tuple((c, key) for key, c in sorted(terms.items()) if c))
    return tuple(out)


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
        raise SpecError(law.location, f"the {law.family} initial law of angle '{state}' depends on parameters "
                        "in its spread, which central coordinates do not take yet",
                        "in central coordinates an angle's law may have a parametric spread only when it is a "
                        "normal (whose central moments of cos/sin have a closed form stable at small spreads); "
                        "for other laws only the location may be a parameter: give the spread as a number, or "
                        "compile with --raw (central: false)")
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
