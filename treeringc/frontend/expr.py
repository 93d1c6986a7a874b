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
import math
import re
import sys
from functools import lru_cache
from dataclasses import dataclass, field, replace
from typing import FrozenSet, List, Mapping, Optional, Tuple

import sympy

from ..errors import SpecError, did_you_mean
from ..options import DEFAULT_LIMITS, Limits, limit_flag, raise_hint  # noqa: F401 - Limits re-exported
from .yamltree import Scalar


FUNCTIONS = {"cos": sympy.cos, "sin": sympy.sin}
# Smooth functions of run-time coefficients (issue 24): allowed on expressions of inputs, parameters and
# constants alone, which are known numbers when the step runs; on states and disturbances they would need
# moments of tan(theta) or sqrt(w), which have no finite closure. name -> (SymPy function, arity)
RUNTIME_FUNCTIONS = {
    "tan": (sympy.tan, 1), "atan": (sympy.atan, 1), "atan2": (sympy.atan2, 2), "exp": (sympy.exp, 1),
    "log": (sympy.log, 1), "sqrt": (sympy.sqrt, 1), "tanh": (sympy.tanh, 1), "abs": (sympy.Abs, 1),
    "min": (sympy.Min, 2), "max": (sympy.Max, 2),
}
# the run-time functions an approximate closure expands about the running mean when they read states
EXPANDED_FUNCTIONS = ("tan", "atan", "exp", "log", "sqrt", "tanh")
PREDEFINED = {"pi": sympy.pi}
_DOUBLE_MAX = sympy.Float("1.7976931348623157e308", 30)
_DOUBLE_MAX_INT = int(sys.float_info.max)   # the largest double, exactly
_DOUBLE_MIN = sympy.Float("2.2250738585072014e-308", 30)

_TOKEN = re.compile(
    r"(?P<space>\s+)"
    r"|(?P<number>(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)(?:[eE][+-]?[0-9_]*)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/^(),])"
)
_NON_FINITE = re.compile(r"\.(?:nan|inf)(?![A-Za-z0-9_])", re.IGNORECASE)
_STRING_PREFIX = re.compile(r"[A-Za-z]{1,2}\Z")
# ASCII digits only: \d would read fullwidth and Arabic-Indic digits (and int() would accept them too)
_NUMBER = re.compile(r"(?P<int>[0-9]*)(?:\.(?P<frac>[0-9]*))?(?:[eE](?P<exp>[+-]?[0-9]+))?\Z")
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


class Parameter(sympy.Symbol):
    """A run-time parameter of the spec (`parameters:`): a real symbol that stays symbolic through the
    compiler and is evaluated in the generated code. Wherever a constant may appear, a parameter may."""

    def __new__(cls, name: str):
        return super().__new__(cls, name, real=True)


def is_parametric(expr) -> bool:
    """Whether `expr` depends on a run-time parameter."""
    return isinstance(expr, sympy.Basic) and any(isinstance(s, Parameter) for s in expr.free_symbols)


def parameters_of(expr) -> Tuple[str, ...]:
    """Names of the parameters `expr` depends on, sorted."""
    if not isinstance(expr, sympy.Basic):
        return ()
    return tuple(sorted(s.name for s in expr.free_symbols if isinstance(s, Parameter)))


@dataclass(frozen=True)
class _Token:
    kind: str
    text: str
    offset: int


@dataclass(frozen=True)
class _BadToken(_Token):
    """A character outside the grammar; reported only when the parser reaches it, so that an earlier
    problem (a Python keyword, a call of an unknown function) is named first."""

    message: str = ""


def _tokenize(scalar: Scalar) -> List[_Token]:
    text, pos, tokens = scalar.value, 0, []
    while pos < len(text):
        non_finite = _NON_FINITE.match(text, pos)
        if non_finite:
            tokens.append(_BadToken("bad", non_finite.group(), pos,
                                    f"'{non_finite.group()}' is not a number here: NaN and infinity are not "
                                    f"allowed in a spec"))
            break
        match = _TOKEN.match(text, pos)
        if match is None:
            char = text[pos]
            message = _EXPLAIN_CHAR.get(char, f"unexpected character {char!r} in expression")
            if char.isdigit() or char.isnumeric():
                message = (f"'{char}' (U+{ord(char):04X}) is not an ASCII digit: only 0-9 are read as numbers")
            previous = tokens[-1] if tokens else None
            if (char in "'\"" and previous is not None and previous.kind == "name"
                    and previous.offset + len(previous.text) == pos and _STRING_PREFIX.match(previous.text)):
                # f'...', b"...", rb'...': name the whole prefixed string literal
                tokens[-1] = _BadToken("bad", previous.text + char, previous.offset,
                                       f"prefixed strings such as {previous.text}{char}...{char} are not allowed in expressions")
            else:
                tokens.append(_BadToken("bad", char, pos, message))
            break
        if match.lastgroup != "space":
            tokens.append(_Token(match.lastgroup, match.group(), pos))
        pos = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


