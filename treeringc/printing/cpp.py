"""The C++17 backend: one header-only `NAME.hpp`, templates over the scalar type."""
from __future__ import annotations

import math

from sympy.printing.cxx import CXX17CodePrinter

from ..ir import MomentSystem
from . import TermPrinter, c_family

TEMPLATE_DIR = "cpp"
TEMPLATES = (("header.hpp.jinja", "{name}.hpp"),)


class CppPrinter(CXX17CodePrinter, TermPrinter):
    """C++17 spelling for a generic `Scalar`: every literal converted explicitly (`Scalar(0.5)`), so float,
    long double and automatic-differentiation types see no mixed arithmetic; integer powers as repeated
    multiplication; cos/sin unqualified after `using std::cos`, so argument-dependent lookup finds the
    overloads of user scalar types."""

    def literal(self, value: float) -> str:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"a coefficient of the moment system is not finite ({value!r})")
        return f"Scalar({repr(value)})"

    def _print_Float(self, expr):
        return self.literal(float(expr))

    def _print_Pow(self, expr):
        if expr.exp.is_Integer and expr.exp > 0:
            return self.power(self.parenthesize(expr.base, 100), int(expr.exp))
        return super()._print_Pow(expr)

    def power(self, base: str, exponent: int) -> str:
        return " * ".join([base] * exponent)

    def moment(self, index: int) -> str:
        return f"m{index}"

    def atom(self, index: int) -> str:
        return f"a{index}"

    def function_name(self, kind: str) -> str:
        if kind not in ("cos", "sin"):
            raise ValueError(f"no C++ spelling for {kind!r}")
        return kind


def context(system: MomentSystem, precision: str = "double") -> dict:
    del precision  # the C++ header is generic over the scalar type
    printer = CppPrinter()
    data = c_family.context(system, printer, "Scalar", printer.function_name)
    data["uses_trig_in_step"] = bool(data["atoms"])
    return data
