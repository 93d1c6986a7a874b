"""The spec's expression language: a small grammar of our own, turned into SymPy objects.

Spec text never reaches `eval`, `sympify` or `parse_expr`. The grammar is

    expr    := term (('+' | '-') term)*
    term    := factor (('*' | '/') factor)*
    factor  := ('+' | '-') factor | power
    power   := primary (('^' | '**') factor)?
    primary := NUMBER | NAME | ('cos' | 'sin') '(' expr ')' | '(' expr ')'

Numbers are decimal literals read exactly (`0.1` is 1/10); `pi` is the only predefined name.
"""
from __future__ import annotations

import keyword
import re
from dataclasses import dataclass
from typing import List, Mapping, Optional, Tuple

import sympy

from .errors import SpecError
from .yamltree import Scalar


@dataclass(frozen=True)
class Limits:
    max_exponent: int = 64
    max_length: int = 10_000
    max_depth: int = 64
    max_nodes: int = 10_000


DEFAULT_LIMITS = Limits()
FUNCTIONS = {"cos": sympy.cos, "sin": sympy.sin}
PREDEFINED = {"pi": sympy.pi}
_DOUBLE_MAX = sympy.Float("1.7976931348623157e308", 30)
_DOUBLE_MIN = sympy.Float("2.2250738585072014e-308", 30)

_TOKEN = re.compile(
    r"(?P<space>\s+)"
    r"|(?P<number>(?:\d[\d_]*(?:\.[\d_]*)?|\.\d[\d_]*)(?:[eE][+-]?[\d_]*)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/^(),])"
)
_NUMBER = re.compile(r"(?P<int>\d*)(?:\.(?P<frac>\d*))?(?:[eE](?P<exp>[+-]?\d+))?$")
_EXPLAIN_CHAR = {
    ".": "attribute access is not allowed in expressions",
    "[": "subscripts and lists are not allowed in expressions",
    "]": "subscripts and lists are not allowed in expressions",
    "{": "sets and dictionaries are not allowed in expressions",
    "'": "strings are not allowed in expressions",
    '"': "strings are not allowed in expressions",
    "=": "assignments and comparisons are not allowed in expressions",
    "<": "comparisons are not allowed in expressions",
    ">": "comparisons are not allowed in expressions",
    ":": "':' is not allowed in expressions (YAML 1.1 sexagesimal numbers are not numbers here)",
    "%": "'%' is not allowed in expressions",
    "@": "'@' is not allowed in expressions",
    "|": "'|' is not allowed in expressions",
    "&": "'&' is not allowed in expressions",
    "~": "'~' is not allowed in expressions",
}


@dataclass(frozen=True)
class _Token:
    kind: str
    text: str
    offset: int


def _tokenize(scalar: Scalar) -> List[_Token]:
    text, pos, tokens = scalar.value, 0, []
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            char = text[pos]
            message = _EXPLAIN_CHAR.get(char, f"unexpected character {char!r} in expression")
            raise SpecError(scalar.at(pos), message)
        if match.lastgroup != "space":
            tokens.append(_Token(match.lastgroup, match.group(), pos))
        pos = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


def parse_number_literal(text: str, scalar: Scalar, offset: int) -> sympy.Rational:
    """An exact rational from a decimal literal; the formats YAML 1.1 would misread are errors."""
    where = scalar.at(offset)
    if "_" in text:
        raise SpecError(where, f"digit separators are not allowed in numbers ('{text}')")
    match = _NUMBER.match(text)
    if match is None or not (match.group("int") or match.group("frac")):
        raise SpecError(where, f"malformed number '{text}'")
    whole = match.group("int") or ""
    if len(whole) > 1 and whole[0] == "0" and match.group("frac") is None and match.group("exp") is None:
        raise SpecError(where, f"a number may not start with 0 ('{text}'): octal is not supported",
                        f"write {whole.lstrip('0') or '0'}")
    exponent = int(match.group("exp") or 0)
    digits = whole + (match.group("frac") or "")
    exponent -= len(match.group("frac") or "")
    mantissa = int(digits or "0")
    if mantissa and abs(exponent + len(str(mantissa))) > 330:
        raise SpecError(where, f"number '{text}' is outside the range of a double")
    value = sympy.Integer(mantissa) * sympy.Integer(10) ** exponent
    if value and not (_DOUBLE_MIN <= abs(value) <= _DOUBLE_MAX):
        raise SpecError(where, f"number '{text}' is outside the range of a double")
    return value


