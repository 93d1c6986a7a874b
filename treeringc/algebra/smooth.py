"""Smooth functions of random states under an approximate closure: Taylor polynomials about the running mean.

tan(delta), exp(-x), sqrt(x), log, atan, tanh of a random state expression a(x) (a polynomial in non-angle
states, with constant coefficients) have no finite moment closure. With an approximate closure (`closure:`,
degree N = `taylor: N`, by default the order K) the lift writes

    f(a(x)) ~ sum_{k <= N} c_k (a(x) - a(mu))^k,    c_k = f^(k)(a(mu)) / k!,

expanded about the running mean mu = E[x] of the states a reads, then the polynomial system is closed as the
method says. Two kinds of ring generator carry the expansion (`LiftedSystem.smooth`, after the parameter
atoms): the mean generator of each lifted variable, which central coordinates identify with the basis's
mean entry (so a(mu + delta) - a(mu) cancels symbolically and the series is one in the deviations delta),
and one generator per coefficient c_k, a function of the current means: a *derived moment* (key
(SMOOTH_MARK, j)), computed from the means before each step by the IR's closure program as the log-normal
closure's are (treeringc/ir/closure.py), and read by the step's terms as one more factor.

The remainder is of order |a(x) - a(mu)|^(N+1) times f^(N+1) near a(mu): small when the spread is small
against the scale on which f bends (tan near pi/2, sqrt and log near 0 are where it fails). The truncation is
labelled beside the closure (`LiftedSystem.truncations`). Takes the call and the lift's symbols; gives the
polynomial, its coefficients and the label.

A random angle increment r of states alone is centred the same way (`SmoothExpander.centre`): cos(r(mu)) and
sin(r(mu)) are coefficients, and algebra/taylor.py truncates cos/sin of the deviation r - r(mu).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict, Tuple

import sympy

from ..errors import SpecError

Exponents = Tuple[int, ...]
SMOOTH_MARK = -3            # a derived key (SMOOTH_MARK, j): coefficient j (log-normal and gamma use -1, -2)
# the smooth functions of the expression language expanded about the mean (abs, min and max are not smooth)
SMOOTH_FUNCTIONS = (sympy.tan, sympy.atan, sympy.exp, sympy.log, sympy.tanh)


@dataclass(frozen=True)
class SmoothCoefficient:
    """c_k = f^(k)(a(mu)) / k! as an expression of the mean symbols (`mean_symbol(state)`) of the states `reads`
    (their names, each a lifted variable); `name` says it in labels and generated code."""

    value: sympy.Expr
    reads: Tuple[str, ...]
    name: str


def mean_symbol(state: str) -> sympy.Symbol:
    return sympy.Symbol(f"\0mean:{state}", real=True)


def smooth_key(j: int) -> Exponents:
    return (SMOOTH_MARK, j)


def is_smooth_key(factor: Exponents) -> bool:
    return len(factor) == 2 and factor[0] == SMOOTH_MARK


def is_smooth_call(expr: sympy.Expr) -> bool:
    """tan/atan/exp/log/tanh(...), or a power with an exponent that is no natural number (sqrt(x), x^1.5)."""
    if isinstance(expr, SMOOTH_FUNCTIONS):
        return True
    return bool(expr.is_Pow and not (expr.exp.is_Integer and expr.exp > 0))


def function_and_argument(call: sympy.Expr) -> Tuple[Callable[[sympy.Expr], sympy.Expr], sympy.Expr]:
    if call.is_Pow:
        return (lambda y: y ** call.exp), call.base
    return call.func, call.args[0]


def expansion(call: sympy.Expr, degree: int, states: Dict[sympy.Symbol, str], values: Dict[sympy.Symbol, sympy.Expr],
              show: Callable[[sympy.Expr], str]):
    """The Taylor polynomial of `call` about the running mean, as (terms [(coefficient value, name, power of the
    deviation)], the deviation a(x) - a(mu) over state and mean symbols). `states` maps the state symbols
    that the argument reads to their names; `values` the symbols of earlier coefficients (a nested call) to
    their values, so that a(mu) is a function of the means alone; `show` spells an expression for a label."""
    function, argument = function_and_argument(call)
    at_mean = argument.xreplace({s: mean_symbol(name) for s, name in states.items()})
    point = at_mean.xreplace(values)
    y = sympy.Dummy("y")
    shown_point = show(point)
    terms = []
    derivative = function(y)
    for k in range(degree + 1):
        value = derivative.subs(y, point) / sympy.factorial(k)
        if value != 0:
            name = _coefficient_name(call, k, shown_point, function, show)
            terms.append((value, name, k))
        derivative = sympy.diff(derivative, y)
    return terms, sympy.expand(argument - at_mean)


def _coefficient_name(call, k: int, point: str, function, show) -> str:
    """`tan(mean(delta))`, `tan'(mean(delta))`, `tan''(mean(delta))/2!`, `tan^(3)(mean(delta))/3!`."""
    head = f"[{show(function(sympy.Symbol('y')))}]" if call.is_Pow else type(call).__name__
    if k == 0:
        return f"{head}({point})" if not call.is_Pow else show(function(sympy.Symbol(point)))
    marks = "'" * k if k <= 2 else f"^({k})"
    return f"{head}{marks}({point})" + (f"/{k}!" if k > 1 else "")


def label(call_text: str, where: str, degree: int, deviation_text: str) -> str:
    return (f"{call_text} in {where}: Taylor about the running mean, degree {degree}, in the deviation "
            f"{deviation_text} (coefficients f^(k)(at the means)/k! computed from the means before each step; "
            f"remainder of order |deviation|^{degree + 1})")


def _unit(name: str, names: Tuple[str, ...]) -> Exponents:
    return tuple(1 if other == name else 0 for other in names)


def inputs_of(key: Exponents, coefficients: Tuple[SmoothCoefficient, ...], names: Tuple[str, ...]
              ) -> Tuple[Exponents, ...]:
    """The basis entries coefficient `key` reads: the means of its states (`names`: the lifted variables)."""
    return tuple(_unit(name, names) for name in coefficients[key[1]].reads)


def value_of(key: Exponents, coefficients: Tuple[SmoothCoefficient, ...], names: Tuple[str, ...],
             symbol: Callable[[Exponents], sympy.Expr]) -> sympy.Expr:
    """The coefficient's value over the symbols of its inputs (`symbol(exponents)`, the mean entries)."""
    coefficient = coefficients[key[1]]
    mapping = {mean_symbol(name): symbol(_unit(name, names)) for name in coefficient.reads}
    return coefficient.value.xreplace(mapping)


