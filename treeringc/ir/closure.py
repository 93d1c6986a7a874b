"""The IR's label of an approximate closure: what the completion closed, as every printer says it.

Takes the spec's `ClosureDef`, the completion (its basis and `closed` moments) and the lifted names; gives the
`ClosureInfo` of the MomentSystem (method, order, whether the system closed exactly, each closed central moment
with the expression that replaced it, the variances the generated code checks), and, for a closure whose
closed moments are derived (log-normal, gamma; the normal closure's polynomials of several products; the
coefficients of expansions about the running mean), the closure program computing them from the moments
before each step (`closure_program`): SymPy's CSE over their formulas, but for the normal closure's, which
follow the moment-cumulant recursion (algebra/normal.py `recursion_program`) without SymPy's algebra.
"""
from __future__ import annotations

from typing import Tuple

import sympy

from ..algebra.central import central_name
from ..algebra import normal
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

    def row(key):
        if key[0] == normal.DERIVED_MARK:     # the polynomial, as `closed` shows expressions
            return expression_text(normal.kept_expression(key[2:], normal.Cumulants(key[1]), central_factors), names)
        return str(value(key, readable)).replace("**", "^")

    keys = completion.derived
    cumulant_keys = [key for key in keys if key[0] == normal.DERIVED_MARK]
    outputs = [(f"z{j}", value(key, symbol)) for j, key in enumerate(keys) if key[0] != normal.DERIVED_MARK]
    rows = tuple((_factor_name(key, names, smooth), row(key)) for key in keys)
    recursion = normal.recursion_program(tuple(cumulant_keys), central_factors)
    for _, terms in recursion:       # bind the kept moments' symbols before the inputs are listed
        for _, product in terms:
            for kind, operand in product:
                if kind == "C":
                    symbol(operand)
    inputs = [(f"m{k}", symbols[k]) for k in sorted(symbols)]
    program = runtime_program(inputs, outputs, "zt")
    if not recursion:
        return rows, program
    return rows, _with_recursion(program, inputs, recursion, symbol,
                                 {key: f"z{j}" for j, key in enumerate(keys) if key[0] == normal.DERIVED_MARK})


def _with_recursion(program: RuntimeProgram, inputs, recursion, symbol, output_of) -> RuntimeProgram:
    """`program` with the normal closure's recursion (temporaries zc<k>, then its outputs z<j>) after it; its
    kept moments read the inputs' symbols m<k> (`symbol(exponents)`), as every program does."""
    temporaries, local = [], {}
    for k, (what, terms) in enumerate(recursion):
        local[what] = sympy.Symbol(f"zc{k}", real=True)

    def operand(item):
        kind, exponents = item
        return symbol(exponents) if kind == "C" else local[item]

    for what, terms in recursion:
        value = sympy.Add(*(c * sympy.Mul(*(operand(item) for item in product)) for c, product in terms))
        temporaries.append((str(local[what]), value))
    outputs = program.outputs + tuple((name, local[("mu", key[2:])]) for key, name in output_of.items())
    order = {name: j for j, name in enumerate(f"z{j}" for j in range(len(outputs)))}
    return RuntimeProgram(tuple(name for name, _ in inputs), program.temporaries + tuple(temporaries),
                          tuple(sorted(outputs, key=lambda item: order[item[0]])))
