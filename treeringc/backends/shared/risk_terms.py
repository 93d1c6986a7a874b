"""The order-4 constraint programs' sums regrouped by the constraint's arguments.

Takes one of those sums (raw E[g^3], E[g^4] as the IR gives them in `ConstraintMoments.unexpanded`: moment
products, each times a product of g's own coefficients, polynomials of the args such as r^2 - ox^2 - oy^2 and
-2*ox; or central E[g], Var[g], mu_3, mu_4 from `mean`, `variance`, `higher`) and gives it as a polynomial of
those carriers whose coefficients are moment combinations that read no argument: raw, one expression per sum
(`by_arguments`); central, named parts of the program, which NAME_risk_many_C forms once for every disc of a
step, and the text that adds them in Horner's form (`grouped_sum`). The multiplied-out form evaluates a polynomial of ox, oy, r per moment (a disc's raw
E[g^4] reads 45 of them); grouped by carrier monomial, each monomial of g's few coefficients is formed once and
multiplies one sum of moments (bench/bench_risk.py). Central combinations are further written in powers of e, the
argument-free part of E[g] (`mean_shift`, `in_powers_of`), where that regroups their terms without cancellation.
"""
from __future__ import annotations

import sympy


def by_arguments(expression, arg_symbols):
    """Raw E[g^3], E[g^4] as sum over monomials of the carriers of monomial * (its moment combination), one
    expression (as SymPy orders and prints it: the order the raw programs keep, treeringc/backends/shared/
    terms.constraint_data says why); the expression itself when it reads no argument."""
    polynomial = by_carriers(expression, arg_symbols)
    if polynomial is None:
        return expression
    carriers, terms = polynomial
    total = sympy.Add(*[sympy.Mul(sympy.Mul(*[c ** e for c, e in zip(carriers, powers)]), coefficient,
                                  evaluate=False) if any(powers) else coefficient
                        for powers, coefficient in terms], evaluate=False)
    return _integral(total)


def _integral(expression):
    """The polynomial's float domain writes 1.0*m3 and 6.0*m2: integral floats print as the integers they are."""
    return expression.xreplace({f: sympy.Integer(int(f)) for f in expression.atoms(sympy.Float)
                                if float(f).is_integer()})


def by_carriers(expression, arg_symbols, scaled=False):
    """`expression` as a polynomial of its carriers: (carriers, [(powers, moment combination)]), None when it reads
    no argument. The carriers are the innermost sums that hold an argument (g's own coefficients, such as
    r^2 - ox^2 - oy^2, or arg0 - mu0 in central coordinates) and any argument found outside them (ox of -2*ox);
    the combinations read no argument: they are the same for every disc of a step. `scaled`: carriers that are multiples of one another (arg0 - mu0, mu0 - arg0, 8*mu0 - 8*arg0
    of a central disc) are one carrier, so their monomials merge."""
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
    return [back.get(g, g) for g in generators], [(powers, c.as_expr()) for powers, c in poly.terms()]