class _Parser:
    def __init__(self, scalar: Scalar, env: Mapping[str, sympy.Expr], limits: Limits, what: str):
        self.scalar, self.env, self.limits, self.what = scalar, env, limits, what
        self.tokens = _tokenize(scalar)
        self.index = 0
        self.depth = 0
        self.nodes = 0

    # token helpers
    def peek(self) -> _Token:
        return self.tokens[self.index]

    def take(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def error(self, token: _Token, message: str, hint: Optional[str] = None) -> SpecError:
        return SpecError(self.scalar.at(token.offset), message, hint)

    def count(self, token: _Token) -> None:
        self.nodes += 1
        if self.nodes > self.limits.max_nodes:
            raise self.error(token, f"expression has more than {self.limits.max_nodes} nodes")

    def descend(self, token: _Token) -> None:
        self.depth += 1
        if self.depth > self.limits.max_depth:
            raise self.error(token, f"expression nests deeper than {self.limits.max_depth} levels")

    # grammar
    def parse(self) -> sympy.Expr:
        if len(self.scalar.value) > self.limits.max_length:
            raise SpecError(self.scalar.location,
                            f"expression is longer than {self.limits.max_length} characters")
        if self.peek().kind == "end":
            raise self.error(self.peek(), f"empty {self.what}")
        value = self.expr()
        token = self.peek()
        if token.kind != "end":
            raise self.error(token, f"unexpected '{token.text}' in {self.what}",
                             "operators are + - * / ^ (or **); multiplication needs an explicit '*'")
        return value

    def expr(self) -> sympy.Expr:
        value = self.term()
        while self.peek().text in ("+", "-"):
            op = self.take()
            self.count(op)
            right = self.term()
            value = value + right if op.text == "+" else value - right
        return value

    def term(self) -> sympy.Expr:
        value = self.factor()
        while self.peek().text in ("*", "/"):
            op = self.take()
            self.count(op)
            start = self.peek()
            right = self.factor()
            if op.text == "*":
                value = value * right
                continue
            if right.free_symbols:
                raise self.error(start, "division is only allowed by numbers or constants",
                                 f"'{_text(right)}' depends on a state, input or disturbance")
            if right == 0:
                raise self.error(start, "division by zero")
            value = value / right
        return value

    def factor(self) -> sympy.Expr:
        token = self.peek()
        if token.text in ("+", "-"):
            self.take()
            self.count(token)
            self.descend(token)
            operand = self.factor()
            self.depth -= 1
            return -operand if token.text == "-" else operand
        return self.power()

    def power(self) -> sympy.Expr:
        base = self.primary()
        if self.peek().text not in ("^", "**"):
            return base
        op = self.take()
        self.count(op)
        start = self.peek()
        self.descend(op)
        exponent = self.factor()
        self.depth -= 1
        if exponent.free_symbols or not exponent.is_Integer:
            raise self.error(start, f"exponents must be non-negative integers, not '{_text(exponent)}'")
        if exponent < 0:
            raise self.error(start, f"negative exponent {exponent} is not allowed")
        if exponent > self.limits.max_exponent:
            raise self.error(start, f"exponent {_text(exponent)} is larger than the limit of {self.limits.max_exponent}",
                             "raise it with --max-exponent")
        return base ** exponent

    def primary(self) -> sympy.Expr:
        token = self.take()
        self.count(token)
        if token.kind == "number":
            return parse_number_literal(token.text, self.scalar, token.offset)
        if token.text == "(":
            self.descend(token)
            value = self.expr()
            self.depth -= 1
            self.expect(")", token)
            return value
        if token.kind == "name":
            if self.peek().text == "(":
                return self.call(token)
            return self.name(token)
        if token.kind == "end":
            raise self.error(token, f"{self.what} ends too early")
        raise self.error(token, f"unexpected '{token.text}' in {self.what}")

    def call(self, name: _Token) -> sympy.Expr:
        if name.text not in FUNCTIONS:
            raise self.error(name, f"call of '{name.text}' is not allowed: the only functions are cos and sin")
        open_paren = self.take()
        self.descend(open_paren)
        argument = self.expr()
        self.depth -= 1
        if self.peek().text == ",":
            raise self.error(self.peek(), f"{name.text} takes exactly one argument")
        self.expect(")", open_paren)
        return FUNCTIONS[name.text](argument)

    def name(self, token: _Token) -> sympy.Expr:
        text = token.text
        if text in self.env:
            return self.env[text]
        if text in PREDEFINED:
            return PREDEFINED[text]
        if keyword.iskeyword(text):
            raise self.error(token, f"Python keyword '{text}' is not allowed in expressions")
        if text in FUNCTIONS:
            raise self.error(token, f"'{text}' is a function: write {text}(...)")
        declared = ", ".join(sorted(self.env)) or "none"
        raise self.error(token, f"undeclared name '{text}'", f"declared names: {declared}")

    def expect(self, text: str, opener: _Token) -> None:
        token = self.peek()
        if token.text != text:
            raise self.error(token, f"expected '{text}' to close the '{opener.text}' at column "
                                    f"{self.scalar.at(opener.offset).col}")
        self.take()


def _text(expr: sympy.Expr) -> str:
    return str(expr).replace("**", "^")


def parse_expression(scalar: Scalar, env: Mapping[str, sympy.Expr], limits: Limits = DEFAULT_LIMITS,
                     what: str = "expression") -> sympy.Expr:
    """Parse spec text into a SymPy expression over the symbols in `env`."""
    return _Parser(scalar, env, limits, what).parse()


def parse_number(scalar: Scalar, constants: Mapping[str, sympy.Expr], limits: Limits = DEFAULT_LIMITS,
                 what: str = "number") -> sympy.Expr:
    """A numeric field: an expression of literals, `pi` and constants, exact."""
    value = parse_expression(scalar, constants, limits, what)
    if value.free_symbols:
        raise SpecError(scalar.location, f"{what} must be a number, not '{_text(value)}'")
    if not value.is_real:
        raise SpecError(scalar.location, f"{what} must be a real number")
    if abs(float(value)) > float(_DOUBLE_MAX):
        raise SpecError(scalar.location, f"{what} is outside the range of a double")
    return value


def monomial_factors(expr: sympy.Expr) -> Optional[Tuple[Tuple[sympy.Expr, int], ...]]:
    """(base, exponent) pairs of a product of powers with coefficient 1, or None if `expr` is not one."""
    factors = []
    for factor in sympy.Mul.make_args(expr):
        base, exponent = factor.as_base_exp()
        if not exponent.is_Integer or exponent <= 0 or base.is_Number:
            return None
        factors.append((base, int(exponent)))
    return tuple(factors)
