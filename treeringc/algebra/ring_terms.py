"""The lift's polynomial helpers: expanded SymPy updates as sparse ring elements, and (cos, sin) pairs.

Takes SymPy expressions over the lift's generator symbols; gives the (exponents, coefficient) terms in
sympy.Poly's order, the ring element of packed terms (constant and parameter atoms placed after the generators,
before the tail of an expansion about the running mean), and products and integer powers of (cos, sin) pairs.
Pure functions of their arguments, used by treeringc/algebra/lift.py and treeringc/algebra/constraints.py.
"""
from __future__ import annotations

from math import comb
from typing import Dict, Tuple

import sympy
from sympy.polys.domains import QQ


def _sparse_terms(update: sympy.Expr, position: Dict[sympy.Symbol, int], n: int):
    """(exponent tuple, coefficient) of an update over the generators, in sympy.Poly's order (lex,
    descending), coefficients collected per monomial; zero coefficients dropped as Poly drops them."""
    collected: Dict[Tuple[int, ...], sympy.Expr] = {}
    for term in sympy.Add.make_args(sympy.expand(update)):
        exponents: Dict[int, int] = {}
        others = []
        for factor in sympy.Mul.make_args(term):
            base, power = factor.as_base_exp()
            index = position.get(base)
            if index is not None and power.is_Integer and power > 0:
                exponents[index] = exponents.get(index, 0) + int(power)
            else:
                others.append(factor)
        monomial = [0] * n
        for index, power in exponents.items():
            monomial[index] = power
        key = tuple(monomial)
        collected[key] = collected.get(key, sympy.Integer(0)) + sympy.Mul(*others)
    terms = []
    for monomial in sorted(collected, reverse=True):
        coefficient = collected[monomial]
        if not coefficient.is_Rational:
            coefficient = sympy.expand(coefficient)
        if coefficient != 0:
            terms.append((monomial, coefficient))
    return terms


def _to_element(ring, packed):
    (n, n_constants, n_parameters, terms, n_tail) = packed
    # one dict in the terms' order: the same insertion order as adding them one by one, in linear time
    entries = {}
    head = n - n_tail      # the tail (expansions about the running mean) follows the constant and parameter atoms
    for monomial, atom, coefficient in terms:
        extra = [0] * (n_constants + n_parameters)
        if atom is not None:
            extra[atom[1] + (n_constants if atom[0] == "parameter" else 0)] = 1
        key = tuple(monomial[:head]) + tuple(extra) + tuple(monomial[head:])
        entries[key] = QQ(int(coefficient.p), int(coefficient.q))
    return ring(entries) if entries else ring.zero


def _multiply(a, b):
    return (sympy.expand(a[0] * b[0] - a[1] * b[1]), sympy.expand(a[0] * b[1] + a[1] * b[0]))


def _power_pair(pair, n: int):
    """(cos(n t), sin(n t)) from (cos t, sin t) by de Moivre, (c + i s)^n = sum_k C(n, k) c^(n-k) (i s)^k:
    n + 1 terms (repeated multiplication doubles the unexpanded tree with every factor)."""
    c, s = pair
    if n < 0:
        s, n = -s, -n
    real, imag = [], []
    for k in range(n + 1):
        term = comb(n, k) * c ** (n - k) * s ** k
        if k % 2 == 0:
            real.append(term if k % 4 == 0 else -term)
        else:
            imag.append(term if k % 4 == 1 else -term)
    return sympy.expand(sympy.Add(*real)), sympy.expand(sympy.Add(*imag))
