"""The IR's constraint terms: E[g] and E[g^2] (raw) or E[g] and Var[g] (central) over the basis, and at order 4
E[g^3], E[g^4] (raw) or the third and fourth central moments of g (central).

Takes the lifted constraints (treeringc.algebra.constraints: each violation g as a polynomial of the lifted
variables, its square, its Taylor coefficients) and the completion; gives one `ConstraintMoments` per
constraint, whose coefficients are SymPy polynomials of the args `arg<i>` with numbers rounded once to doubles
or expressions of the parameters `p<i>` (and, in central coordinates, of the means `mu<k>`).
"""
from __future__ import annotations

from itertools import combinations_with_replacement
from math import factorial
from typing import Dict, Optional

import sympy

from .. import budget
from ..algebra.central import CentralAlgebra, central_name
from ..algebra.constraints import Constraints, factors, taylor
from ..algebra.treering import Completion, moment_name
from ..frontend.expr import parameters_of
from .types import ConstraintMoments


def constraint_moments(constraints: Optional[Constraints], dependence, completion: Completion, names,
                       parameters=()):
    """The constraints' E[g] and E[g^2] terms over the basis: coefficients are polynomials of the args `arg<i>`
    whose coefficients are numbers (rounded once to doubles) or expressions of the parameters `p<i>`."""
    if constraints is None:
        return ()
    index = {e: i for i, e in enumerate(completion.basis)}
    locals_ = {p.symbol: sympy.Symbol(f"p{i}", real=True) for i, p in enumerate(parameters)}
    central = completion.coordinates == "central"
    result = []
    for constraint, added in zip(constraints.constraints, constraints.added):
        symbols = tuple(sympy.Symbol(f"arg{i}", real=True) for i in range(len(constraint.arg_symbols)))
        rename = dict(zip(constraint.arg_symbols, symbols))
        rename.update(locals_)
        order = constraint.definition.order
        if central:
            mean, variance, means, higher = _central_constraint_terms(
                constraint, CentralAlgebra(dependence, completion.form), index, rename)
            result.append(ConstraintMoments(
                constraint.name, constraint.definition.condition, constraint.definition.description,
                constraint.definition.args, symbols, mean, (), tuple(central_name(e, names) for e in added),
                parameters_of(constraint.definition.violation.expr), variance, means, order, higher))
            continue

        def terms(polynomial):
            out = []
            for monomial, coefficient in polynomial:
                budget.check(f"collecting the moments of constraint '{constraint.name}'",
                             constraint.definition.violation.location)
                moments = tuple(sorted(index[f] for f in factors(monomial, dependence, completion.form)))
                out.append((_float_polynomial(coefficient.xreplace(rename), symbols), moments))
            return tuple(out)

        result.append(ConstraintMoments(
            constraint.name, constraint.definition.condition, constraint.definition.description,
            constraint.definition.args, symbols, terms(constraint.violation), terms(constraint.square),
            tuple(moment_name(e, names) for e in added),
            parameters_of(constraint.definition.violation.expr), order=order,
            higher=tuple(terms(power) for power in constraint.higher),
            unexpanded=_raw_powers(constraint, dependence, completion.form, index, rename, symbols)))
    return tuple(result)


def _raw_powers(constraint, dependence, form, index, rename, symbols):
    """At order 4 in raw coordinates, E[g^3] and E[g^4] as terms whose coefficients are unexpanded products of
    g's own coefficients (each rounded once, as `terms` rounds): sums over k-multisets of g's terms of
    multinomial * prod coefficient * E[prod monomial]. Empty at order 2, or when a product's moment is not in the
    basis (its terms cancelled in g^k, so the completion did not ask for it)."""
    if constraint.definition.order < 4:
        return ()
    violation = [(monomial, _float_polynomial(coefficient.xreplace(rename), symbols))
                 for monomial, coefficient in constraint.violation]
    out = []
    for k in (3, 4):
        grouped: Dict[tuple, sympy.Expr] = {}
        for group in combinations_with_replacement(range(len(violation)), k):
            budget.check(f"collecting the higher moments of constraint '{constraint.name}'",
                         constraint.definition.violation.location)
            monomial = tuple(sum(violation[j][0][i] for j in group) for i in range(len(violation[0][0])))
            parts = factors(monomial, dependence, form)
            if any(part not in index for part in parts):
                return ()
            weight = factorial(k)
            for j in set(group):
                weight //= factorial(group.count(j))
            key = tuple(sorted(index[part] for part in parts))
            grouped[key] = grouped.get(key, 0) + weight * sympy.Mul(*[violation[j][1] for j in group])
        out.append(tuple((c, f) for f, c in grouped.items() if c != 0))
    return tuple(out)