def _short(text: str, width: int = 24) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def parse_number_literal(text: str, scalar: Scalar, offset: int,
                         limits: Limits = DEFAULT_LIMITS) -> sympy.Rational:
    """An exact rational from a decimal literal; the formats YAML 1.1 would misread are errors."""
    where = scalar.at(offset)
    if "_" in text:
        raise SpecError(where, f"digit separators are not allowed in numbers ('{_short(text)}')",
                        f"write {_short(text.replace('_', ''))}")
    match = _NUMBER.match(text)
    if match is None or not (match.group("int") or match.group("frac")):
        raise SpecError(where, f"malformed number '{_short(text)}'")
    significant = ((match.group("int") or "") + (match.group("frac") or "")).lstrip("0")
    if len(significant) > limits.max_digits or len(match.group("exp") or "") > 6:
        raise SpecError(where, f"number '{_short(text)}' has more than {limits.max_digits} significant digits "
                               f"or an exponent outside the range of a double", raise_hint("max_digits"))
    whole = match.group("int") or ""
    if len(whole) > 1 and whole[0] == "0" and match.group("frac") is None and match.group("exp") is None:
        raise SpecError(where, f"a number may not start with 0 ('{text}'): octal is not supported",
                        f"write {whole.lstrip('0') or '0'}")
    exponent = int(match.group("exp") or 0)
    digits = whole + (match.group("frac") or "")
    exponent -= len(match.group("frac") or "")
    mantissa = int(digits or "0")
    if mantissa and abs(exponent + len(str(mantissa))) > 330:
        raise SpecError(where, f"number '{_short(text)}' is outside the range of a double")
    value = sympy.Integer(mantissa) * sympy.Integer(10) ** exponent
    if value and not (_DOUBLE_MIN <= abs(value) <= _DOUBLE_MAX):
        raise SpecError(where, f"number '{_short(text)}' is outside the range of a double",
                        "doubles reach from about 2.2e-308 to 1.8e308 in magnitude")
    return value


