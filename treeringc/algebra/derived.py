"""Derived moments: the closed moments of a closure that are no polynomial of the kept ones, computed at run
time from the current moments (the IR's closure program) and read by the step like moments.

Takes a derived key (a mark < 0, then the exponents b of the closed central moment) and dispatches on its mark
to the law that defines it: the log-normal law (algebra/lognormal.py, C_LN[x^b], mark -1), the multivariate
gamma law (algebra/gamma.py, C_Gamma[x^b], mark -2) or the normal closure's cumulant neglect at order K
(algebra/normal.py, C_N[x^b], key (-4, K) + b: a polynomial of the kept moments, computed once per step rather
than written into every term; mark -3 is an expansion's coefficient, algebra/smooth.py). Gives its name, the basis entries it reads and its value
over their symbols; `derived_expression` is the closure rule's replacement of C[b] under a method.
"""
from __future__ import annotations

from typing import Tuple

from . import gamma, lognormal, normal

Exponents = Tuple[int, ...]
LAWS = {lognormal.DERIVED_MARK: lognormal, gamma.DERIVED_MARK: gamma, normal.DERIVED_MARK: normal}
METHODS = {"lognormal": lognormal, "gamma": gamma}      # the closures whose closed moments are derived


def is_derived(factor: Exponents) -> bool:
    return bool(factor) and factor[0] in LAWS


def derived_name(key: Exponents, names: Tuple[str, ...]) -> str:
    return LAWS[key[0]].derived_name(key, names)


def derived_inputs(key: Exponents, central_factors) -> Tuple[Exponents, ...]:
    return LAWS[key[0]].derived_inputs(key, central_factors)


def derived_value(key: Exponents, central_factors, symbol):
    return LAWS[key[0]].derived_value(key, central_factors, symbol)


def derived_expression(method: str, beta: Exponents):
    """C[beta] under `method` as the closure's sum of integer * product of factors: its derived moment alone."""
    return ((1, (METHODS[method].derived_key(beta),)),)
