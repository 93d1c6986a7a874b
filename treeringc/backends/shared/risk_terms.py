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
    pairs = argument_terms(expression, arg_symbols)
    if pairs is None:
        return expression
    total = sympy.Add(*[sympy.Mul(monomial, coefficient, evaluate=False) if monomial != 1 else coefficient
                        for monomial, coefficient in pairs], evaluate=False)
    return _integral(total)


def _integral(expression):
    """The polynomial's float domain writes 1.0*m3 and 6.0*m2: integral floats print as the integers they are."""
    return expression.xreplace({f: sympy.Integer(int(f)) for f in expression.atoms(sympy.Float)
                                if float(f).is_integer()})


def argument_terms(expression, arg_symbols, scaled=False):
    """`expression` as (carrier monomial, moment combination) pairs whose products sum to it, in the polynomial's
    order (`by_arguments` says what the carriers are); None when it reads no argument. The combinations read no
    argument: they are the same for every disc of a step. `scaled`: carriers that are multiples of one another
    (arg0 - mu0, mu0 - arg0, 8*mu0 - 8*arg0 of a central disc) are one carrier, so their monomials merge."""
    arguments = set(arg_symbols)
    if not arguments or not (expression.free_symbols & arguments):
        return None
    carriers = {}

    def linear(node) -> bool:     # a sum holding an argument and no other sum: 2*arg0 - 2*mu0, r^2 - ox^2 - oy^2
        return node.is_Add and bool(node.free_symbols & arguments) and not any(
            term.has(sympy.Add) for term in node.args)

    def replace_carriers(node):
        if linear(node):
            scale = min((term for term in node.args if term.free_symbols & arguments),
                        key=sympy.default_sort_key).as_coeff_Mul()[0] if scaled else 1
            node = sympy.expand(node / scale) if scale != 1 else node
            key = sympy.srepr(node)
            if key not in carriers:
                carriers[key] = (sympy.Dummy(f"carrier{len(carriers)}", real=True), node)
            return scale * carriers[key][0]
        if node.is_Atom:
            return node
        return node.func(*[replace_carriers(arg) for arg in node.args])

    replaced = replace_carriers(expression)
    loose = sorted(replaced.free_symbols & arguments, key=str)     # arguments outside every carrier
    generators = [symbol for symbol, _ in carriers.values()] + loose
    back = {symbol: form for symbol, form in carriers.values()}
    poly = sympy.Poly(replaced, *generators)
    pairs = []
    for powers, coefficient in poly.terms():
        pairs.append((sympy.Mul(*[(back.get(g, g)) ** e for g, e in zip(generators, powers)]), coefficient.as_expr()))
    return pairs


def grouped_sum(target: str, expression, arg_symbols, chunk=None):
    """`expression` (mu_3 or mu_4 of g in central coordinates, E[g^3] or E[g^4] in raw ones) as named parts and
    the text that sums them: per carrier monomial j, its moment combination `<target>_w<j>_<k>` and the monomial
    `<target>_x<j>`, so that the combinations, which read no argument, are temporaries NAME_risk_many_C forms
    once for every disc. With `chunk` (central coordinates) the combinations come in partial sums of at most
    `chunk` terms, the carriers that are multiples of one another merge, and the text, sum over j of
    x_j * (w_j_0 + w_j_1 + ...), adds as a balanced tree: short independent chains (C may not reassociate them)
    over SymPy's exactly cancelled terms, regrouped (no run-time cancellation is added). Without (raw), one
    combination per monomial, added in the polynomial's order. None when the expression reads no argument."""
    pairs = argument_terms(expression, arg_symbols, scaled=chunk is not None)
    if pairs is None:
        return None
    parts, products = [], []
    for j, (monomial, coefficient) in enumerate(pairs):
        terms = sympy.Add.make_args(_integral(coefficient))
        size = chunk or len(terms)
        names = []
        for k, start in enumerate(range(0, len(terms), size)):
            names.append(f"{target}_w{j}_{k}")
            parts.append((names[-1], sympy.Add(*terms[start:start + size])))
        combination = balanced(names)
        if monomial == 1:
            products.append(combination)
            continue
        parts.append((f"{target}_x{j}", _integral(monomial)))
        products.append(f"{target}_x{j} * {_wrapped(combination)}")
    return parts, balanced(products) if chunk else " + ".join(products)


def balanced(texts):
    """The sum of `texts` (names or products) as a balanced tree of parenthesised additions."""
    if len(texts) == 1:
        return texts[0]
    half = len(texts) // 2
    left, right = balanced(texts[:half]), balanced(texts[half:])
    return f"{_wrapped(left)} + {_wrapped(right)}"


def _wrapped(text):
    return f"({text})" if " + " in text else text
