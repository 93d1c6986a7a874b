"""Mixed moments of a multivariate normal: E[prod x_i^a_i prod cos^m_j(theta_j) sin^n_j(theta_j)].

Expand the trigonometric part into exponentials, sum_t c_t e^{i t.theta} (t an integer vector over the
angles, c_t exact Gaussian rationals). For z = (x, theta) ~ N(mu, S) the characteristic function gives

    E[p(x) e^{i t.theta}] = e^{i t.mu_theta - t'S_thth t/2} E[p(x + i S_xth t)],    x ~ N(mu_x, S_xx),

and the polynomial moment on the right is Isserlis' recursion with the shifted (complex) mean,
E[x_j f(x)] = m_j E[f(x)] + sum_k S_jk E[d f / d x_k]. The terms of t and -t are complex conjugates, so only
t with a positive first non-zero entry are visited, and doubled.

The same recursion runs over two number types: mpmath numbers at WORKING_DIGITS digits for the spec's own
laws (folded at compile time), and SymPy polynomials in the entries of mu and S for the closed forms the
generated code evaluates at run time (`closed_form`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from itertools import product
from typing import Dict, List, Sequence, Tuple

import mpmath
import sympy
from sympy.polys.domains import QQ_I
from sympy.polys.rings import ring as make_ring

from .distributions import WORKING_DIGITS
from ..budget import check, watched
from ..errors import Location
from ..frontend.expr import is_parametric

Complex = Tuple[Fraction, Fraction]   # exact re, im


@dataclass(frozen=True)
class GaussianComponent:
    weight: object                            # exact SymPy number (1 for a single normal)
    mean: Tuple[object, ...]
    cov: Tuple[Tuple[object, ...], ...]


@dataclass(frozen=True)
class JointLaw:
    """A joint initial law of a group of states: a normal (one component) or a mixture of normals."""

    name: str                                 # the group's key under `initial`
    family: str                               # "mvnormal" or "mixture"
    states: Tuple[str, ...]
    components: Tuple[GaussianComponent, ...]
    location: Location
    # run-time conditions when entries depend on parameters (as Law.checks): the covariance's principal minors
    checks: Tuple[Tuple[str, object, str, str], ...] = field(default=(), compare=False)

    def describe(self) -> str:
        def vector(values):
            return "[" + ", ".join(str(v) for v in values) + "]"

        def matrix(rows):
            return "[" + ", ".join(vector(r) for r in watched(rows, f"describing the joint law '{self.name}'")) + "]"

        parts = [f"{c.weight} * N({vector(c.mean)}, {matrix(c.cov)})" for c in self.components]
        if self.family == "mvnormal":
            parts = [parts[0].split(" * ", 1)[1]]
        text = f"{self.name}: ({', '.join(self.states)}) ~ " + " + ".join(parts)
        return text.replace("**", "^") if self.is_parametric else text

    @property
    def is_parametric(self) -> bool:
        """Whether an entry of a mean or covariance depends on a run-time parameter."""
        return any(is_parametric(v) for c in self.components for v in (c.weight, *c.mean, *(x for row in c.cov
                                                                                              for x in row)))

    @property
    def key(self):
        return (self.family, self.states, self.components)

    def mean_covariance(self) -> Tuple[List[float], List[List[float]]]:
        """The overall mean and covariance (of a mixture too), in floats."""
        k = len(self.states)
        weights = [float(c.weight) for c in self.components]
        means = [[float(v) for v in c.mean] for c in self.components]
        mean = [sum(w * m[i] for w, m in zip(weights, means)) for i in range(k)]
        cov = [[sum(w * (float(c.cov[i][j]) + (m[i] - mean[i]) * (m[j] - mean[j]))
                    for w, m, c in zip(weights, means, self.components)) for j in range(k)] for i in range(k)]
        return mean, cov


# --- the trigonometric expansion over several angles ------------------------------------------------

def _multiply(a: Complex, b: Complex) -> Complex:
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


@lru_cache(maxsize=None)
def trig_expansion(powers: Tuple[Tuple[int, int], ...]) -> Tuple[Tuple[Tuple[int, ...], Complex], ...]:
    """prod_j cos^m_j(theta_j) sin^n_j(theta_j) as sum_t c_t e^{i t.theta}: ((t, c_t), ...), sorted."""
    half = Fraction(1, 2)
    cos_factor = ((1, (half, Fraction(0))), (-1, (half, Fraction(0))))
    sin_factor = ((1, (Fraction(0), -half)), (-1, (Fraction(0), half)))
    terms: Dict[Tuple[int, ...], Complex] = {(0,) * len(powers): (Fraction(1), Fraction(0))}
    for j, (m, n) in enumerate(powers):
        for factor in [cos_factor] * m + [sin_factor] * n:
            out: Dict[Tuple[int, ...], Complex] = {}
            for t, c in terms.items():
                for shift, f in factor:
                    key = t[:j] + (t[j] + shift,) + t[j + 1:]
                    re, im = out.get(key, (Fraction(0), Fraction(0)))
                    cf = _multiply(c, f)
                    out[key] = (re + cf[0], im + cf[1])
            terms = {t: c for t, c in out.items() if c != (0, 0)}
    return tuple(sorted(terms.items()))


def _half_expansion(powers):
    """The terms with t = 0 or a positive first non-zero entry; the others are their conjugates."""
    for t, c in trig_expansion(powers):
        first = next((v for v in t if v), 0)
        if first > 0:
            yield t, c, 2
        elif first == 0:
            yield t, c, 1


def _isserlis(exponents: Tuple[int, ...], mean: Sequence, cov, zero, one):
    """E[prod x_i^e_i] for x ~ N(mean, cov); works over any ring of numbers (complex means allowed)."""
    memo: Dict[Tuple[int, ...], object] = {}

    def moment(e: Tuple[int, ...]):
        found = memo.get(e)
        if found is not None:
            return found
        j = next((i for i, v in enumerate(e) if v), None)
        if j is None:
            return one
        rest = e[:j] + (e[j] - 1,) + e[j + 1:]
        total = mean[j] * moment(rest)
        for k, v in enumerate(rest):
            if v:
                lower = rest[:k] + (v - 1,) + rest[k + 1:]
                total = total + cov[j][k] * v * moment(lower)
        memo[e] = total
        return total

    return moment(tuple(exponents))


# --- numbers: the spec's own laws at WORKING_DIGITS digits -----------------------------------------

def _mp(value) -> mpmath.mpf:
    if isinstance(value, sympy.Basic) and not value.is_Number:
        value = value.evalf(WORKING_DIGITS + 10)
    return mpmath.mpf(sympy.Float(value, WORKING_DIGITS + 10)._mpf_)


@lru_cache(maxsize=16)
def _mp_law(mean, cov):
    """A component's mean and covariance as mpf, converted once per law (a 60-state law has 3600 entries,
    and every one of its moments reads them)."""
    with mpmath.workdps(WORKING_DIGITS):
        return [_mp(v) for v in mean], [[_mp(v) for v in row] for row in watched(cov, "reading a normal law")]


def split_key(kinds: Sequence[str], key: Sequence[int]):
    """A flattened initial-moment key ((k,) per polynomial state, (m, n) per angle) as (powers, trig)."""
    powers, trig, position = [], [], 0
    for kind in kinds:
        if kind == "angle":
            trig.append((key[position], key[position + 1]))
            position += 2
        else:
            powers.append(key[position])
            position += 1
    return tuple(powers), tuple(trig)


def component_moment(kinds: Sequence[str], key: Sequence[int], mean, cov) -> mpmath.mpf:
    """The moment `key` (see split_key) of N(mean, cov) over states of `kinds`, mean and cov exact numbers."""
    poly = [i for i, kind in enumerate(kinds) if kind != "angle"]
    angle = [i for i, kind in enumerate(kinds) if kind == "angle"]
    powers, trig = split_key(kinds, key)
    with mpmath.workdps(WORKING_DIGITS):
        mu, s = _mp_law(tuple(mean), tuple(map(tuple, cov)))
        s_xx = [[s[a][b] for b in poly] for a in poly]
        total, magnitude = mpmath.mpc(0), mpmath.mpf(0)
        for t, (re, im), multiplicity in _half_expansion(trig):
            check("computing a moment of a normal law")
            shift = [sum(s[a][angle[j]] * t[j] for j in range(len(t))) for a in poly]
            shifted = [mpmath.mpc(mu[a], sh) for a, sh in zip(poly, shift)]
            phase = sum((mu[angle[j]] * t[j] for j in range(len(t))), mpmath.mpf(0))
            quadratic = sum((s[angle[j]][angle[l]] * t[j] * t[l] for j in range(len(t)) for l in range(len(t))),
                            mpmath.mpf(0))
            value = _isserlis(powers, shifted, s_xx, mpmath.mpc(0), mpmath.mpc(1))
            c = mpmath.mpc(mpmath.mpf(re.numerator) / re.denominator, mpmath.mpf(im.numerator) / im.denominator)
            term = multiplicity * c * value * mpmath.expjpi(phase / mpmath.pi) * mpmath.exp(-quadratic / 2)
            total += term
            magnitude += abs(term)
        value = mpmath.re(total)
        if abs(value) <= magnitude * mpmath.mpf(10) ** (-WORKING_DIGITS + 10):
            return mpmath.mpf(0)
        return +value


def joint_moment(law: JointLaw, kinds: Sequence[str], key: Sequence[int]) -> mpmath.mpf:
    """E[key] under the joint law (a mixture: the weighted sum over its components)."""
    with mpmath.workdps(WORKING_DIGITS):
        total = mpmath.mpf(0)
        for component in law.components:
            total += _mp(component.weight) * component_moment(kinds, key, component.mean, component.cov)
        return +total


# --- closed forms: SymPy expressions in the entries of mu and S ---------------------------------------

def mean_symbol(i: int) -> sympy.Symbol:
    return sympy.Symbol(f"mean{i}", real=True)


def cov_symbol(i: int, j: int) -> sympy.Symbol:
    """S_ij (= S_ji): one symbol per entry of the upper triangle."""
    i, j = min(i, j), max(i, j)
    return sympy.Symbol(f"cov{i}_{j}", real=True)


@lru_cache(maxsize=None)
def _ring(k: int):
    names = [mean_symbol(i) for i in range(k)] + [cov_symbol(i, j) for i in range(k) for j in range(i, k)]
    R, *gens = make_ring(names, QQ_I)
    mean = gens[:k]
    position = {}
    index = k
    for i in range(k):
        for j in range(i, k):
            position[(i, j)] = position[(j, i)] = gens[index]
            index += 1
    cov = [[position[(i, j)] for j in range(k)] for i in range(k)]
    return R, mean, cov


def closed_form(kinds: Sequence[str], key: Sequence[int]) -> sympy.Expr:
    """E[key] for N(mean, cov) over states of `kinds`, as a real SymPy expression in mean{i}, cov{i}_{j}."""
    k = len(kinds)
    R, mu, s = _ring(k)
    poly = [i for i, kind in enumerate(kinds) if kind != "angle"]
    angle = [i for i, kind in enumerate(kinds) if kind == "angle"]
    powers, trig = split_key(kinds, key)
    s_xx = [[s[a][b] for b in poly] for a in poly]
    total = sympy.Integer(0)
    for t, (re, im), multiplicity in _half_expansion(trig):
        shift = [sum((s[a][angle[j]] * t[j] for j in range(len(t))), R.zero) for a in poly]
        shifted = [mu[a] + QQ_I(0, 1) * sh for a, sh in zip(poly, shift)]
        value = _isserlis(powers, shifted, s_xx, R.zero, R.one)
        value = value * QQ_I(sympy.Rational(multiplicity * re.numerator, re.denominator),
                             sympy.Rational(multiplicity * im.numerator, im.denominator))
        real, imag = R.zero, R.zero
        for monomial, coefficient in value.terms():
            real += R({monomial: QQ_I(coefficient.x, 0)}) if coefficient.x else R.zero
            imag += R({monomial: QQ_I(coefficient.y, 0)}) if coefficient.y else R.zero
        phase = sum((mean_symbol(angle[j]) * t[j] for j in range(len(t))), sympy.Integer(0))
        quadratic = sum((cov_symbol(angle[j], angle[l]) * t[j] * t[l] for j in range(len(t))
                         for l in range(len(t))), sympy.Integer(0))
        envelope = sympy.exp(-quadratic / 2)
        term = _expr(real) * sympy.cos(phase) - _expr(imag) * sympy.sin(phase)
        total += envelope * term
    return total


def _expr(element) -> sympy.Expr:
    """A polynomial with real Gaussian-rational coefficients as a SymPy expression."""
    symbols = element.ring.symbols
    total = sympy.Integer(0)
    for monomial, coefficient in element.terms():
        term = sympy.Rational(coefficient.x.numerator, coefficient.x.denominator)
        for symbol, power in zip(symbols, monomial):
            if power:
                term *= symbol ** power
        total += term
    return total


def is_positive_semidefinite(cov) -> Tuple[bool, bool, mpmath.mpf]:
    """(symmetric, positive semi-definite, smallest eigenvalue) of an exact matrix, at WORKING_DIGITS
    digits. An eigenvalue above -10^-(WORKING_DIGITS - 10) times the largest entry counts as zero."""
    with mpmath.workdps(WORKING_DIGITS + 10):
        matrix = mpmath.matrix([[_mp(v) for v in row] for row in cov])
        k = matrix.rows
        scale = max([abs(matrix[i, j]) for i in range(k) for j in range(k)] + [mpmath.mpf(1)])
        tolerance = scale * mpmath.mpf(10) ** (-(WORKING_DIGITS - 10))
        symmetric = all(abs(matrix[i, j] - matrix[j, i]) <= tolerance for i in range(k) for j in range(k))
        if not symmetric:
            return False, False, mpmath.mpf(0)
        eigenvalues = mpmath.eigsy(matrix, eigvals_only=True)
        smallest = min(eigenvalues[i] for i in range(k))
        return True, smallest >= -tolerance, +smallest


def keys_of(kinds: Sequence[str], degree_bound: int):
    """Every flattened key up to a total degree (for tests)."""
    sizes = [2 if kind == "angle" else 1 for kind in kinds]
    for key in product(range(degree_bound + 1), repeat=sum(sizes)):
        if sum(key) <= degree_bound:
            yield key
