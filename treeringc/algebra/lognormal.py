"""The log-normal closure (`closure: {method: lognormal, order: K}`): central moments above K are those of the
log-normal law with the current means and covariances (MomentClosure.jl's and MEANS' log-normal closure).

A multivariate log-normal X = exp(Y), Y ~ N(m, S), with means mu_i = E[X_i] and covariances C_ij has
E[X_i X_j] / (mu_i mu_j) = exp(S_ij) = R_ij = 1 + C_ij / (mu_i mu_j), so its raw moments are

    E[x^g] = mu^g  prod_i R_ii^(g_i (g_i - 1) / 2)  prod_{i<j} R_ij^(g_i g_j)

(at order 2, E[XYZ] = E[XY] E[XZ] E[YZ] / (E[X] E[Y] E[Z])), and a closed central moment is

    C[b] = C_LN[x^b] = mu^b  sum_{g <= b} binom(b, g) (-1)^|b - g|  prod R^(powers of g).

This is the law's own central moment: the closed moments depend on the means and covariances alone.
MomentClosure.jl's central form instead subtracts from E[x^b] the lower terms written with the propagated
C[g] (C[b] = E[x^b] - sum_{g < b} binom(b, g) mu^(b - g) C[g]); it agrees at K = 2, but from K = 3 on a kept
C[g] that departs from the law's multiplies into C[b] by mu^(b - g), about 1/Var of the moment's own size, and
the logistic example's K = 4 step broke down after 31 steps (a variance of -6e80) where this form stays within
3 % of Monte Carlo (bench/bench_closure.py).

C_LN[x^b] is a rational function of the means and second central moments, which no polynomial step holds: it
is a *derived moment*, computed at run time from the current moments before each step (the IR's closure
program, `MomentSystem.closure_program`), and the step reads it like a moment. Here a derived moment is a key
(-1,) + b among a term's factors (no exponent tuple starts with -1); `derived_inputs` names the basis entries
its value reads (they join the basis), `derived_value` its expression over symbols of those entries.

The closure assumes positive states (treeringc/algebra/approximate.py `negative_state` refuses others); a mean
that reaches 0 at run time makes R infinite, which the generated code reports as the closure breaking down.
"""
from __future__ import annotations

from math import comb
from typing import Callable, Dict, Iterable, Tuple

import sympy

Exponents = Tuple[int, ...]
DERIVED_MARK = -1


def derived_key(exponents: Exponents) -> Exponents:
    return (DERIVED_MARK,) + tuple(exponents)


def is_derived(factor: Exponents) -> bool:
    return bool(factor) and factor[0] == DERIVED_MARK


def derived_name(key: Exponents, names: Tuple[str, ...]) -> str:
    """`C_LN[x^5]`, `C_LN[x*y^2]`: the central moment of the log-normal law of the current means and
    covariances."""
    parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(names, key[1:]) if e]
    return "C_LN[" + "*".join(parts) + "]"


def _unit(i: int, n: int) -> Exponents:
    return tuple(1 if k == i else 0 for k in range(n))


def _pair(i: int, j: int, n: int) -> Exponents:
    return tuple((k == i) + (k == j) for k in range(n))


def _pairs(beta: Exponents) -> Iterable[Tuple[int, int, int]]:
    """(i, j, power of R_ij) for i <= j in the support of beta, power > 0."""
    support = [i for i, e in enumerate(beta) if e]
    for a, i in enumerate(support):
        if beta[i] > 1:
            yield i, i, beta[i] * (beta[i] - 1) // 2
        for j in support[a + 1:]:
            yield i, j, beta[i] * beta[j]


def derived_inputs(key: Exponents, central_factors) -> Tuple[Exponents, ...]:
    """The basis entries LN[x^beta] reads: the means of its variables and their second central moments that
    are not structurally zero (an independent pair has R_ij = 1)."""
    beta = key[1:]
    n = len(beta)
    found = [_unit(i, n) for i, e in enumerate(beta) if e]
    for i, j, _ in _pairs(beta):
        if central_factors(_pair(i, j, n)) is not None:
            found.append(_pair(i, j, n))
    return tuple(found)


def derived_value(key: Exponents, central_factors, symbol: Callable[[Exponents], sympy.Expr]) -> sympy.Expr:
    """C_LN[x^beta] over the symbols of its inputs (`symbol(exponents)`)."""
    beta = key[1:]
    n = len(beta)
    # R_ij = 1 + r_ij: the sum is a polynomial in the r_ij (each C_ij / (mu_i mu_j)) with integer coefficients,
    # expanded exactly (its terms of low degree cancel here rather than in floating point: the sum is of order
    # r^(|beta|/2)) and printed in Horner form (no r^28 to overflow, one multiplication a degree)
    pairs = [(i, j) for i, j, _ in _pairs(beta) if central_factors(_pair(i, j, n)) is not None]
    total: Dict[Exponents, int] = {}
    for g in below(beta):
        sign = (-1) ** (sum(beta) - sum(g))
        scale = 1
        for b, e in zip(beta, g):
            scale *= comb(b, e)
        powers = {(i, j): power for i, j, power in _pairs(g)}
        term = {(0,) * len(pairs): sign * scale}
        for k, pair in enumerate(pairs):
            term = _times_binomial(term, k, powers.get(pair, 0))
        for exponents, c in term.items():
            total[exponents] = total.get(exponents, 0) + c
    ratios = [symbol(_pair(i, j, n)) / (symbol(_unit(i, n)) * symbol(_unit(j, n))) for i, j in pairs]
    value = _horner({e: c for e, c in total.items() if c}, ratios)
    for i, e in enumerate(beta):
        if e:
            value *= symbol(_unit(i, n)) ** e
    return value


def _times_binomial(poly: Dict[Exponents, int], k: int, power: int) -> Dict[Exponents, int]:
    """poly * (1 + r_k)^power, polynomials as {exponents: integer}."""
    if not power:
        return poly
    out: Dict[Exponents, int] = {}
    for exponents, c in poly.items():
        for a in range(power + 1):
            shifted = exponents[:k] + (exponents[k] + a,) + exponents[k + 1:]
            out[shifted] = out.get(shifted, 0) + c * comb(power, a)
    return out


def _horner(poly: Dict[Exponents, int], variables) -> sympy.Expr:
    """A polynomial {exponents: integer} in `variables` in Horner form, first variable outermost."""
    if not variables:
        return sympy.Integer(sum(poly.values()))
    by_power: Dict[int, Dict[Exponents, int]] = {}
    for exponents, c in poly.items():
        by_power.setdefault(exponents[0], {})[exponents[1:]] = c
    value = sympy.Integer(0)
    top = max(by_power, default=0)
    for power in range(top, -1, -1):
        value = value * variables[0] + (_horner(by_power[power], variables[1:]) if power in by_power else 0)
    return value


def below(bound: Exponents):
    """Every exponent tuple g <= bound (componentwise), the last index fastest."""
    if not bound:
        yield ()
        return
    for e in range(bound[0] + 1):
        for rest in below(bound[1:]):
            yield (e,) + rest
