"""The order-4 constraint programs' E[g^3], E[g^4] (or mu_3, mu_4) regrouped by the constraint's arguments.

Takes one of those sums (in central coordinates E[h^k], h = g - g(means)) as the IR gives it (moment products, each times a polynomial of the args: in central
coordinates of linear forms such as 2*arg0 - 2*mu0, the Taylor coefficients of g at the means) and gives the
same sum as one term per monomial of the arguments' carriers, each times the moment combination it multiplies.
The IR's moment-major form evaluates a polynomial of the args per moment product (a disc's E[g^4] reads 45
moments, each with its own polynomial of ox, oy, r); grouped by argument monomial, each monomial is formed once
and multiplies one sum of moments, which cuts the order-4 bound's whole call (bench/bench_risk.py).
"""
from __future__ import annotations

import sympy

# the program's names of E[h], E[h^2], E[h^3], E[h^4] (h = g - g(means), central coordinates)
SHIFTED = ("g_shift", "g_h2", "g_h3", "g_h4")


def shifted_values(printer):
    """mu_3 and mu_4 of g as text in the printer's language, from the program's SHIFTED locals: with e = E[h],
    mu_3 = E[h^3] - 3 e E[h^2] + 2 e^3 and mu_4 = E[h^4] - 4 e E[h^3] + 6 e^2 E[h^2] - 3 e^4 (the IR's `higher`
    holds the same sums multiplied out; each term here is a product of two sums, not hundreds of products)."""
    e, h2, h3, h4 = (sympy.Symbol(name, real=True) for name in SHIFTED)
    third = h3 + e * (-3 * h2 + 2 * e ** 2)
    fourth = h4 + e * (-4 * h3 + e * (6 * h2 - 3 * e ** 2))
    return [printer.doprint(third), printer.doprint(fourth)]


def by_arguments(expression, arg_symbols):
    """`expression` as sum over monomials of the carriers of monomial * (its moment combination): the carriers
    are the innermost sums that hold an argument (central coordinates keep the difference arg - mean unexpanded,
    which stays exact far from the origin; raw, g's own coefficients such as r^2 - ox^2 - oy^2) and any argument
    found outside them. Without arguments the expression comes back as it was."""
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
    return sympy.Add(*terms, evaluate=False)
