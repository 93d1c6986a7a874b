"""The IR's label of an approximate closure: what the completion closed, as every printer says it.

Takes the spec's `ClosureDef`, the completion (its basis and `closed` moments) and the lifted names; gives the
`ClosureInfo` of the MomentSystem (method, order, whether the system closed exactly, each closed central moment
with the expression that replaced it, the variances the generated code checks), and, for a closure whose
closed moments are not polynomial (log-normal, gamma), the closure program computing its derived moments
from the moments before each step (`closure_program`).
"""
from __future__ import annotations

from typing import Tuple

import sympy

from ..algebra.central import central_name
from ..algebra.derived import derived_name, derived_value, is_derived
from ..algebra.smooth import is_smooth_key, value_of
from ..algebra.taylor import increment_degree
from .runtime import EMPTY, RuntimeProgram, runtime_program
from .types import ClosureInfo


def closure_info(closure, completion, names: Tuple[str, ...], exact: bool, truncations=()) -> ClosureInfo:
    if exact:
        return ClosureInfo(closure.method, closure.order, True)
    closed = tuple((central_name(e, names), expression_text(x, names)) for e, x in completion.closed)
    variances = tuple(k for k, e in enumerate(completion.basis) if sum(e) == 2 and max(e) == 2)
    return ClosureInfo(closure.method, closure.order, False, closed, variances, tuple(truncations),
                       degree=increment_degree(closure))


def expression_text(expression, names: Tuple[str, ...]) -> str:
    """`3*C[x^2]^2 - 2*C[x^2]*C[y^2]`; `0` for a moment closed to zero."""
    parts = []
    for coefficient, factors in expression:
        counted = {}
        for f in factors:
            counted[f] = counted.get(f, 0) + 1
        shown = [_factor_name(f, names) + (f"^{p}" if p > 1 else "") for f, p in counted.items()]
        magnitude = abs(coefficient)
        if magnitude != 1 or not shown:
            shown.insert(0, str(magnitude))
        parts.append(("-" if coefficient < 0 else "+", "*".join(shown)))
    if not parts:
        return "0"
    text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
    return text + "".join(f" {sign} {body}" for sign, body in parts[1:])


def _factor_name(factor, names: Tuple[str, ...], smooth=()) -> str:
    if is_smooth_key(factor):
        return smooth[factor[1]].name
    return derived_name(factor, names) if is_derived(factor) else central_name(factor, names)


def closure_program(completion, central_factors, names: Tuple[str, ...], smooth=()
                    ) -> Tuple[Tuple[Tuple[str, str], ...], RuntimeProgram]:
    """(name, formula) of each of the completion's derived moments, and the program computing them (output z<j>)
    from the basis entries (input m<k>), in the printers' own spelling of run-time programs. `smooth`: the
    lift's coefficients of expansions about the running mean (algebra/smooth.py), derived moments too."""
    if not completion.derived:
        return (), EMPTY
    index = {e: k for k, e in enumerate(completion.basis)}
    symbols, shown = {}, {}

    def symbol(exponents):
        k = index[exponents]
        return symbols.setdefault(k, sympy.Symbol(f"m{k}", real=True))

    def readable(exponents):
        return shown.setdefault(exponents, sympy.Symbol(central_name(exponents, names)))

    def value(key, symbol_of):
        if is_smooth_key(key):
            return value_of(key, smooth, names, symbol_of)
        return derived_value(key, central_factors, symbol_of)

    outputs = [(f"z{j}", value(key, symbol)) for j, key in enumerate(completion.derived)]
    rows = tuple((_factor_name(key, names, smooth), str(value(key, readable)).replace("**", "^"))
                 for key in completion.derived)
    inputs = [(f"m{k}", symbols[k]) for k in sorted(symbols)]
    return rows, runtime_program(inputs, outputs, "zt")
