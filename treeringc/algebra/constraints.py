"""Stage 3b: chance constraints as polynomials of the lifted state, and the moments their bounds need.

A constraint is violated when g > 0, g a polynomial of the states (angles through cos/sin, lifted like the
updates) whose coefficients are polynomials of run-time arguments (an obstacle's centre and radius). Its risk
bounds read E[g] and E[g^2] (and, for a constraint of `order: 4`, E[g^3] and E[g^4]): sums over the monomials of g
and of its powers with coefficients in the arguments. Every
such monomial, for every value of the arguments, becomes a requested moment of the completion (split into
independent factors in the reduced form, since the basis carries factors, not products).

In central coordinates (treeringc/central.py) g is expanded about the current means instead: with
delta = x - mu, g(mu + delta) = sum_gamma d_gamma delta^gamma, d_gamma = (d^gamma g)(mu) / gamma!, where the
derivatives are taken of the lifted g as the spec wrote it (unexpanded, so that (x - ox) stays a difference
of two close numbers at run time). Then

    E[g]   = d_0 + sum_{|gamma| >= 2} d_gamma C[gamma]
    Var[g] = sum_{gamma, gamma' != 0} d_gamma d_gamma' (C[gamma + gamma'] - C[gamma] C[gamma'])

with C of order 1 zero: the large offset d_0 never enters Var[g], so nothing cancels far from the origin.
The requests are the means g reads and every C[gamma], C[gamma + gamma'] of g's Taylor support. At order 4,
with h = g - d_0 and e = E[h], the central moments of g are mu_3 = E[h^3] - 3 e E[h^2] + 2 e^3 and
mu_4 = E[h^4] - 4 e E[h^3] + 6 e^2 E[h^2] - 3 e^4, where E[h^k] sums d_gamma1 ... d_gammak C[gamma1 + ... + gammak]:
so the C of every sum of three and four support indices is requested too.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from itertools import combinations_with_replacement, product
from math import comb, factorial
from typing import List, Tuple

import sympy

from .central import CentralAlgebra
from .dependence import Dependence
from .. import budget
from ..errors import SpecError
from .lift import LiftedSystem, MomentRequest, _multiply, _power_pair
from ..frontend.expr import Parameter
from ..frontend.spec import ConstraintDef

Monomial = Tuple[int, ...]


@dataclass(frozen=True)
class LiftedConstraint:
    definition: ConstraintDef
    arg_symbols: Tuple[sympy.Symbol, ...]
    # (monomial of the lifted variables, coefficient: an expression of the args and numbers)
    violation: Tuple[Tuple[Monomial, sympy.Expr], ...]
    square: Tuple[Tuple[Monomial, sympy.Expr], ...]
    # g over `generators` (one per lifted variable) before expansion, for the central Taylor coefficients
    lifted: sympy.Expr = sympy.Integer(0)
    generators: Tuple[sympy.Symbol, ...] = ()
    # order 4 (raw coordinates): the terms of g^3 and g^4, like `square`'s; empty at order 2
    higher: Tuple[Tuple[Tuple[Monomial, sympy.Expr], ...], ...] = ()

    @property
    def name(self) -> str:
        return self.definition.name


@dataclass(frozen=True)
class Constraints:
    constraints: Tuple[LiftedConstraint, ...]
    # per constraint: the requested moments it added to the basis (those not requested otherwise)
    added: Tuple[Tuple[Monomial, ...], ...]


def lift_constraints(system: LiftedSystem) -> Tuple[LiftedConstraint, ...]:
    return tuple(_lift_one(system, c) for c in system.spec.constraints)


def _lift_one(system: LiftedSystem, definition: ConstraintDef) -> LiftedConstraint:
    location = definition.violation.location
    generators = [sympy.Symbol(f"\0v{i}") for i in range(len(system.variables))]
    position = {(v.state, v.kind): i for i, v in enumerate(system.variables)}
    states = {s: sympy.Symbol(s, real=True) for s in system.spec.state_names}
    angles = set(system.angles)
    expr = definition.violation.expr

    def lift_call(call):
        budget.check(f"lifting constraint '{definition.name}'", location)
        if call.args[0].has(sympy.cos, sympy.sin):
            raise SpecError(location, f"constraint '{definition.name}' has a nested trigonometric call "
                            f"{_show(call)}", "cos and sin take an integer multiple of an angle state plus a "
                            "constant or parameter offset, such as cos(2*theta + 0.5)")
        arg = sympy.expand(call.args[0])
        pair = (sympy.Integer(1), sympy.Integer(0))
        offset = sympy.Integer(0)
        for term in sympy.Add.make_args(arg):
            symbols = term.free_symbols
            if all(isinstance(s, Parameter) for s in symbols):   # a constant or parameter offset
                offset += term
                continue
            (symbol,) = symbols if len(symbols) == 1 else (None,)
            if symbol is None or symbol.name not in angles:
                raise SpecError(location, f"cos/sin in constraint '{definition.name}' must be of angle states, "
                                f"not '{_show(term)}'", "angles of the system: " + (", ".join(system.angles)
                                                                                    or "none"))
            multiple = term / symbol
            if not multiple.is_Integer:
                raise SpecError(location, f"angle '{symbol.name}' appears in constraint '{definition.name}' with "
                                f"the non-integer multiple {multiple}")
            base = (generators[position[(symbol.name, "cos")]], generators[position[(symbol.name, "sin")]])
            pair = _multiply(pair, _power_pair(base, int(multiple)))
        if offset != 0:
            pair = _multiply(pair, (sympy.cos(offset), sympy.sin(offset)))
        return sympy.expand(pair[0] if isinstance(call, sympy.cos) else pair[1])

    for call in sorted(expr.atoms(sympy.cos, sympy.sin), key=sympy.srepr):
        expr = expr.xreplace({call: lift_call(call)})
    for name, symbol in states.items():
        if symbol in expr.free_symbols:
            if name in angles:
                raise SpecError(location, f"angle '{name}' appears in constraint '{definition.name}' outside "
                                f"cos/sin", f"use cos({name}) and sin({name})")
            expr = expr.xreplace({symbol: generators[position[(name, "poly")]]})
    arg_symbols = tuple(sympy.Symbol(a, real=True) for a in definition.args)
    if not expr.is_polynomial(*generators, *arg_symbols):
        raise SpecError(location, f"constraint '{definition.name}' is not a polynomial of the states and its args",
                        "args and states may only enter with non-negative integer powers")
    poly = sympy.Poly(sympy.expand(expr), *generators) if generators else None
    violation = _terms(poly)
    if not any(any(m) for m, _ in violation):
        raise SpecError(location, f"constraint '{definition.name}' does not depend on the state")
    budget.check(f"squaring constraint '{definition.name}'", location)
    square = _terms(poly * poly)
    higher = ()
    if definition.order == 4:
        budget.check(f"raising constraint '{definition.name}' to the fourth power", location)
        cube = poly * poly * poly
        higher = (_terms(cube), _terms(cube * poly))
    return LiftedConstraint(definition, arg_symbols, violation, square, expr, tuple(generators), higher)


def _terms(poly) -> Tuple[Tuple[Monomial, sympy.Expr], ...]:
    terms = [(tuple(m), sympy.expand(c)) for m, c in poly.terms() if c != 0]
    return tuple(sorted(terms, key=lambda item: (sum(item[0]), tuple(-e for e in item[0]))))


def factors(monomial: Monomial, dependence: Dependence, form: str) -> Tuple[Monomial, ...]:
    """The basis moments whose product is E[monomial] (none for the constant monomial)."""
    if not any(monomial):
        return ()
    return (monomial,) if form == "unreduced" else dependence.components(monomial)


@lru_cache(maxsize=None)
def taylor(constraint: LiftedConstraint) -> Tuple[Tuple[Monomial, sympy.Expr], ...]:
    """(gamma, d_gamma) of every Taylor coefficient of g about x = mu that is not identically zero, gamma = 0
    first: d_gamma = (d^gamma g) / gamma! of the unexpanded lifted g, over the generators (read as the means)."""
    support = {gamma for monomial, _ in constraint.violation for gamma in _sub_indices(monomial)}
    out = []
    for gamma in sorted(support, key=lambda e: (sum(e), tuple(-x for x in e))):
        budget.check(f"taking the Taylor coefficients of constraint '{constraint.name}'",
                     constraint.definition.violation.location)
        expanded = sympy.Integer(0)
        for monomial, coefficient in constraint.violation:
            if all(g <= m for g, m in zip(gamma, monomial)):
                scale = 1
                for g, m in zip(gamma, monomial):
                    scale *= comb(m, g)
                expanded += scale * coefficient * sympy.Mul(*[x ** (m - g) for x, g, m in
                                                                zip(constraint.generators, gamma, monomial)])
        if sympy.expand(expanded) == 0:
            continue
        derivative = constraint.lifted
        for x, g in zip(constraint.generators, gamma):
            if g:
                derivative = sympy.diff(derivative, x, g) / factorial(g)
        out.append((gamma, derivative))
    return tuple(out)


def _sub_indices(monomial: Monomial):
    return product(*(range(e + 1) for e in monomial))


def central_requests(constraint: LiftedConstraint, algebra: CentralAlgebra) -> Tuple[Monomial, ...]:
    """The central entries E[g] and Var[g] read: the means of g's variables, and the factors of C[gamma] and
    C[gamma + gamma'] over g's Taylor support (none for a structurally zero one); at order 4 also those of the
    sums of three and four support indices, which the third and fourth central moments of g read."""
    support = [gamma for gamma, _ in taylor(constraint) if any(gamma)]
    n = len(constraint.generators)
    needed = [tuple(1 if j == i else 0 for j in range(n)) for i in range(n) if any(g[i] for g in support)]
    sums = [gamma for gamma in support if sum(gamma) >= 2]
    sums += [tuple(a + b for a, b in zip(g, h)) for k, g in enumerate(support) for h in support[k:]]
    for alpha in sums:
        needed += list(algebra.central_factors(alpha) or ())
    for count in range(3, constraint.definition.order + 1):
        for group in combinations_with_replacement(range(len(support)), count):
            budget.check(f"collecting the higher moments of constraint '{constraint.name}'",
                         constraint.definition.violation.location)
            alpha = tuple(sum(support[k][i] for k in group) for i in range(n))
            needed += list(algebra.central_factors(alpha) or ())
    return tuple(needed)


def with_constraint_moments(system: LiftedSystem, dependence: Dependence, form: str,
                            constraints: Tuple[LiftedConstraint, ...],
                            central: bool = False) -> Tuple[LiftedSystem, Constraints]:
    """The system with every moment that the constraints' bounds read added to its requests (in central
    coordinates: the means and central moments `central_requests` names)."""
    requested = {r.exponents for r in system.requests}
    requests: List[MomentRequest] = list(system.requests)
    added: List[Tuple[Monomial, ...]] = []
    algebra = CentralAlgebra(dependence, form)
    for constraint in constraints:
        mine: List[Monomial] = []
        if central:
            wanted = central_requests(constraint, algebra)
        else:
            wanted = [f for monomial, _ in constraint.violation + constraint.square + sum(constraint.higher, ())
                      for f in factors(monomial, dependence, form)]
        for factor in wanted:
            if factor not in requested:
                requested.add(factor)
                mine.append(factor)
                requests.append(MomentRequest(factor, constraint.definition.location))
        added.append(tuple(mine))
    return replace(system, requests=tuple(requests)), Constraints(constraints, tuple(added))


def _show(expr) -> str:
    return str(expr).replace("**", "^")
