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
     run-time disturbance moments | mu (n) | expansion coefficients | C[beta] (K)]

(the expansion coefficients of smooth functions about the running mean, algebra/smooth.py, are derived
moments: a term's factors list them; the lift's mean generators have become mu.)

The means mu and the central moments C[beta] are entries of the state vector, so a monomial's mu part
and C part become moment factors of the term (a mean is the order-1 entry of the basis): the step stays a
polynomial map of the state vector, printed by every backend exactly like the raw form's products of
moments. Independence still factors: the central moment of independent groups is the product of their
central moments, and a group of order 1 makes it zero.

A disturbance with a mean enters the same way, w = E[w] + (w - E[w]): its pow atom stands for the deviation,
whose moments are the law's central moments from its spread (laws.central_moments, DisturbanceMoments in
centred mode), so that no E[w^2] - E[w]^2 is ever formed (a normal of mean 1 and std 1e-18 keeps its
variance); its mean multiplies the coefficients, a number or (a parametric law) a run-time moment E[w].

Run-time parameters (issue 12) ride along as in the raw form: parameter atoms of the lift are atoms of the
term (like inputs), and a parametric law's E[w^gamma] that a subtracted mean carries is a ring generator
standing for that run-time moment, so that `complete` multiplies the term by it at run time instead of
folding a number (`Shape.runtime_slots`).

