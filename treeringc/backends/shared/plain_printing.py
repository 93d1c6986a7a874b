"""Quick paths of the run-time programs' printing, each giving SymPy's own text for the cases it takes.

A folded step's program is about a thousand lines, most of them a number times a symbol (the random-speed
bicycle's: 608 of 1001 are 0.0000060966*q1), printed once per target with its symbols renamed to the target's
locals. Two things cost most of a millisecond a line in SymPy, and neither changes the text here:

- `PlainProducts`: the code printer's `_print_Mul` builds the product's negative for its precedence test (a
  new Mul, with its assumptions deduced), splits the sign into another new Mul and sorts the factors. For a
  Mul whose arguments are exactly (c, x), c a finite non-zero Float or an Integer other than +-1 and x a
  Symbol, its result is fixed: "-" for c < 0 (then the absolute value), the number, "*", the symbol, each
  printed by the printer's own methods, none parenthesised (a non-negative number and a symbol bind tightest).
- `RenamedSymbols.doprint_renamed`: expr.xreplace(renamed) rebuilds every sum and product, then the printer
  reads the new one. Where the renaming keeps the order of the expression's symbols (SymPy orders the
  arguments of sums and products, at construction and when printing, by comparing symbols by name: a
  renaming that keeps their order keeps every comparison), the rebuilt expression has the same shape with
  other names, and printing the original with each symbol spelled by its new name gives the same text.

Everything else goes to SymPy unchanged; tests/test_plain_printing.py compares both paths on every printer.
"""
from __future__ import annotations

import math
from typing import Mapping

import sympy


class PlainProducts:
    """Mixin listed before SymPy's code printer in a printer's bases."""

    def _print_Mul(self, expr, **kwargs):
        if not kwargs and _number_times_symbol(expr) and expr not in getattr(self, "math_macros", ()):
            number, symbol = expr.args
            if number.is_Float and float(number) < 0 or number.is_Integer and number < 0:
                return "-" + self._print(-number) + "*" + self._print(symbol)
            return self._print(number) + "*" + self._print(symbol)
        return super()._print_Mul(expr, **kwargs)


def _number_times_symbol(expr) -> bool:
    if len(expr.args) != 2:
        return False
    number, symbol = expr.args
    if not symbol.is_Symbol:
        return False
    if number.is_Float:
        return math.isfinite(float(number)) and float(number) != 0.0
    return number.is_Integer and abs(int(number)) != 1


class RenamedSymbols:
    """Mixin listed before SymPy's code printer in a printer's bases: `doprint_renamed`."""

    _renamed: Mapping[sympy.Symbol, sympy.Symbol] = {}

    def _print_Symbol(self, expr):
        return super()._print_Symbol(self._renamed.get(expr, expr))

    def doprint_renamed(self, expr: sympy.Expr, renamed: Mapping[sympy.Symbol, sympy.Symbol]) -> str:
        """The text of expr.xreplace(renamed) (a map between plain Symbols), without building it where the
        renaming keeps the order of expr's symbols."""
        if not renamed or not expr.free_symbols & renamed.keys():
            return self.doprint(expr)
        if not order_kept(expr.free_symbols, renamed):
            return self.doprint(expr.xreplace(renamed))
        self._renamed = renamed
        try:
            return self.doprint(expr)
        finally:
            del self._renamed          # the class's empty map again


def order_kept(symbols, renamed: Mapping[sympy.Symbol, sympy.Symbol]) -> bool:
    """Whether renaming `symbols` by `renamed` (others kept) keeps their order by name, all plain Symbols."""
    old = sorted(symbols, key=lambda s: s.name)
    new = [renamed.get(s, s) for s in old]
    if any(type(s) is not sympy.Symbol for s in old + new):
        return False
    return all(a.name < b.name for a, b in zip(new, new[1:]))