def _central_constraint_terms(constraint, algebra: CentralAlgebra, index, rename):
    """E[g] and Var[g] of a constraint in central coordinates (treeringc/algebra/constraints.py gives the formulas):
    terms (coefficient, factor indices), grouped by their factors, whose coefficients are sums of Taylor
    coefficients d_gamma (and products of two) over the symbols `arg<i>`, `p<i>` and `mu<k>` (the mean in
    basis entry k); and those (mean symbol, k) pairs."""
    n = len(constraint.generators)
    means = {}
    for i, x in enumerate(constraint.generators):
        k = index.get(tuple(1 if j == i else 0 for j in range(n)))
        if k is not None:
            means[x] = sympy.Symbol(f"mu{k}", real=True)
    coefficients = [(gamma, d.xreplace(rename).xreplace(means)) for gamma, d in taylor(constraint)]
    assert not any(d.free_symbols & set(constraint.generators) for _, d in coefficients), "a mean is missing"

    def entries(alpha):
        """C[alpha] as a product of basis entries (indices), None when it is structurally zero."""
        parts = algebra.central_factors(alpha)
        return None if parts is None else tuple(sorted(index[p] for p in parts))

    mean: Dict[tuple, sympy.Expr] = {}
    for gamma, d in coefficients:
        factors_ = () if not any(gamma) else entries(gamma) if sum(gamma) >= 2 else None
        if factors_ is not None:
            mean[factors_] = mean.get(factors_, 0) + d
    variance: Dict[tuple, sympy.Expr] = {}
    support = [(gamma, d) for gamma, d in coefficients if any(gamma)]
    for a, (alpha, d_alpha) in enumerate(support):
        budget.check(f"collecting the variance of constraint '{constraint.name}'",
                     constraint.definition.violation.location)
        for beta, d_beta in support[a:]:
            weight = (1 if alpha == beta else 2) * d_alpha * d_beta
            joint = entries(tuple(x + y for x, y in zip(alpha, beta)))
            if joint is not None:
                variance[joint] = variance.get(joint, 0) + weight
            if sum(alpha) >= 2 and sum(beta) >= 2:
                left, right = entries(alpha), entries(beta)
                if left is not None and right is not None:
                    product_ = tuple(sorted(left + right))
                    variance[product_] = variance.get(product_, 0) - weight

    def terms(grouped):
        return tuple((c, f) for f, c in grouped.items() if c != 0)

    higher = tuple(terms(grouped) for grouped in _central_higher(constraint, support, entries, mean))
    used = set().union(*[c.free_symbols for c, _ in terms(mean) + terms(variance) + sum(higher, ())])
    return terms(mean), terms(variance), tuple((symbol, int(symbol.name[2:])) for symbol in
                                               sorted(means.values(), key=lambda s: int(s.name[2:])) if symbol in used), higher


def _central_higher(constraint, support, entries, mean):
    """At order 4, the third and fourth central moments of g as {factor indices: coefficient} (the formulas are in
    treeringc/algebra/constraints.py): h = g - d_0 over the Taylor support, e = E[h] (the mean's terms without
    the constant), and E[h^k] = sum over k-multisets of support indices of multinomial * prod d * C[sum]."""
    if constraint.definition.order < 4:
        return ()
    n = len(constraint.generators)
    e = {f: c for f, c in mean.items() if f}

    def power_mean(k):
        out: Dict[tuple, sympy.Expr] = {}
        for group in combinations_with_replacement(range(len(support)), k):
            budget.check(f"collecting the higher moments of constraint '{constraint.name}'",
                         constraint.definition.violation.location)
            joint = entries(tuple(sum(support[j][0][i] for j in group) for i in range(n)))
            if joint is None:
                continue
            weight = factorial(k)
            for j in set(group):
                weight //= factorial(group.count(j))
            out[joint] = out.get(joint, 0) + weight * sympy.Mul(*[support[j][1] for j in group])
        return out

    h2, h3, h4 = power_mean(2), power_mean(3), power_mean(4)
    e2 = _product(e, e)
    third = _combine((1, h3), (-3, _product(e, h2)), (2, _product(e2, e)))
    fourth = _combine((1, h4), (-4, _product(e, h3)), (6, _product(e2, h2)), (-3, _product(e2, e2)))
    return third, fourth


def _product(left, right):
    """The product of two sums {sorted factor indices: coefficient}."""
    out: Dict[tuple, sympy.Expr] = {}
    for f, c in left.items():
        for g, d in right.items():
            key = tuple(sorted(f + g))
            out[key] = out.get(key, 0) + c * d
    return out


def _combine(*weighted):
    """sum of weight * sum, each sum {factor indices: coefficient}."""
    out: Dict[tuple, sympy.Expr] = {}
    for weight, grouped in weighted:
        for f, c in grouped.items():
            out[f] = out.get(f, 0) + weight * c
    return out


def _float_polynomial(expr, symbols):
    """A polynomial of the args with each numeric coefficient rounded once to a float (from 60 digits);
    coefficients that depend on parameters stay expressions (the printer's program evaluates them)."""
    poly = sympy.Poly(expr, *symbols) if symbols else None
    terms = poly.terms() if poly is not None else [((), expr)]
    total = sympy.Integer(0)
    for monomial, coefficient in terms:
        power = sympy.Mul(*[s ** e for s, e in zip(symbols, monomial)])
        if coefficient.free_symbols:
            total += coefficient * power
            continue
        value = float(sympy.N(coefficient, 60))
        if value in (1.0, -1.0):
            total += power if value > 0 else -power    # no 1.0* in the printed code
        elif value:
            total += sympy.Float(value) * power
    return total
