"""Run-time parameters in the C and C++ backends: how a RuntimeProgram is spelled, and the template data of
the coefficient struct and of NAME_prepare.

Takes a MomentSystem (its parameters, checks, prepare program and prepared atoms) and a program printer (the
language's printer with ProgramPrinting mixed in); gives `parameter_data`, the variables the templates'
coefficient struct and `prepare_body` macro loop over (empty lists without parameters), with
`parametric_default`, the body of NAME_initial_moments_default when the spec's initial laws depend on them.
"""
from __future__ import annotations

from typing import List

import sympy

from ...ir.types import MomentSystem, central_zero
from ..escape import c_str as c_string
from .terms import comment_lines, program_lines


class ProgramPrinting:
    """How the C and C++ printers spell a RuntimeProgram (mixed in before the language's printer): every number
    a literal of the language (2 is 2.0, Scalar(2.0) in C++), 1/3 a division of literals, integer powers as
    products (a negative one as 1 over the product), sinc on one line."""

    def _print_Integer(self, expr):
        return self.literal(float(expr))

    def _print_Rational(self, expr):
        return f"({self.literal(float(expr.p))} / {self.literal(float(expr.q))})"

    def _print_Pow(self, expr):
        if expr.exp.is_Integer and expr.exp < 0:
            positive = self._print(expr.base ** -expr.exp)
            return f"({self.literal(1.0)} / ({positive}))"
        if expr.exp == sympy.Rational(1, 2):
            return f"{self.math_function('sqrt')}({self._print(expr.base)})"
        if expr.exp.is_Integer:
            return super()._print_Pow(expr)
        exponent = self.literal(float(expr.exp)) if expr.exp.is_Number else self._print(expr.exp)
        return f"{self.math_function('pow')}({self._print(expr.base)}, {exponent})"

    def _print_sinc(self, expr):
        x = self._print(expr.args[0])
        return (f"(({x}) != {self.literal(0.0)} ? {self.math_function('sin')}({x}) / ({x}) "
                f": {self.literal(1.0)})")

    # The uniform law's switch between its series and closed form (laws.arithmetic.uniform_half_integral):
    # a condition is a number 1 or 0 (a program's temporaries are numbers), tested with `>` only, which is
    # all C++ asks of a Scalar type (automatic differentiation types compare through their values).
    def _print_StrictLessThan(self, expr):
        return (f"({self._print(expr.rhs)} > {self._print(expr.lhs)} ? {self.literal(1.0)} "
                f": {self.literal(0.0)})")

    def _print_Piecewise(self, expr):
        text = None
        for value, condition in reversed(expr.args):
            if text is None:
                text = self._print(value)      # the last branch is the `otherwise` (condition True)
                continue
            text = f"({self._print(condition)} > {self.literal(0.0)} ? {self._print(value)} : {text})"
        return text


def program_locals(program, printer, scalar: str) -> List[dict]:
    """`const <scalar> name = value;` data of every assignment of a RuntimeProgram."""
    return [{"name": name, "value": text} for name, text in program_lines(program, printer)]


def parameter_data(system: MomentSystem, printer, scalar: str) -> dict:
    """Template data of the coefficient struct and NAME_prepare (empty lists when there are no parameters).

    NAME_prepare returns 0, or 1 + the index of the first bad parameter: one that is not finite, that makes
    a law invalid (the parameter reported is the first the failed condition depends on), or that makes a
    prepared coefficient non-finite (the first parameter that coefficient depends on)."""
    if not system.parameters:
        return {"parameters": [], "prepared": [], "check_locals": [], "parameter_checks": [], "prepare_locals": [],
                "n_params": 0, "parametric_default": None}
    position = {p.name: i for i, p in enumerate(system.parameters)}
    prepared = []
    for j in system.prepared_atoms:
        atom = system.input_atoms[j]
        prepared.append({"name": printer.atom(j), "text": comment_lines(atom.text)[0],
                         "code": 1 + (position[atom.parameters[0]] if atom.parameters else 0)})
    return {
        "parameters": [{"name": p.name, "c_name": c_string(p.name), "default": _c_double(p.default),
                        "local": system.parameter_local(i), "code": i + 1,
                        "text": comment_lines(p.name + (": " + p.description if p.description else ""))[0]}
                       for i, p in enumerate(system.parameters)],
        "check_locals": program_locals(system.checks, printer, scalar),
        "parameter_checks": [{"name": c.name, "relation": c.relation, "code": c.parameter + 1,
                              "text": comment_lines(system.parameters[c.parameter].name + ": " + c.message)[0]}
                             for c in system.parameter_checks],
        "prepare_locals": program_locals(system.prepare, printer, scalar),
        "prepared": prepared,
        "n_params": len(system.parameters),
        "parametric_default": parametric_default(system, printer),
    }


def parametric_default(system: MomentSystem, printer):
    """NAME_initial_moments_default of a spec whose initial laws depend on the parameters (None otherwise, and
    when a state the moments need has no law): the parameters the program `initial_laws` reads (from
    c->p), its lines, the outputs no moment multiplies (cast to void), and each moment as the product of its
    laws' moments (a numeric law's a literal, a parametric one's an output), 0 where central coordinates
    make it a first central moment."""
    units = system.initial_units
    rows = system.initial_unit_factors
    if system.initial_default is not None or not system.initial_laws or any(
            units[u].values is None and not units[u].outputs for row in rows for u, _ in row):
        return None
    program = system.initial_laws
    used = {symbol.name for _, value in program.assignments for symbol in value.free_symbols}
    values, read = [], set()
    for exponents, row in zip(system.exponents, rows):
        if system.central and central_zero(exponents, [units[u].needed[j] for u, j in row]):
            values.append(printer.literal(0.0))
            continue
        factors = [units[u].outputs[j] if units[u].outputs else printer.literal(units[u].values[j]) for u, j in row]
        read |= {units[u].outputs[j] for u, j in row if units[u].outputs}
        values.append(" * ".join(factors) if factors else printer.literal(1.0))
    return {"reads": [(system.parameter_local(i), i) for i in range(len(system.parameters))
                      if system.parameter_local(i) in used],
            "locals": program_locals(program, printer, ""),
            "unused": [name for name in program.output_names if name not in read],
            "moments": values}


def _c_double(value: float) -> str:
    text = repr(float(value))
    return text if "." in text or "e" in text or "n" in text else text + ".0"

