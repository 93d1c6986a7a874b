"""Stage 3b: chance constraints as polynomials of the lifted state, and the moments their bounds need.

A constraint is violated when g > 0, g a polynomial of the states (angles through cos/sin, lifted like the
updates) whose coefficients are polynomials of run-time arguments (an obstacle's centre and radius). Its risk
bounds read E[g] and E[g^2]: sums over the monomials of g and of g^2 with coefficients in the arguments. Every
such monomial, for every value of the arguments, becomes a requested moment of the completion (split into
independent factors in the reduced form, since the basis carries factors, not products).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Dict, List, Tuple

import sympy

from .dependence import Dependence
from .errors import SpecError
from .lift import LiftedSystem, MomentRequest, _multiply, _power_pair
from .spec import ConstraintDef

Monomial = Tuple[int, ...]


@dataclass(frozen=True)
class LiftedConstraint:
    definition: ConstraintDef
    arg_symbols: Tuple[sympy.Symbol, ...]
    # (monomial of the lifted variables, coefficient: an expression of the args and numbers)
    violation: Tuple[Tuple[Monomial, sympy.Expr], ...]
    square: Tuple[Tuple[Monomial, sympy.Expr], ...]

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
        arg = sympy.expand(call.args[0])
        pair = (sympy.Integer(1), sympy.Integer(0))
        offset = sympy.Integer(0)
        for term in sympy.Add.make_args(arg):
            symbols = term.free_symbols
            if not symbols:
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
    square = _terms(poly * poly)
    return LiftedConstraint(definition, arg_symbols, violation, square)


def _terms(poly) -> Tuple[Tuple[Monomial, sympy.Expr], ...]:
    terms = [(tuple(m), sympy.expand(c)) for m, c in poly.terms() if c != 0]
    return tuple(sorted(terms, key=lambda item: (sum(item[0]), tuple(-e for e in item[0]))))


def factors(monomial: Monomial, dependence: Dependence, form: str) -> Tuple[Monomial, ...]:
    """The basis moments whose product is E[monomial] (none for the constant monomial)."""
    if not any(monomial):
        return ()
    return (monomial,) if form == "unreduced" else dependence.components(monomial)


def with_constraint_moments(system: LiftedSystem, dependence: Dependence, form: str,
                            constraints: Tuple[LiftedConstraint, ...]) -> Tuple[LiftedSystem, Constraints]:
    """The system with every moment that the constraints' bounds read added to its requests."""
    requested = {r.exponents for r in system.requests}
    requests: List[MomentRequest] = list(system.requests)
    added: List[Tuple[Monomial, ...]] = []
    for constraint in constraints:
        mine: List[Monomial] = []
        for monomial, _ in constraint.violation + constraint.square:
            for factor in factors(monomial, dependence, form):
                if factor not in requested:
                    requested.add(factor)
                    mine.append(factor)
                    requests.append(MomentRequest(factor, constraint.definition.location))
        added.append(tuple(mine))
    return replace(system, requests=tuple(requests)), Constraints(constraints, tuple(added))


def _show(expr) -> str:
    return str(expr).replace("**", "^")
