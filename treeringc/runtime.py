"""Run-time scalars: numbers the generated code computes from SymPy expressions the compiler derived.

A `RuntimeProgram` is straight-line code: CSE'd temporaries, then named outputs, over named run-time inputs
(local identifiers the template binds first: parameters, inputs, means...). Every backend prints it through
its SymPy printer (`treeringc.printing.program_lines`), so parameters (issue 12), the central form, Gaussian
starts and constraint arguments share one mechanism. Construction is deterministic: the same expressions give
the same temporaries, names and order, so generated files stay reproducible byte for byte.

Numbers that are not rational (pi, cos(1/10)) are rounded to doubles when the program is built (at 30
digits, then by the printer's shortest round-trip literal); rationals stay exact divisions p/q.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence, Tuple

import sympy

# functions a program may call; every printer spells each of them (tests/test_runtime.py)
FUNCTIONS = (sympy.exp, sympy.log, sympy.cos, sympy.sin, sympy.atan, sympy.sinc, sympy.Abs)


@dataclass(frozen=True)
class RuntimeProgram:
    inputs: Tuple[str, ...]                                # local names bound before the program runs
    temporaries: Tuple[Tuple[str, sympy.Expr], ...]        # CSE'd subexpressions, in evaluation order
    outputs: Tuple[Tuple[str, sympy.Expr], ...]            # named results, over inputs and temporaries

    @property
    def assignments(self) -> Tuple[Tuple[str, sympy.Expr], ...]:
        return self.temporaries + self.outputs

    @property
    def output_names(self) -> Tuple[str, ...]:
        return tuple(name for name, _ in self.outputs)

    def __bool__(self) -> bool:
        return bool(self.outputs)


EMPTY = RuntimeProgram((), (), ())


def _numeric_leaves(expr: sympy.Expr) -> sympy.Expr:
    """Sub-expressions without symbols that are not rational become floats (pi -> 3.14159...)."""
    if not isinstance(expr, sympy.Basic) or expr.is_Rational:
        return expr
    if not expr.free_symbols:
        return sympy.Float(expr.evalf(30), 30)
    if not expr.args:
        return expr
    return expr.func(*[_numeric_leaves(arg) for arg in expr.args])


def runtime_program(inputs: Sequence[Tuple[str, sympy.Symbol]], outputs: Iterable[Tuple[str, sympy.Expr]],
                    temporary_prefix: str = "t") -> RuntimeProgram:
    """The program computing `outputs` (name, expression) from `inputs` (local name, the symbol it binds).

    Every free symbol of an output must be one of the input symbols. Common subexpressions (of two or more
    operations) become temporaries `<prefix>0, <prefix>1, ...` in sympy.cse's canonical order."""
    outputs = list(outputs)
    if not outputs:
        return EMPTY
    locals_ = {symbol: sympy.Symbol(name, real=True) for name, symbol in inputs}
    expressions = []
    for name, expr in outputs:
        expr = _numeric_leaves(sympy.sympify(expr).xreplace(locals_))
        unknown = expr.free_symbols - set(locals_.values())
        if unknown:
            raise ValueError(f"run-time output {name} reads {sorted(map(str, unknown))}, which are not inputs")
        expressions.append(expr)
    taken = {name for name, _ in inputs} | {name for name, _ in outputs}
    symbols = (sympy.Symbol(f"{temporary_prefix}{k}", real=True) for k in range(10**9)
               if f"{temporary_prefix}{k}" not in taken)
    replacements, reduced = sympy.cse(expressions, symbols=symbols, order="canonical")
    return RuntimeProgram(tuple(name for name, _ in inputs),
                          tuple((str(symbol), value) for symbol, value in replacements),
                          tuple((name, expr) for (name, _), expr in zip(outputs, reduced)))