class _Parser:
    def __init__(self, scalar: Scalar, env: Mapping[str, sympy.Expr], limits: Limits, what: str,
                 scope: "Scope"):
        self.scalar, self.env, self.limits, self.what, self.scope = scalar, env, limits, what, scope
        self.tokens = _tokenize(scalar)
        self.index = 0
        self.depth = 0
        self.nodes = 0

    # token helpers
    def peek(self) -> _Token:
        token = self.tokens[self.index]
        if isinstance(token, _BadToken):
            raise self.error(token, token.message)
        return token

    def take(self) -> _Token:
        token = self.peek()
        self.index += 1
        return token

    def error(self, token: _Token, message: str, hint: Optional[str] = None) -> SpecError:
        return SpecError(self.scalar.at(token.offset), message, hint)

    def count(self, token: _Token) -> None:
        self.nodes += 1
        if self.nodes > self.limits.max_nodes:
            raise self.error(token, f"expression has more than {self.limits.max_nodes} nodes", raise_hint("max_nodes"))

    def descend(self, token: _Token) -> None:
        self.depth += 1
        if self.depth > self.limits.max_depth:
            raise self.error(token, f"expression nests deeper than {self.limits.max_depth} levels",
                             raise_hint("max_depth"))

    # grammar
    def parse(self) -> sympy.Expr:
        if len(self.scalar.value) > self.limits.max_length:
            raise SpecError(self.scalar.location,
                            f"expression is longer than {self.limits.max_length} characters", raise_hint("max_length"))
        if self.peek().kind == "end":
            raise self.error(self.peek(), f"empty {self.what}")
        try:
            return self.parse_checked()
        except RecursionError:
            # only with a max_depth raised far past the default: Python's stack ends before the limit
            raise SpecError(self.scalar.location, f"{self.what} nests too deeply to parse",
                            f"lower {limit_flag('max_depth')} (now {self.limits.max_depth})") from None

    def parse_checked(self) -> sympy.Expr:
        value = self.expr()
        token = self.peek()
        if token.kind != "end":
            raise self.error(token, f"unexpected '{token.text}' in {self.what}",
                             "operators are + - * / ^ (or **); multiplication needs an explicit '*'")
        terms = estimated_terms(value, self.limits.max_terms, self.scope.states)
        if terms > self.limits.max_terms:
            raise SpecError(self.scalar.location,
                            f"{self.what} would expand to more than {self.limits.max_terms} terms",
                            "split the model into smaller updates or lower its powers, or " + raise_hint("max_terms"))
        return value

    def expr(self) -> sympy.Expr:
        value = self.term()
        while (op := self.operator(("+", "-"))) is not None:
            right = self.term()
            value = value + right if op.text == "+" else value - right
            self.check_exact(value, op)
        return value

    def term(self) -> sympy.Expr:
        value = self.factor()
        while (op := self.operator(("*", "/"))) is not None:
            start = self.peek()
            right = self.factor()
            if op.text == "/":
                self.check_divisor(right, start)
            value = value * right if op.text == "*" else value / right
            self.check_exact(value, op)
        return value

    def operator(self, operators) -> Optional[_Token]:
        """The next token, taken and counted, if it is one of the binary `operators`; otherwise None.
        (The loops of expr and term call it rather than a shared loop: one more frame per nesting level
        would bring Python's recursion limit closer.)"""
        if self.peek().text not in operators:
            return None
        op = self.take()
        self.count(op)
        return op

    def check_divisor(self, right: sympy.Expr, start: _Token) -> None:
        if not self.scope.is_runtime(right):
            raise self.error(start, "division is only allowed by run-time coefficients (numbers, constants, "
                             "parameters, inputs)", f"'{_text(right)}' depends on a state or disturbance")
        if right == 0 or (not right.free_symbols and decide_sign(right) == 0):
            raise self.error(start, "division by zero")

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
        if (base.free_symbols and self.scope.is_runtime(base) and self.scope.is_runtime(exponent)
                and not (exponent.is_Integer and exponent >= 0)):
            # a real power of a run-time coefficient (u^1.5, 1/u): a number when the step runs
            if exponent.is_number and abs(exponent) > self.limits.max_exponent:
                raise self.error(start, f"exponent {_short(_text(exponent))} is larger than the limit of "
                                        f"{self.limits.max_exponent}", raise_hint("max_exponent"))
            return base ** exponent
        if is_parametric(exponent):
            raise self.error(start, f"exponents must be non-negative integers, not '{_text(exponent)}'",
                             "a parameter is a run-time value and cannot be an exponent (the moment basis "
                             "depends on the powers)")
        if exponent.free_symbols or not exponent.is_Integer:
            raise self.error(start, f"exponents must be non-negative integers, not '{_text(exponent)}'")
        if exponent < 0:
            raise self.error(start, f"negative exponent {exponent} is not allowed")
        if exponent > self.limits.max_exponent:
            raise self.error(start, f"exponent {_short(_text(exponent))} is larger than the limit of "
                                    f"{self.limits.max_exponent}", raise_hint("max_exponent"))
        if base.is_Rational:
            self.check_constant_power(base, int(exponent), op)
        value = base ** exponent
        # (x^64)^64 is x^4096: the limit holds for the combined exponent too
        for factor in sympy.Mul.make_args(value):
            combined = factor.as_base_exp()[1]
            if combined.is_Integer and combined > self.limits.max_exponent:
                raise self.error(op, f"exponent {combined} (nested powers multiply) is larger than the limit of "
                                     f"{self.limits.max_exponent}", raise_hint("max_exponent"))
        return value

    def check_exact(self, value: sympy.Expr, op: _Token) -> None:
        """Every exact rational stays within max_constant_bits, however it was built: constants that
        multiply each other (c1: c0*c0, c2: c1*c1, ...) double their size each time."""
        if value.is_Rational and _bits(value) > self.limits.max_constant_bits:
            raise self.error(op, f"the exact number would need more than {self.limits.max_constant_bits} bits",
                             "constants built from constants add up their sizes; round a constant to a "
                             "decimal literal, or " + raise_hint("max_constant_bits"))

    def check_constant_power(self, base: sympy.Rational, exponent: int, op: _Token) -> None:
        """Refuse exact constants too large to compute quickly, or outside the range of a double."""
        p, q = abs(int(base.p)), int(base.q)
        if p == 0 or exponent == 0:
            return
        if (p.bit_length() + q.bit_length()) * exponent > self.limits.max_constant_bits:
            raise self.error(op, f"the constant power would need more than {self.limits.max_constant_bits} bits "
                                 f"exactly, far outside the range of a double", raise_hint("max_constant_bits"))
        log2 = exponent * (math.log2(p) - math.log2(q))
        if not -1074 <= log2 <= 1024:
            raise self.error(op, "the constant power is outside the range of a double")

    def primary(self) -> sympy.Expr:
        token = self.take()
        self.count(token)
        if token.kind == "number":
            return parse_number_literal(token.text, self.scalar, token.offset, self.limits)
        if token.text == "(":
            self.descend(token)
            value = self.expr()
            self.depth -= 1
            self.expect(")", token)
            return value
        if token.kind == "name":
            # a declared name may be a Python keyword (a rate `lambda`): names are only ever strings downstream
            if keyword.iskeyword(token.text) and token.text not in self.env and token.text not in self.scope.other_kinds:
                raise self.error(token, f"Python keyword '{token.text}' is not allowed in expressions",
                                 "lambdas, comprehensions and conditionals are not part of the grammar")
            if self.peek().text == "(":
                return self.call(token)
            return self.name(token)
        if token.kind == "end":
            raise self.error(token, f"{self.what} ends too early", "expected a number, a name or '('")
        raise self.error(token, f"unexpected '{token.text}' in {self.what}", "expected a number, a name or '('")

    def call(self, name: _Token) -> sympy.Expr:
        if name.text not in FUNCTIONS and name.text not in RUNTIME_FUNCTIONS:
            raise self.error(name, f"call of '{_short(name.text)}' is not allowed: the functions are cos and sin, "
                                   f"and {', '.join(RUNTIME_FUNCTIONS)} of run-time coefficients")
        function, arity = RUNTIME_FUNCTIONS.get(name.text, (FUNCTIONS.get(name.text), 1))
        open_paren = self.take()
        self.descend(open_paren)
        arguments = [(self.peek(), self.expr())]
        while self.peek().text == "," and len(arguments) < arity:
            self.take()
            arguments.append((self.peek(), self.expr()))
        self.depth -= 1
        if self.peek().text == "," or len(arguments) != arity:
            raise self.error(self.peek(), f"{name.text} takes exactly {'one argument' if arity == 1 else f'{arity} arguments'}")
        self.expect(")", open_paren)
        if name.text in RUNTIME_FUNCTIONS:
            for _, argument in arguments:
                self.check_runtime(name.text, argument, name)
        return function(*(argument for _, argument in arguments))

    def check_runtime(self, function: str, argument: sympy.Expr, start: _Token) -> None:
        """`function` of anything but a run-time coefficient is refused, with what would work."""
        random = sorted(s.name for s in argument.free_symbols
                        if not isinstance(s, Parameter) and s.name not in self.scope.runtime)
        if not random:
            return
        states = self.scope.states or frozenset()
        if self.scope.expands and function in EXPANDED_FUNCTIONS and all(name in states for name in random):
            return      # an approximate closure expands it about the running mean (algebra/smooth.py)
        raise self.error(start, f"{function}({_text(argument)}) depends on '{random[0]}', which is random: "
                                f"{function} applies only to run-time coefficients (inputs, parameters, constants)",
                         "the moments of a smooth function of a random state or disturbance have no finite "
                         "closure; make the quantity an input (a commanded steering angle, a measured speed), or "
                         "keep the random part inside cos/sin, or polynomial, or opt in to an approximate closure "
                         "(`closure: {method: normal, order: 4}`, discrete time), which expands "
                         f"{', '.join(EXPANDED_FUNCTIONS)} of states as Taylor polynomials about the running mean")

    def name(self, token: _Token) -> sympy.Expr:
        text = token.text
        if text in self.env:
            return self.env[text]
        if text in PREDEFINED:
            return PREDEFINED[text]
        if text in FUNCTIONS:
            raise self.error(token, f"'{text}' is a function: write {text}(...)")
        kind = self.scope.other_kinds.get(text)
        if kind is not None:
            raise self.error(token, f"'{text}' is {kind}, but {self.what} may only use {self.scope.label}")
        declared = ", ".join(sorted(self.env)) or "none"
        hint = f"{self.scope.label}: {declared}"
        suggestion = did_you_mean(text, list(self.env) + list(self.scope.other_kinds))
        if suggestion:
            hint = f"{suggestion} ({hint})"
        if text.lower() in ("nan", "inf", "infinity"):
            hint = "NaN and infinity are not allowed in a spec"
        raise self.error(token, f"undeclared name '{_short(text)}' in {self.what}", hint)

    def expect(self, text: str, opener: _Token) -> None:
        token = self.peek()
        if token.text != text:
            raise self.error(token, f"expected '{text}' to close the '{opener.text}' at column "
                                    f"{self.scalar.at(opener.offset).col}")
        self.take()