The basis is closed downwards (every sub-multi-index of an entry, split into its independent components,
is an entry too), so that `to_raw` and `from_raw` are polynomial maps over the same exponents.
"""
from __future__ import annotations

from itertools import compress, product
from math import comb
from typing import Dict, List, Optional, Tuple

import mpmath
from sympy.polys.domains import QQ
from sympy.polys.rings import ring as make_ring

from .. import budget
from .dependence import Dependence
from .lift import LiftedSystem
from .smooth import smooth_key
from ..laws.central_moments import _binomial, sub_indices
# the initial laws' central moments are law moments (laws.central_moments); named here too for the IR
from ..laws.central_moments import (central_closed_form, central_law_moment,  # noqa: F401
                                    joint_central_moment, symbolic_central_law_moment)
from ..laws.central_moments import disturbance_mean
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


PLANNING = "shifting the updates to central coordinates"


def central_shape(system: LiftedSystem, dependence: Dependence, moments: DisturbanceMoments, form: str) -> Shape:
    # DisturbanceMoments caches what it computes at the caller's precision: 50 digits, as in `complete`.
    with mpmath.workdps(50):
        return _central_shape(system, dependence, moments, form)


def _central_shape(system: LiftedSystem, dependence: Dependence, moments: DisturbanceMoments, form: str) -> Shape:
    n = len(system.variables)
    n_dist = len(system.disturbance_atoms)
    n_inputs = len(system.input_atoms)
    n_par = len(system.parameter_atoms)
    # expansions about the running mean (algebra/smooth.py): n_c coefficient generators, then the mean generator
    # of each lifted variable, ending the lift's ring; a mean generator is the mean entry mu itself
    n_c, n_tail = len(system.smooth), system.smooth_generators
    raw = raw_shape(system)
    n_const = len(raw.constants)
    dist_end, input_end = n + n_dist, n + n_dist + n_inputs
    algebra = CentralAlgebra(dependence, form)
    parametric = any(moments.parametric)

    def expectation(gamma: tuple):
        """E[w^gamma] as (folded number, run-time moment indices); a number 0: structurally zero."""
        return moments.split_value(gamma) if parametric else (moments.value(gamma), ())

    # 1. f_i(mu + delta, E[w] + (w - E[w]), ...) as dicts over [delta | dist | inputs | constants | parameters
    # | mu | run-time means]: a disturbance with a mean enters centred (`moments` gives the central moments
    # of its pow atom), its mean a number in the coefficient or a run-time factor.
    mean_of = _disturbance_means(system, moments)
    runtime_means = sorted({r for kind, r in mean_of.values() if kind == "runtime"})
    mean_slot = {r: k for k, r in enumerate(runtime_means)}
    shifted: List[Dict[tuple, object]] = []
    for update in system.updates:
        terms: Dict[tuple, object] = {}
        for monomial, coefficient in _centred_disturbances(update.items(), n, mean_of, mean_slot):
            budget.check(PLANNING)      # cos(64*theta) shifts into ~50,000 terms: seconds, within --max-seconds
            split = len(monomial) - len(mean_slot)
            tail = split - n_tail
            state, rest, means = monomial[:n], monomial[n:tail], monomial[split:]
            coefficients, at_mean = monomial[tail:tail + n_c], monomial[tail + n_c:split] or (0,) * n
            for ks in product(*(range(e + 1) for e in state)):
                scale = 1
                for e, k in zip(state, ks):
                    scale *= comb(e, k)
                key = (tuple(ks) + rest + tuple(e - k + m for e, k, m in zip(state, ks, at_mean)) + coefficients
                       + means)
                terms[key] = terms.get(key, QQ(0)) + coefficient * scale
        shifted.append({k: v for k, v in terms.items() if v})

    # 2. The disturbance moments E[w^gamma] (folded part, and run-time factors of parametric laws) and the
    # central moments C[beta] that the subtracted means need.
    gammas: Dict[tuple, int] = {}
    betas: Dict[tuple, int] = {}
    runtime: Dict[int, int] = {r: 0 for r in runtime_means}
    if parametric:   # a moment without a run-time closed form refuses the spec before any is computed
        needed = {key[n:dist_end] for terms in shifted for key in terms if sum(key[:n]) != 1}
        for gamma in sorted(needed, reverse=True):   # the highest powers first: where a family stops
            budget.check(PLANNING)
            moments.check_runtime(gamma)
    for terms in shifted:
        budget.check(PLANNING)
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
    mean_end = input_end + n_const + n_par + n
    constant_end = input_end + n_const + n_ew
    parameter_end = constant_end + n_par
    mean_start = parameter_end + n_rt

    coefficient_start = mean_start + n
    beta_start = coefficient_start + n_c
    n_gens = beta_start + n_beta
    ring = make_ring([f"g{i}" for i in range(n_gens)], QQ)[0]

    def widen(key: tuple) -> tuple:
        """[delta|dist|inputs|const|params|mu|coefficients|run-time means] to the full layout (no E[w]
        constants, C[beta])."""
        slots = [0] * n_rt
        for r, k in mean_slot.items():
            slots[runtime[r]] = key[mean_end + n_c + k]
        return (key[:input_end + n_const] + (0,) * n_ew + key[input_end + n_const:input_end + n_const + n_par]
                + tuple(slots) + key[input_end + n_const + n_par:mean_end + n_c] + (0,) * n_beta)

    mean_updates, updates = [], []
    for terms in shifted:
        mean_terms: Dict[tuple, object] = {}
        g: Dict[tuple, object] = {}
        for key, coefficient in terms.items():
            budget.check(PLANNING)  # each key of cos(64*theta)'s ~50,000 is widened: seconds, so checked per key
            wide = widen(key)
            mean_terms[wide] = coefficient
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
        budget.check(PLANNING)
        mean_updates.append(ring(mean_terms))
        budget.check(PLANNING)
        updates.append(ring({k: v for k, v in g.items() if v}))

    constants = raw.constants + tuple(expectation(g)[0] for g in gamma_list)

    units = [tuple(1 if i == j else 0 for i in range(n)) for j in range(n)]
    beta_parts = [algebra.central_factors(beta) for beta in beta_list]
    smooth_keys = [smooth_key(k) for k in range(n_c)]

    def factors(monomial: tuple):
        state = algebra.central_factors(monomial[:n])
        if state is None:
            return None
        found = list(state)
        # (only the nonzero exponents visited: a closed step has ~1e5 distinct monomials, hundreds of fields each)
        means = monomial[mean_start:coefficient_start]
        for j in compress(range(n), means):
            found += [units[j]] * means[j]
        coefficients = monomial[coefficient_start:beta_start]
        for k in compress(range(n_c), coefficients):   # an expansion's coefficient: a derived moment of the means
            found += [smooth_keys[k]] * coefficients[k]
        betas_read = monomial[beta_start:]
        for j in compress(range(len(beta_parts)), betas_read):
            parts = beta_parts[j]
            if parts is None:
                return None
            found += list(parts) * betas_read[j]
        return tuple(sorted(found))

    return Shape(ring, tuple(updates), constants, constant_end, factors, tuple(mean_updates),
                 algebra.closure, "central", parameter_end, parameter_end, tuple(runtime_list),
                 factors_from=mean_start)


def _disturbance_means(system: LiftedSystem, moments: DisturbanceMoments) -> Dict[int, tuple]:
    """Per pow atom (its position among the disturbance atoms) of a disturbance with a mean: ("number", the
    mean as a rational: exact, or the 50-digit binary fraction of an irrational one) or ("runtime", its index
    in `moments.runtime`)."""
    found = {}
    for i, atom in enumerate(system.disturbance_atoms):
        if atom.kind != "pow" or not moments.shifted(atom.disturbance):
            continue
        mean = moments.mean(atom.disturbance)
        exact = disturbance_mean(dict(moments.laws)[atom.disturbance])
        if isinstance(mean, int):
            found[i] = ("runtime", mean)
        elif exact.is_Rational:
            found[i] = ("number", QQ(int(exact.p), int(exact.q)))
        else:
            mantissa, exponent = mean.man_exp
            found[i] = ("number", QQ(int(mantissa)) * QQ(2) ** exponent)
    return found


def _centred_disturbances(items, n: int, mean_of: Dict[int, tuple], mean_slot: Dict[int, int]):
    """The monomials of an update with each shifted w^e written sum_k C(e, k) E[w]^(e - k) (w - E w)^k: a
    numeric mean joins the coefficient, a run-time one the trailing run-time mean exponents."""
    extra = (0,) * len(mean_slot)
    for monomial, coefficient in items:
        expansions = [(tuple(monomial) + extra, coefficient)]
        for i, (kind, mean) in mean_of.items():
            e = monomial[n + i]
            if not e:
                continue
            grown = []
            for key, c in expansions:
                for k in range(e + 1):
                    new = list(key)
                    new[n + i] = k
                    factor = c * comb(e, k)
                    if kind == "number":
                        factor *= mean ** (e - k)
                    else:
                        new[len(monomial) + mean_slot[mean]] += e - k
                    if factor:
                        grown.append((tuple(new), factor))
            expansions = grown
        yield from expansions


# --- conversions between the central and the raw coordinates of the same exponents ------------------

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