class SmoothExpander:
    """The lift's expansions of smooth calls of random states: `expand` rewrites an expression, `coefficients`
    and `symbols` are the coefficient generators met so far (the same coefficient once), `labels` the
    truncations. `states`: state name -> symbol of the non-angle states; `angles`, `random`: names."""

    def __init__(self, degree: int, states: Dict[str, sympy.Symbol], angles, random, show: Callable[[sympy.Expr], str]):
        self.degree = degree
        self.states = states
        self.angles = frozenset(angles)
        self.random = frozenset(random)
        self._show = show
        self.coefficients = []
        self.symbols = []
        self._index: Dict[str, int] = {}
        self.values: Dict[sympy.Symbol, sympy.Expr] = {}
        self.display: Dict[sympy.Symbol, sympy.Symbol] = {mean_symbol(name): sympy.Symbol(f"mean({name})")
                                                          for name in states}
        self.labels = []

    def reads(self, expr: sympy.Expr) -> bool:
        """Whether `expr` holds an expansion's coefficient or mean (the random part of an angle's increment)."""
        return any(s in self.values or s in self.display for s in expr.free_symbols)

    def centres(self, increment: sympy.Expr) -> bool:
        """Whether a random angle increment can be expanded about its running mean: it reads states (and
        expansions' coefficients) only, so that r(mu) is a function of the moments alone (an input's would need
        the step's inputs, which the closure program does not read: such an increment is expanded about 0)."""
        return all(s.name in self.states or s in self.display for s in increment.free_symbols)

    def centre(self, increment: sympy.Expr):
        """(cos(r(mu)), sin(r(mu)) as coefficient generators, the deviation r - r(mu) over state and mean symbols,
        r(mu) as the label shows it): cos(r) = cos(r(mu)) cos(r - r(mu)) - sin(r(mu)) sin(r - r(mu))."""
        at_mean = increment.xreplace({symbol: mean_symbol(name) for name, symbol in self.states.items()})
        point = at_mean.xreplace(self.values)
        shown = self.show(point)
        return (self._symbol(sympy.cos(point), f"cos({shown})"), self._symbol(sympy.sin(point), f"sin({shown})"),
                sympy.expand(increment - at_mean), shown)

    def show(self, expr: sympy.Expr) -> str:
        return self._show(expr.xreplace(self.display))

    def expand(self, expr: sympy.Expr, located, where: str) -> sympy.Expr:
        if expr.is_Atom:
            return expr
        args = tuple(self.expand(a, located, where) for a in expr.args)
        if args != expr.args:
            expr = expr.func(*args)
        if not is_smooth_call(expr):
            return expr
        _, argument = function_and_argument(expr)
        random = sorted(s.name for s in argument.free_symbols if s.name in self.random)
        if not random:
            return expr
        self._check(expr, argument, random, located)
        read = {self.states[name]: name for name in random}
        terms, deviation = expansion(expr, self.degree, read, self.values, self.show)
        self.labels.append(label(self.show(expr), where, self.degree, self.show(deviation)))
        polynomial = sympy.Integer(0)
        for value, name, power in terms:
            polynomial += self._symbol(value, name) * deviation ** power
        return sympy.expand(polynomial)

    def _symbol(self, value: sympy.Expr, name: str) -> sympy.Symbol:
        key = sympy.srepr(value)
        if key not in self._index:
            reads = sorted({s.name[len("\0mean:"):] for s in value.free_symbols if s.name.startswith("\0mean:")})
            self._index[key] = len(self.coefficients)
            self.coefficients.append(SmoothCoefficient(value, tuple(reads), name))
            symbol = sympy.Symbol(f"\0c{len(self.symbols)}", real=True)
            self.symbols.append(symbol)
            self.values[symbol] = value
            self.display[symbol] = sympy.Symbol(name)
        return self.symbols[self._index[key]]

    def _check(self, call, argument, random, located) -> None:
        shown = self.show(call)
        for name in random:
            if name not in self.states and name not in self.angles:
                raise SpecError(located.location, f"{shown} reads the disturbance '{name}': the expansion about the "
                                "running mean applies to functions of states", "keep a disturbance polynomial, or "
                                "inside cos/sin with a run-time frequency")
            if name in self.angles:
                raise SpecError(located.location, f"{shown} reads the angle '{name}', which is lifted to its cos "
                                "and sin", f"write it through cos({name}) and sin({name})")
        other = sorted(s.name for s in argument.free_symbols if s.name not in self.random
                       and s not in self.display)     # an inner expansion's coefficients and means are no inputs
        if other:
            raise SpecError(located.location, f"{shown} reads '{other[0]}' beside random states: the expansion about "
                            "the running mean computes its coefficients from the moments alone",
                            "give the argument random states and constants only (tan(delta), exp(-x/2)), and "
                            "multiply by run-time coefficients outside the call")
