"""The gamma closure (`closure: {method: gamma, order: K}`): central moments above K are those of a multivariate
gamma law with the current means and covariances (MomentClosure.jl's `gamma_closure`, after Lakatos, Ale, Kirk
and Stumpf 2015, "Multivariate moment closure techniques for stochastic kinetic models", J. Chem. Phys. 143,
094107).

A multivariate gamma law is not fixed by its means and covariances; the construction both use is

    X_i = beta_i * (Y_ii + sum_{k != i} Y_ik),   Y_ik = Y_ki ~ Gamma(alpha_ik, 1) independent (i <= k),

with gamma marginals X_i ~ Gamma(shape mu_i^2 / C_ii, scale beta_i = C_ii / mu_i), and the pair term Y_ij shared
by X_i and X_j: alpha_ij = C_ij / (beta_i beta_j) = C_ij mu_i mu_j / (C_ii C_jj) for i != j, and alpha_ii =
mu_i^2 / C_ii - sum_{k != i} alpha_ik. MomentClosure.jl writes its raw moments as the multinomial sum of rising
factorials (alpha)_k of the Y's; here the same law is reached through its cumulants, which add over the
independent Y's (a Gamma(a, 1) has cumulants a (m - 1)!):

    kappa[m e_i]          = (m - 1)! C_ii beta_i^(m - 2)                    (every Y_ik feeds X_i)
    kappa[a e_i + b e_j]  = (a + b - 1)! C_ij beta_i^(a - 1) beta_j^(b - 1)  (only Y_ij feeds both)
    kappa of three or more distinct states = 0,

and a closed central moment is C_Gamma[x^b] = sum over the set partitions of b into blocks of order >= 2 of the
product of the blocks' cumulants (the moment-cumulant recursion), a polynomial in the C's and beta's with
positive coefficients (no cancellation in floating point). Like the log-normal closure (algebra/lognormal.py)
this is the law's own central moment: MomentClosure.jl's central form subtracts from the law's raw moment the
lower terms written with the propagated central moments instead (it agrees at K = 2).

The construction is a probability law only where every alpha >= 0 (non-negative covariances, and
sum_{k != i} alpha_ik <= mu_i^2 / C_ii); elsewhere the cumulants above are its algebraic continuation, still
well defined. The states restricted to the support of b are the same construction over that support (the
Y_ik of a state k outside it merge into Y_ii), so C_Gamma[x^b] reads only the means, variances and covariances of
b's states, and a structurally zero covariance drops its pair term.

C_Gamma[x^b] is a rational function of the means and second central moments: a derived moment, as in
algebra/lognormal.py (the IR's closure program computes it before each step), keyed (-2,) + b.
"""
from __future__ import annotations

from functools import lru_cache
from math import comb, factorial
from typing import Callable, Dict, Tuple

import sympy

from .lognormal import below

Exponents = Tuple[int, ...]
DERIVED_MARK = -2


def derived_key(exponents: Exponents) -> Exponents:
    return (DERIVED_MARK,) + tuple(exponents)


def derived_name(key: Exponents, names: Tuple[str, ...]) -> str:
    """`C_Gamma[x^5]`, `C_Gamma[x*y^2]`: the central moment of the multivariate gamma law of the current means
    and covariances."""
    parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(names, key[1:]) if e]
    return "C_Gamma[" + "*".join(parts) + "]"


def _pair(i: int, j: int, n: int) -> Exponents:
    return tuple((k == i) + (k == j) for k in range(n))


def _unit(i: int, n: int) -> Exponents:
    return tuple(1 if k == i else 0 for k in range(n))


def _independent_pairs(beta: Exponents, central_factors) -> Tuple[Tuple[int, int], ...]:
    """The pairs of beta's states whose covariance is structurally zero (they share no Y_ij)."""
    n = len(beta)
    support = [i for i, e in enumerate(beta) if e]
    return tuple((i, j) for a, i in enumerate(support) for j in support[a + 1:]
                 if central_factors(_pair(i, j, n)) is None)


@lru_cache(maxsize=None)
def _placeholder_value(beta: Exponents, independent: Tuple[Tuple[int, int], ...]
                       ) -> Tuple[sympy.Expr, Tuple[Tuple[Exponents, sympy.Symbol], ...]]:
    """C_Gamma[x^beta] over placeholder symbols named by the exponents they stand for (`e<exponents>`), and those
    (exponents, symbol) pairs; cached, as TreeRing asks for a derived moment's inputs at every term reading it."""
    n = len(beta)
    placeholders: Dict[Exponents, sympy.Symbol] = {}

    def entry(exponents: Exponents) -> sympy.Symbol:
        return placeholders.setdefault(exponents, sympy.Symbol("e" + "_".join(map(str, exponents)), positive=True))

    def scale(i: int) -> sympy.Expr:                  # beta_i = C_ii / mu_i
        return entry(_pair(i, i, n)) / entry(_unit(i, n))

    def cumulant(a: Exponents) -> sympy.Expr:
        support = [i for i, e in enumerate(a) if e]
        order = sum(a)
        if order < 2 or len(support) > 2:
            return sympy.Integer(0)
        if len(support) == 1:
            i, = support
            return factorial(order - 1) * entry(_pair(i, i, n)) * scale(i) ** (order - 2)
        i, j = support
        if (i, j) in independent:                       # independent states: no shared Y_ij
            return sympy.Integer(0)
        return factorial(order - 1) * entry(_pair(i, j, n)) * scale(i) ** (a[i] - 1) * scale(j) ** (a[j] - 1)

    moments: Dict[Exponents, sympy.Expr] = {}

    def moment(b: Exponents) -> sympy.Expr:
        # mu_b = sum_{g <= b - e_i} binom(b - e_i, g) kappa_{g + e_i} mu_{b - e_i - g}, i the first index of b
        if not any(b):
            return sympy.Integer(1)
        if b in moments:
            return moments[b]
        i = next(k for k, e in enumerate(b) if e)
        rest = b[:i] + (b[i] - 1,) + b[i + 1:]
        total = sympy.Integer(0)
        for g in below(rest):
            kappa = cumulant(g[:i] + (g[i] + 1,) + g[i + 1:])
            if kappa == 0:
                continue
            remainder = tuple(r - x for r, x in zip(rest, g))
            if sum(remainder) == 1:                    # a central moment of order 1
                continue
            weight = 1
            for r, x in zip(rest, g):
                weight *= comb(r, x)
            total += weight * kappa * moment(remainder)
        moments[b] = total = sympy.expand(total)
        return total

    return moment(tuple(beta)), tuple(placeholders.items())


def derived_inputs(key: Exponents, central_factors) -> Tuple[Exponents, ...]:
    """The basis entries C_Gamma[x^beta] reads: the means and second central moments its value holds."""
    value, placeholders = _placeholder_value(key[1:], _independent_pairs(key[1:], central_factors))
    return tuple(e for e, s in placeholders if s in value.free_symbols)


def derived_value(key: Exponents, central_factors, symbol: Callable[[Exponents], sympy.Expr]) -> sympy.Expr:
    """C_Gamma[x^beta] over the symbols of its inputs (`symbol(exponents)`)."""
    value, placeholders = _placeholder_value(key[1:], _independent_pairs(key[1:], central_factors))
    used = value.free_symbols
    return value.xreplace({s: symbol(e) for e, s in placeholders if s in used})

