"""Quick paths of the run-time programs' printing, each giving SymPy's own text for the cases it takes.

A folded step's program is about a thousand lines, most of them a number times a symbol (the random-speed
bicycle's: 608 of 1001 are 0.0000060966*q1), printed once per target with its symbols renamed to the target's
locals. Two things cost most of a millisecond a line in SymPy, and neither changes the text here:

- `PlainProducts`: the code printer's `_print_Mul` builds the product's negative for its precedence test (a
  new Mul, with its assumptions deduced), splits the sign into another new Mul and sorts the factors. For a
  Mul of plain Symbols times at most one number c (a finite non-zero Float, or an Integer), its result is
  fixed: "-" for c < 0 (then the absolute value, unless that is the Integer 1), the number, "*", the symbols
  by name joined by "*", each printed by the printer's own methods, none parenthesised (a non-negative number
  and a symbol bind tightest). The string printer's `_print_Add` tests each term's precedence, which for
  products, powers, symbols and numbers never asks for parentheses: the same loop without the test. Its
  order of the terms (Expr.as_ordered_terms, through a general decomposition of every term) is computed
  directly for a polynomial's terms: `ordered_polynomial_terms`.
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
        if not kwargs and _number_times_symbols(expr) and expr not in getattr(self, "math_macros", ()):
            number, symbols = (expr.args[0], expr.args[1:]) if expr.args[0].is_Number else (None, expr.args)
            factors = "*".join(self._print(symbol) for symbol in sorted(symbols, key=lambda s: s.name))
            if number is None:
                return factors
            if number.is_Float and float(number) < 0 or number.is_Integer and number < 0:
                # SymPy keeps the coefficient's absolute value unless it is exactly the Integer 1
                unit = number.is_Integer and number == -1
                return "-" + (factors if unit else self._print(-number) + "*" + factors)
            return self._print(number) + "*" + factors
        return super()._print_Mul(expr, **kwargs)

    def _print_Add(self, expr, order=None):
        # (decided on the arguments, which the ordered terms permute: SymPy's path orders them itself)
        if not all(isinstance(term, (sympy.Mul, sympy.Pow, sympy.Symbol, sympy.Number)) for term in expr.args):
            return super()._print_Add(expr, order)
        terms = self._as_ordered_terms(expr, order=order)
        # StrPrinter._print_Add without its precedence test, which is false for these terms (a product's
        # precedence is at least a sum's) and costs a product's negative each
        parts = []
        for term in terms:
            text = self._print(term)
            parts += ["-", text[1:]] if text.startswith("-") else ["+", text]
        sign = parts.pop(0)
        return ("" if sign == "+" else sign) + " ".join(parts)

    def _as_ordered_terms(self, expr, order=None):
        if (order or self.order) is None and expr.is_Add:
            ordered = ordered_polynomial_terms(expr)
            if ordered is not None:
                return ordered
        return super()._as_ordered_terms(expr, order)


def ordered_polynomial_terms(expr: sympy.Add):
    """expr.as_ordered_terms() (the printers' order of a sum's terms), for a sum of three or more terms
    c * x1^e1 * ... * xn^en (c a finite number, x plain Symbols, e positive integers), else None.

    Expr.as_ordered_terms sorts the terms by the key (exponents over the symbols sorted by name, negated;
    then the coefficient as a complex number, real part first) in a stable sort of the sum's arguments: the
    same here, without as_terms' general decomposition (two-term sums, which it treats specially, and
    anything else are SymPy's)."""
    if len(expr.args) < 3:
        return None
    decomposed = []
    for term in expr.args:
        if term.is_Number:
            coefficient, factors = term, ()
        elif term.is_Mul:
            coefficient, factors = (term.args[0], term.args[1:]) if term.args[0].is_Number else (1, term.args)
        else:
            coefficient, factors = 1, (term,)
        powers = {}
        for factor in factors:
            if type(factor) is sympy.Symbol:
                powers[factor] = 1
            elif factor.is_Pow and type(factor.base) is sympy.Symbol and factor.exp.is_Integer and factor.exp > 0:
                powers[factor.base] = int(factor.exp)
            else:
                return None
        value = complex(coefficient)
        if not (math.isfinite(value.real) and value.imag == 0.0):
            return None
        decomposed.append((term, value.real, powers))
    symbols = sorted({symbol for _, _, powers in decomposed for symbol in powers}, key=lambda s: s.name)
    keyed = [(tuple(-powers.get(symbol, 0) for symbol in symbols), real, term) for term, real, powers in decomposed]
    return [term for _, _, term in sorted(keyed, key=lambda item: item[:2])]


def _number_times_symbols(expr) -> bool:
    """A Mul of Symbols, times at most one leading number: a finite non-zero Float or an Integer."""
    args = expr.args
    number = args[0]
    if not all(type(symbol) is sympy.Symbol for symbol in args[1:]):
        return False
    if type(number) is sympy.Symbol:
        return True
    if number.is_Float:
        return len(args) > 1 and math.isfinite(float(number)) and float(number) != 0.0
    return number.is_Integer and len(args) > 1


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
