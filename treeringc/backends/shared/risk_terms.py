"""The raw order-4 constraint programs' E[g^3], E[g^4] regrouped by the constraint's arguments.

Takes one of those sums as the IR gives it in `ConstraintMoments.unexpanded` (moment products, each times a
product of g's own coefficients, polynomials of the args such as r^2 - ox^2 - oy^2 and -2*ox) and gives the
same sum as one term per monomial of those carriers, each times the moment combination it multiplies. The
multiplied-out form (`higher`) evaluates a polynomial of ox, oy, r per moment (a disc's E[g^4] reads 45 of
them); grouped by carrier monomial, each monomial of g's few coefficients is formed once and multiplies one sum
of moments, which halves the order-4 bound's whole call (bench/bench_risk.py).
"""
from __future__ import annotations

import sympy


def by_arguments(expression, arg_symbols):
    """`expression` as sum over monomials of the carriers of monomial * (its moment combination): the carriers
    are the innermost sums that hold an argument (g's own coefficients, such as r^2 - ox^2 - oy^2) and any
    argument found outside them (ox of -2*ox). Without arguments the expression comes back as it was."""
    arguments = set(arg_symbols)
    if not arguments or not (expression.free_symbols & arguments):
        return expression
    carriers = {}

    def linear(node) -> bool:     # a sum holding an argument and no other sum: 2*arg0 - 2*mu0, r^2 - ox^2 - oy^2
        return node.is_Add and bool(node.free_symbols & arguments) and not any(
            term.has(sympy.Add) for term in node.args)

    def replace_carriers(node):
        if linear(node):
            key = sympy.srepr(node)
            if key not in carriers:
                carriers[key] = (sympy.Dummy(f"carrier{len(carriers)}", real=True), node)
            return carriers[key][0]
        if node.is_Atom:
            return node
        return node.func(*[replace_carriers(arg) for arg in node.args])

    replaced = replace_carriers(expression)
    loose = sorted(replaced.free_symbols & arguments, key=str)     # arguments outside every carrier
    generators = [symbol for symbol, _ in carriers.values()] + loose
    back = {symbol: form for symbol, form in carriers.values()}
    poly = sympy.Poly(replaced, *generators)
    terms = []
    for powers, coefficient in poly.terms():
        monomial = sympy.Mul(*[(back.get(g, g)) ** e for g, e in zip(generators, powers)])
        terms.append(sympy.Mul(monomial, coefficient.as_expr(), evaluate=False) if powers and any(powers)
                     else coefficient.as_expr())
    total = sympy.Add(*terms, evaluate=False)
    # the polynomial's float domain writes 1.0*m3 and 6.0*m2: integral floats print as the integers they are
    return total.xreplace({f: sympy.Integer(int(f)) for f in total.atoms(sympy.Float) if float(f).is_integer()})