def _bits(value: sympy.Rational) -> int:
    return abs(int(value.p)).bit_length() + int(value.q).bit_length()


def _text(expr: sympy.Expr) -> str:
    return str(expr).replace("**", "^")


@dataclass(frozen=True)
class Scope:
    """How to explain a name that is not in the environment: what the environment holds (`label`) and the
    kinds of declared names that are out of scope here (a disturbance in a moment, a state in a law)."""

    label: str = "declared names"
    other_kinds: Mapping[str, str] = field(default_factory=dict)
    # names whose values are known when the step runs (inputs; parameters are known by their symbols' class),
    # and the states (whose integer multiples inside cos/sin expand into many terms)
    runtime: FrozenSet[str] = frozenset()
    states: Optional[FrozenSet[str]] = None
    # an approximate closure is on (discrete time): smooth functions of states are expanded, not refused
    expands: bool = False

    def is_runtime(self, expr: sympy.Expr) -> bool:
        """Whether `expr` is a run-time coefficient: an expression of inputs, parameters and constants."""
        return all(isinstance(s, Parameter) or s.name in self.runtime for s in expr.free_symbols)


def parse_expression(scalar: Scalar, env: Mapping[str, sympy.Expr], limits: Limits = DEFAULT_LIMITS,
                     what: str = "expression", scope: Scope = Scope()) -> sympy.Expr:
    """Parse spec text into a SymPy expression over the symbols in `env`."""
    return _Parser(scalar, env, limits, what, scope).parse()


