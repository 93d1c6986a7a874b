"""The closed central moment ODE of an SDE under an approximate closure (continuous time, `discretise: exact`).

Takes a lifted SDE dX_i = f_i(X, u) dt + sum_k g_ik(X, u) dW_k (polynomial in the lifted variables, an angle
through its cos and sin, whose own SDE Ito's formula gives: `lifted_coefficients`; a coefficient that reads
run-time parameters is a parameter atom, whose powers join the input powers of a term as in every other step)
and an approximate `ClosureRule` (algebra/approximate.py); gives a `Completion` in central coordinates whose
`updates` are the RIGHT-HAND SIDE dm/dt = F(m, u) of the closed moment ODE (not a step): the IR marks it with
an `Integrator` (treeringc/ir/types.py), and every printer integrates it over dt by classical RK4.

With d = X - mu (mu = E[X]) and C[b] = E[d^b], Ito's formula and d mu_i/dt = E[f_i(X)] give

  d mu_i / dt  = E[f_i(mu + d)],
  d C[a] / dt  = sum_i a_i (E[d^(a - e_i) f_i(mu + d)] - C[a - e_i] E[f_i(mu + d)])
                 + 1/2 sum_(i, j) a_i (a_j - [i = j]) E[(g g^T)_ij(mu + d) d^(a - e_i - e_j)],

where E[d^c x^s] = sum_(b <= s) binom(s, b) mu^(s - b) C[c + b] expands each monomial about the means. Each
term is a coefficient * inputs * product of means and central moments (C[e_i] = 0, C[0] = 1). A central moment
above the closure's order is replaced as the discrete closure replaces it (the rule's products of kept moments,
or derived moments computed by the IR's closure program before each evaluation of F); the moments up to the
order join the basis, with the sub-moments the central conversions read, until nothing new appears. The basis
is unreduced (every state dependent on every other): the closed ODE couples them all. A requested moment above
the order (a constraint of `order: 4` asks for the central moments of g up to 4: algebra/constraints.py) is kept
as the discrete closure keeps it, with its own closed row.
"""
from __future__ import annotations

from math import comb
from typing import Dict, List, Optional, Tuple

import mpmath

from .. import budget as time_budget
from .approximate import ClosureRule
from .central import CentralAlgebra
from .closure import coefficient_growth_witness
from .expansion import CANCELLATION
from .generator import _Generator
from .lift import LiftedSDE
from .lognormal import below
from .treering import Completion, Term, _evaluate, _graded, moment_name, requested_basis

Exponents = Tuple[int, ...]
PRECISION_DIGITS = 50
# RK4 substeps per step of dt when the spec gives none (`closure: {substeps: N}`), from the accuracy study of
# bench/bench_closure_sde.py (docs/spec-format.md, Approximate closures): the smallest N whose integration error
# on logistic_sde is below 1e-4 of the closure's own error against Monte Carlo (3.0e-8 against 1.2e-3), which
# leaves room for a model about 3x faster (RK4's error grows as (h * rate)^4) before it reaches 1 %.
DEFAULT_SUBSTEPS = 4


class _Polynomial:
    """One drift or diffusion-covariance polynomial as (coefficient, state exponents, input powers) terms, the
    constant atoms folded in at PRECISION_DIGITS."""

    def __init__(self, element, n_vars: int, n_inputs: int, constants):
        self.terms: List[Tuple[mpmath.mpf, Exponents, Exponents]] = []
        parameters = n_vars + n_inputs + len(constants)      # the parameter atoms end the ring (algebra/lift.py)
        for monomial, coefficient in element.items():
            value = mpmath.mpf(int(coefficient.numerator)) / int(coefficient.denominator)
            for c, e in zip(constants, monomial[n_vars + n_inputs:parameters]):
                if e:
                    value *= c ** e
            # a Term's input powers: the input atoms', then the parameter atoms' (run-time coefficients)
            self.terms.append((value, tuple(monomial[:n_vars]),
                               tuple(monomial[n_vars:n_vars + n_inputs]) + tuple(monomial[parameters:])))


def closed_moment_ode(sde: LiftedSDE, rule: ClosureRule, algebra: CentralAlgebra) -> Completion:
    """The closed central moment ODE (see the module docstring) as a Completion whose updates are dm/dt."""
    system = sde.lifted
    n = len(system.variables)
    n_inputs = len(system.input_atoms)
    drifts, diffusions = lifted_coefficients(sde)
    with mpmath.workdps(PRECISION_DIGITS):
        constants = [mpmath.mpf(_evaluate(atom.value)) for atom in system.constant_atoms]
        drift = [_Polynomial(f, n, n_inputs, constants) for f in drifts]
        covariance = {}
        for i in range(n):
            for j in range(n):
                q = sum((a * b for a, b in zip(diffusions[i], diffusions[j])), system.ring.zero)
                if q:
                    covariance[i, j] = _Polynomial(q, n, n_inputs, constants)
        return _Completer(n, n_inputs, drift, covariance, rule, algebra).run(system)


def lifted_coefficients(sde: LiftedSDE):
    """The SDE of the lifted variables (an angle theta's cos and sin besides the plain states), by Ito's formula:
    the drift of x_k is L x_k (for c = cos(theta): -s f_theta - c (g g^T)_theta,theta / 2) and its diffusion on
    W_w is sum_i (d x_k / d X_i) g_iw (for c: -s g_theta,w), polynomials over the lifted ring. A plain state's
    are its own drift and diffusion."""
    system = sde.lifted
    generator = _Generator(sde)
    n = len(system.variables)
    drifts, diffusions = [], []
    for k, variable in enumerate(system.variables):
        unit = tuple(int(j == k) for j in range(n))
        drifts.append(sum((part for _, part in generator.parts(unit)), system.ring.zero))
        x_k = system.ring.gens[k]
        rows = []
        for w in range(len(sde.wiener)):
            rows.append(sum((generator.derivative(i, x_k) * sde.diffusion[i][w] for i in range(len(sde.drift))),
                            system.ring.zero))
        diffusions.append(tuple(rows))
    return drifts, diffusions