def grouped_sum(target: str, expression, arg_symbols, chunk: int, shift=None):
    """`expression` (E[g], Var[g], mu_3 or mu_4 of g in central coordinates) as named parts, lines that add
    parts, and the text of the value, such that the moment combinations, which read no argument, are named:
    NAME_risk_many_C forms them once for every disc. The carriers that are multiples of one another merge, each
    carrier is a part `<target>_c<i>`, each combination a part `<target>_w<j>` (in partial sums
    `<target>_w<j>_<k>` of at most `chunk` terms, added by a line: short independent chains, which C may not
    reassociate), and the value is the polynomial of the carriers in Horner's form, so that a disc costs a
    multiplication and an addition per combination. The terms are SymPy's exactly cancelled ones, regrouped:
    no run-time cancellation is added. With `shift` (`mean_shift`: e, the part of E[g] that reads no argument), a
    combination that is a polynomial of e with short coefficients is written in Horner's form in e
    (`in_powers_of`) where that regroups its terms without cancellation. None when the expression reads no
    argument."""
    polynomial = by_carriers(expression, arg_symbols, scaled=True)
    if polynomial is None:
        return None
    carriers, terms = polynomial
    parts, lines, names = [], [], {}
    for j, (powers, coefficient) in enumerate(terms):
        nested = in_powers_of(_integral(coefficient), shift) if shift is not None else None
        if nested is not None:
            names[powers] = f"{target}_w{j}_0"
            parts.append((names[powers], nested))
            continue
        summands = sympy.Add.make_args(_integral(coefficient))
        pieces = [f"{target}_w{j}_{k}" for k in range(0, (len(summands) + chunk - 1) // chunk)]
        parts += [(piece, sympy.Add(*summands[k * chunk:(k + 1) * chunk])) for k, piece in enumerate(pieces)]
        names[powers] = pieces[0] if len(pieces) == 1 else f"{target}_w{j}"
        if len(pieces) > 1:
            lines.append((names[powers], balanced(pieces)))
    spelled = []
    for i, carrier in enumerate(carriers):
        spelled.append(f"{target}_c{i}")
        parts.append((spelled[-1], _integral(carrier)))
    return parts, lines, _horner(names, spelled)


def mean_shift(mean, arg_symbols):
    """e of a central E[g] (`mean`, over moment symbols and the args): its part that reads no argument and is no
    number, made primitive (m2 + m4 for the disc's -m2 - m4: the mean of the argument-free nonlinear part of g,
    whose powers the combinations of mu_3 and mu_4 carry, since mu_k is E[(h - e)^k]); None unless it is a sum of
    at least two moments with rational weights (nothing to gain, or a weight that rounds)."""
    polynomial = by_carriers(mean, arg_symbols, scaled=True)
    if polynomial is None:
        return None
    free = [c for powers, c in polynomial[1] if not any(powers)]
    if not free:
        return None
    shift = sympy.expand(free[0]).as_coeff_Add()[1]
    terms = sympy.Add.make_args(shift)
    if len(terms) < 2 or not all(t.as_coeff_Mul()[0].is_Rational and t.as_coeff_Mul()[1].is_Symbol for t in terms):
        return None
    primitive = shift.primitive()[1]
    return primitive if primitive.as_ordered_terms()[0].as_coeff_Mul()[0] > 0 else -primitive


def in_powers_of(coefficient, shift):
    """`coefficient` (a moment combination: a polynomial of moment symbols with rational weights) as
    r_0 + e * (r_1 + e * (r_2 + ...)) with e = `shift`, or None when e divides no part of it or a weight is not
    rational. Each step takes out of the polynomial p what is a multiple of e term by term (`_multiple_of`):
    p = q e + r where every term of q e meets a term of p of its own sign and no larger, so that expanding the
    nested form gives back the terms of the coefficient with no two of opposite signs meeting (checked: the
    sum of the absolute weights of q times that of e, plus that of r, is that of p). It then evaluates the same
    terms, regrouped (the powers of e formed once: -3 (m2 + m4)^4 instead of its five products), and adds no
    run-time cancellation."""
    symbols = sorted(shift.free_symbols | coefficient.free_symbols, key=lambda x: (x not in shift.free_symbols,
                                                                                  sympy.default_sort_key(x)))
    if not coefficient.free_symbols:
        return None
    polynomial, divisor = sympy.Poly(coefficient, *symbols), sympy.Poly(shift, *symbols)
    if not all(c.is_Rational for c in polynomial.coeffs() + divisor.coeffs()):
        return None
    remainders, rest = [], polynomial.as_dict()
    divisor = divisor.as_dict()
    while rest:
        quotient, remainder = _multiple_of(rest, divisor)
        assert _weight(quotient) * _weight(divisor) + _weight(remainder) == _weight(rest), "a cancelling form"
        remainders.append(remainder)
        if not quotient:
            break
        rest = quotient
    if len(remainders) < 2:
        return None
    as_expr = lambda terms: sympy.Poly.from_dict(terms, *symbols).as_expr() if terms else sympy.Integer(0)
    nested = as_expr(remainders[-1])
    for remainder in reversed(remainders[:-1]):
        nested = sympy.Add(as_expr(remainder), sympy.Mul(shift, nested, evaluate=False), evaluate=False)
    return nested


def _multiple_of(terms, divisor):
    """(q, r) with terms = q * divisor + r (polynomials as {exponents: weight}), taken greedily from the largest
    monomial down: a monomial u joins q with the weight that makes u times the divisor's first term match the
    term of `terms` there, if every term of u * divisor meets a term of its own sign at least as large."""
    first, weight = max(divisor.items())
    rest = dict(terms)
    quotient = {}
    for monomial in sorted(terms, reverse=True):
        if monomial not in rest or any(a < b for a, b in zip(monomial, first)):
            continue
        u = tuple(a - b for a, b in zip(monomial, first))
        scale = rest[monomial] / weight
        products = {tuple(a + b for a, b in zip(u, v)): scale * w for v, w in divisor.items()}
        if all(rest.get(k, 0) * p > 0 and abs(rest[k]) >= abs(p) for k, p in products.items()):
            quotient[u] = quotient.get(u, 0) + scale
            for k, p in products.items():
                rest[k] -= p
                if rest[k] == 0:
                    del rest[k]
    return quotient, rest


def _weight(terms) -> sympy.Rational:
    return sum((abs(c) for c in terms.values()), sympy.Integer(0))


def _horner(names, carriers) -> str:
    """The polynomial sum over powers of names[powers] * prod carriers^powers in Horner's form, the first carrier
    outermost: p = q_0 + c * (q_1 + c * (... q_top)) with each q_e a polynomial of the other carriers."""
    if not carriers:
        return names[()]
    by_power = {}
    for powers, name in names.items():
        by_power.setdefault(powers[0], {})[powers[1:]] = name
    text = None
    for e in range(max(by_power), -1, -1):
        inner = _horner(by_power[e], carriers[1:]) if e in by_power else None
        if text is None:
            text = inner
        else:
            product = f"{carriers[0]} * {_wrapped(text)}"
            text = product if inner is None else f"{inner} + {product}"
    return text


def balanced(texts):
    """The sum of `texts` (names or products) as a balanced tree of parenthesised additions."""
    if len(texts) == 1:
        return texts[0]
    half = len(texts) // 2
    left, right = balanced(texts[:half]), balanced(texts[half:])
    return f"{_wrapped(left)} + {_wrapped(right)}"


def _wrapped(text):
    return f"({text})" if " + " in text else text