def parse_condition(scalar: Scalar, env: Mapping[str, sympy.Expr], limits: Limits = DEFAULT_LIMITS,
                    what: str = "condition", scope: Scope = Scope()) -> Tuple[sympy.Expr, str, sympy.Expr]:
    """`LEFT > RIGHT` or `LEFT < RIGHT` as (left, operator, right); each side is an expression of the grammar,
    and errors point into the side they are in."""
    text = scalar.value
    positions = [i for i, ch in enumerate(text) if ch in "<>"]
    if not positions:
        raise SpecError(scalar.location, f"{what} must be a comparison 'EXPR > 0' or 'EXPR < 0'",
                        "write the condition under which the constraint is violated, e.g. 'r^2 - x^2 - y^2 > 0'")
    if len(positions) > 1:
        raise SpecError(scalar.at(positions[1]), f"{what} may compare only once ('<' or '>' appears twice)")
    cut = positions[0]
    operator = text[cut]
    if text[cut + 1:cut + 2] == "=":
        raise SpecError(scalar.at(cut), f"'{operator}=' in {what}: write '{operator}'",
                        "for the moment bounds of a constraint, '>=' and '>' are the same event up to P(g = 0)")

    def side(start: int, end: int, label: str) -> sympy.Expr:
        columns = scalar.columns[start:end] if scalar.columns else None
        part = replace(scalar, value=text[start:end], location=scalar.at(start), columns=columns)
        if not part.value.strip():
            raise SpecError(part.location, f"{what} has nothing on the {label} of '{operator}'")
        return parse_expression(part, env, limits, f"{label} side of {what}", scope)

    return side(0, cut, "left"), operator, side(cut + 1, len(text), "right")


def parse_number(scalar: Scalar, constants: Mapping[str, sympy.Expr], limits: Limits = DEFAULT_LIMITS,
                 what: str = "number", scope: Scope = Scope("numbers, pi and the declared constants")) -> sympy.Expr:
    """A numeric field: an expression of literals, `pi` and constants, exact."""
    value = parse_expression(scalar, constants, limits, what, scope)
    if value.free_symbols and all(isinstance(s, Parameter) for s in value.free_symbols):
        return value   # a run-time value: checked at run time (and at its default by the loader)
    if value.free_symbols:
        raise SpecError(scalar.location, f"{what} must be a number, not '{_text(value)}'")
    if value.is_Rational:
        # exact integer comparison: float() of a rational of thousands of bits is slow
        if abs(int(value.p)) > _DOUBLE_MAX_INT * int(value.q):
            raise SpecError(scalar.location, f"{what} is outside the range of a double")
        return value
    nodes, depth = _exact_size(value)
    if nodes > limits.max_nodes or depth > limits.max_depth:
        # constants that use constants nest: c1: cos(c0), c2: cos(c1), ... would grow without bound
        raise SpecError(scalar.location, f"{what} is an exact expression of more than "
                        + (f"{limits.max_nodes} nodes" if nodes > limits.max_nodes else
                           f"{limits.max_depth} levels of nesting"),
                        "constants built from constants add up their sizes; round a constant to a decimal literal")
    if not value.is_real:
        raise SpecError(scalar.location, f"{what} must be a real number")
    if abs(float(value)) > float(_DOUBLE_MAX):
        raise SpecError(scalar.location, f"{what} is outside the range of a double")
    return value