class _Completer:
    def __init__(self, n, n_inputs, drift, covariance, rule: ClosureRule, algebra: CentralAlgebra):
        self.n, self.n_inputs = n, n_inputs
        self.drift, self.covariance = drift, covariance
        self.rule, self.algebra = rule, algebra
        self.units = [tuple(int(k == i) for k in range(n)) for i in range(n)]

    def expectation(self, polynomial: _Polynomial, c: Exponents, scale, out: Dict) -> None:
        """out += scale * E[d^c * polynomial(mu + d)], keyed by (input powers, sorted moment factors)."""
        for value, s, powers in polynomial.terms:
            for b in below(s):
                weight = value * scale
                for si, bi in zip(s, b):
                    weight *= comb(si, bi)
                means = tuple(u for u, si, bi in zip(self.units, s, b) for _ in range(si - bi))
                central = tuple(ci + bi for ci, bi in zip(c, b))
                factors = self.central(central)
                if factors is None:
                    continue
                self.add(out, powers, means + factors, weight)

    def central(self, b: Exponents) -> Optional[Tuple[Exponents, ...]]:
        """C[b] as moment factors: () for C[0] = 1, None when it is 0 (order 1, or a structural zero)."""
        if not any(b):
            return ()
        return self.algebra.central_factors(b)

    @staticmethod
    def add(out: Dict, powers, factors, weight) -> None:
        key = (powers, tuple(sorted(factors)))
        slot = out.setdefault(key, [mpmath.mpf(0), mpmath.mpf(0)])
        slot[0] += weight
        slot[1] += abs(weight)

    def rate(self, a: Exponents) -> Dict:
        """d/dt of basis entry a (a mean when |a| = 1) before closing."""
        out: Dict = {}
        zero = (0,) * self.n
        if sum(a) == 1:
            self.expectation(self.drift[a.index(1)], zero, mpmath.mpf(1), out)
            return out
        for i, ai in enumerate(a):
            if not ai:
                continue
            lower = tuple(x - (k == i) for k, x in enumerate(a))
            self.expectation(self.drift[i], lower, mpmath.mpf(ai), out)
            shifted = self.central(lower)
            if shifted is not None and shifted != ():
                mean_rate: Dict = {}
                self.expectation(self.drift[i], zero, mpmath.mpf(-ai), mean_rate)
                for (powers, factors), (v, _) in mean_rate.items():
                    self.add(out, powers, factors + shifted, v)
            for j, aj in enumerate(a):
                q = self.covariance.get((i, j))
                if q is None or aj - (i == j) <= 0:
                    continue
                second = tuple(x - (k == i) - (k == j) for k, x in enumerate(a))
                self.expectation(q, second, mpmath.mpf(ai * (aj - (i == j))) / 2, out)
        return out

    def run(self, system) -> Completion:
        basis, index, parents = requested_basis(system)
        for e in list(basis):
            for c in self.algebra.closure(e):
                if c not in index:
                    index[c] = len(basis)
                    basis.append(c)
                    parents.append(index[e])
        derived: Dict[Exponents, int] = {}
        updates = []
        position = 0
        while position < len(basis):
            time_budget.check(f"deriving the closed moment ODE of {moment_name(basis[position], system.names)}",
                              system.spec.closure.location)
            closed: Dict = {}
            for (powers, factors), (v, magnitude) in self.rate(basis[position]).items():
                if abs(v) <= magnitude * CANCELLATION:
                    continue
                replaced = self.rule(factors)
                for multiplier, kept in ([(1, factors)] if replaced is None else replaced):
                    self.add(closed, powers, kept, v * multiplier)
            terms = []
            for (powers, factors), (v, magnitude) in sorted(closed.items()):
                if abs(v) <= magnitude * CANCELLATION:
                    continue
                for f in factors:
                    for entry in self.rule.factor_entries(f):
                        self._join(entry, basis, index, parents, position)
                terms.append((v, powers, factors))
            updates.append(terms)
            position += 1
        n_basis = len(basis)
        final = []
        for terms in updates:
            row = []
            for v, powers, factors in terms:
                indices = tuple(sorted(index[f] if f in index else n_basis + derived.setdefault(f, len(derived))
                                       for f in factors))
                row.append(Term(v, powers, indices))
            row.sort(key=lambda t: (t.input_powers, t.factors))
            final.append(tuple(row))
        keys = tuple(derived)       # in first-use order, as their factor indices n_basis + j say
        return Completion("unreduced", tuple(basis), tuple(parents), tuple(final), (), (), "central",
                          self.rule.closed, keys)

    def _join(self, entry: Exponents, basis, index, parents, position) -> None:
        if entry in index:
            return
        for c in sorted(self.algebra.closure(entry) + (entry,), key=_graded):
            if c not in index:
                index[c] = len(basis)
                basis.append(c)
                parents.append(position)


def closes_exactly(sde: LiftedSDE) -> bool:
    """Whether the lifted variables' SDE admits degree weights (its moment ODE then closes: the exact flow)."""
    drifts, diffusions = lifted_coefficients(sde)
    return coefficient_growth_witness(len(sde.lifted.variables), drifts, diffusions) is None