DECIDING_DIGITS = (30, 300, 1000)


def decide_sign(value: sympy.Expr) -> int:
    """The sign (-1, 0, 1) of an exact real number, decided numerically where SymPy cannot decide it
    (cos(1)^2 + sin(1)^2 - 1 is exactly 0, but `> 0` on it raises). evalf reports how many bits of its result
    are right; a number with no right bit at 1000 digits (|value| < 1e-1000) counts as 0."""
    if value.is_Rational:
        return int(sympy.sign(value))
    if value.free_symbols:
        raise ValueError(f"decide_sign needs a number, not {value}")
    for digits in DECIDING_DIGITS:
        approx = value.evalf(digits)
        if approx.is_Rational:
            return int(sympy.sign(approx))
        if approx.is_Float and approx._prec >= 16:
            return 1 if approx > 0 else -1
    return 0


@lru_cache(maxsize=1 << 16)
def _exact_size(expr: sympy.Expr) -> Tuple[int, int]:
    """(nodes, depth) of an exact number's tree, memoised so that a chain of constants, each measured when it
    is declared, costs one step per constant (its arguments are already known)."""
    if not expr.args:
        return 1, 1
    sizes = [_exact_size(a) for a in expr.args]
    return 1 + sum(n for n, _ in sizes), 1 + max(d for _, d in sizes)


def monomial_factors(expr: sympy.Expr) -> Optional[Tuple[Tuple[sympy.Expr, int], ...]]:
    """(base, exponent) pairs of a product of powers with coefficient 1, or None if `expr` is not one."""
    factors = []
    for factor in sympy.Mul.make_args(expr):
        base, exponent = factor.as_base_exp()
        if not exponent.is_Integer or exponent <= 0 or base.is_Number:
            return None
        factors.append((base, int(exponent)))
    return tuple(factors)


def estimated_terms(expr: sympy.Expr, cap: int, expanding: Optional[FrozenSet[str]] = None) -> int:
    """An upper bound on the number of monomials of `expr` expanded (cos/sin lifted), saturating above `cap`,
    computed on the unexpanded tree so that (x + y + z)^64 is refused before anything expands it.
    `expanding`: the names whose integer multiples inside cos/sin expand (the states: cos(64 theta) is a
    polynomial of degree 64 in cos(theta), sin(theta)); None counts every name so. A disturbance's
    frequency (cos(1000000 w)) is one atom, whatever its size."""
    if expr.is_Atom:
        return 1
    if expr.is_Add:
        return min(cap + 1, sum(estimated_terms(a, cap, expanding) for a in expr.args))
    if expr.is_Mul:
        total = 1
        for a in expr.args:
            total = min(cap + 1, total * estimated_terms(a, cap, expanding))
        return total
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
        base = estimated_terms(expr.base, cap, expanding)
        if base == 1:
            return 1
        n = int(expr.exp)
        # monomials of degree n in `base` symbols; stop early once past the cap
        total = 1
        for k in range(1, min(n, base - 1) + 1):
            total = total * (n + k) // k
            if total > cap:
                return cap + 1
        return total
    if expr.func in (sympy.cos, sympy.sin):
        # cos(sum of k terms c_i a_i) is a sum of 2^(k-1) products, each cos/sin(c_i a_i) up to |c_i| + 1 terms
        total = 1
        for term in sympy.Add.make_args(expr.args[0]):
            coefficient, rest = term.as_coeff_Mul()
            coefficient = abs(coefficient)
            multiplied = rest.free_symbols if expanding is None else {
                s for s in rest.free_symbols if s.name in expanding}
            width = int(coefficient) + 1 if coefficient.is_Integer and multiplied else 2
            total = min(cap + 1, total * 2 * width)
        return total
    return min(cap + 1, sum(estimated_terms(a, cap, expanding) for a in expr.args) or 1)
