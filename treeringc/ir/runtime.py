"""Run-time scalars: numbers the generated code computes from SymPy expressions the compiler derived.

A `RuntimeProgram` is straight-line code: CSE'd temporaries, then named outputs, over named run-time inputs
(local identifiers the template binds first: parameters, inputs, means...). Every backend prints it through
its SymPy printer (`treeringc.printing.program_lines`), so parameters (issue 12), the central form, Gaussian
starts and constraint arguments share one mechanism. Construction is deterministic: the same expressions give
the same temporaries, names and order, so generated files stay reproducible byte for byte.

Numbers that are not rational (pi, cos(1/10)) are rounded to doubles when the program is built (at 30
digits, then by the printer's shortest round-trip literal); rationals stay exact divisions p/q.

Closed forms are rewritten where floating point would cancel (`stable_form`): 1/2 - exp(-2 s^2)/2
(E[sin(s w)^2] of a standard normal w) becomes -expm1(-2 s^2)/2 and 1/2 - cos(2 z)/2 becomes sin(z)^2, accurate
to a few ulps at any spread instead of losing digits as s -> 0 (tests/test_parameters.py measures it).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import sympy
from sympy.codegen.cfunctions import expm1, log1p

# functions a program may call; every printer spells each of them (tests/test_runtime.py)
FUNCTIONS = (sympy.exp, expm1, log1p, sympy.log, sympy.cos, sympy.sin, sympy.atan, sympy.sinc, sympy.Abs)
# and sympy.Piecewise((series, Abs(t) < switch), (closed form, True)): the uniform law's E[w^k e^{i c w}]


def stable_form(expr: sympy.Expr) -> sympy.Expr:
    """`expr` with every sum a*exp(x) - a (in any order, at any depth) written a*expm1(x), and a*cos(x) - a
    written -2a*sin(x/2)^2: the constant cancels exactly in SymPy instead of in floating point. Nothing else
    changes (1 + expm1(x) would lose everything for large negative x, so lone exponentials stay)."""
    if expr.is_Atom or not expr.has(sympy.exp, sympy.cos):
        return expr
    args = [stable_form(arg) for arg in expr.args]
    if any(new is not old for new, old in zip(args, expr.args)):   # (rebuilding re-derives the whole sum)
        expr = expr.func(*args)
    if not expr.is_Add:
        return expr
    terms = list(expr.args)
    found = True
    while found:
        found = False
        for i, term in enumerate(terms):
            for factor in sympy.Mul.make_args(term):
                if not (isinstance(factor, (sympy.exp, sympy.cos)) and factor.args[0].free_symbols):
                    continue
                rest = term / factor
                like = _collected_by(rest)
                partner = next((k for k, other in enumerate(terms) if k != i and _may_cancel(like, other)
                                and other + rest == 0), None)
                if partner is None:
                    continue
                x = factor.args[0]
                merged = rest * expm1(x) if isinstance(factor, sympy.exp) else -2 * rest * sympy.sin(x / 2) ** 2
                terms = [t for k, t in enumerate(terms) if k not in (i, partner)] + [merged]
                found = True
                break
            if found:
                break
    return sympy.Add(*terms)


def _collected_by(term: sympy.Expr) -> Optional[sympy.Expr]:
    """What Add.flatten collects `term`'s coefficient under (as_coeff_Mul's second part; 1 for a number), or
    None where it may do more (a sum, a power of a number): two terms whose parts differ never add to 0, so
    the search for a cancelling partner builds the sum only for those that agree."""
    if term.is_Add or term.is_Pow and term.base.is_Number:
        return None
    if term.is_Number:
        return sympy.S.One
    return term.as_coeff_Mul()[1] if term.is_Mul else term


def _may_cancel(like: Optional[sympy.Expr], other: sympy.Expr) -> bool:
    """Whether a term collected under `like` (see _collected_by) may add to 0 with `other`."""
    if like is None:
        return True
    part = _collected_by(other)
    return part is None or part == like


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
    if not isinstance(expr, sympy.Basic) or expr.is_Rational or isinstance(expr, sympy.logic.boolalg.BooleanAtom):
        return expr
    if not expr.free_symbols and isinstance(expr, sympy.Expr):
        value = sympy.Float(expr.evalf(30), 30)
        same = expr.is_Float and (expr._mpf_, expr._prec) == (value._mpf_, value._prec)
        return expr if same else value      # (the same number kept: its sum or product is not rebuilt)
    if not expr.args:
        return expr
    args = [_numeric_leaves(arg) for arg in expr.args]
    # rebuilt only where a leaf changed (rebuilding a SymPy sum or product re-derives it: most of the cost)
    return expr if all(new is old for new, old in zip(args, expr.args)) else expr.func(*args)


def runtime_program(inputs: Sequence[Tuple[str, sympy.Symbol]], outputs: Iterable[Tuple[str, sympy.Expr]],
                    temporary_prefix: str = "t", earlier: Optional[Mapping[sympy.Symbol, str]] = None,
                    per_step: bool = False) -> RuntimeProgram:
    """The program computing `outputs` (name, expression) from `inputs` (local name, the symbol it binds).

    Every free symbol of an output must be one of the input symbols, or a symbol of `earlier` standing for
    an output of that name before it (a folded coefficient reads the coefficients it folds: ir.fold); such
    outputs are held as temporaries (`<prefix><name>`), since every temporary precedes every output.
    Common subexpressions (of two or more operations) become temporaries `<prefix>0, <prefix>1, ...` in
    sympy.cse's canonical order. A program run every step (`per_step`) computes the exponentials of
    multiples of one argument from one exp and one expm1 call (`shared_exponentials`) and the powers of one
    symbol at several exponents by one product each (`shared_powers`)."""
    outputs = list(outputs)
    if not outputs:
        return EMPTY
    reading = dict(earlier or {})
    first = next((k for k, (_, expr) in enumerate(outputs) if reading and sympy.sympify(expr).has(*reading)),
                 len(outputs))
    taken = {name for name, _ in inputs} | {name for name, _ in outputs}
    base = _program(inputs, outputs[:first], temporary_prefix, taken, {}, per_step)
    if first == len(outputs):
        return base
    value = dict(base.outputs)
    read = [name for name in value if name in set(reading.values())]
    held = {name: f"{temporary_prefix}{name}" for name in read}
    later = _program(inputs, outputs[first:], temporary_prefix, taken | set(held.values())
                     | {name for name, _ in base.temporaries},
                     {symbol: sympy.Symbol(held[name], real=True) for symbol, name in reading.items()}, per_step)
    return RuntimeProgram(base.inputs,
                          base.temporaries + tuple((held[name], value[name]) for name in read) + later.temporaries,
                          tuple((name, sympy.Symbol(held[name], real=True) if name in held else expr)
                                for name, expr in base.outputs) + later.outputs)


def _program(inputs, outputs, temporary_prefix: str, taken, reading, per_step: bool = False) -> RuntimeProgram:
    """runtime_program of `outputs`, which may also read the symbols `reading` maps to (held temporaries);
    temporaries are named `<prefix><k>` for the k whose name is not `taken`."""
    if not outputs:
        return RuntimeProgram(tuple(name for name, _ in inputs), (), ())
    locals_ = {symbol: sympy.Symbol(name, real=True) for name, symbol in inputs}
    known = set(locals_.values()) | set(reading.values())
    expressions = []
    for name, expr in outputs:
        expr = _numeric_leaves(stable_form(sympy.sympify(expr)).xreplace(locals_)).xreplace(reading)
        unknown = expr.free_symbols - known
        if unknown:
            raise ValueError(f"run-time output {name} reads {sorted(map(str, unknown))}, which are not inputs")
        expressions.append(expr)
    symbols = (sympy.Symbol(f"{temporary_prefix}{k}", real=True) for k in range(10**9)
               if f"{temporary_prefix}{k}" not in taken)
    shared: List[Tuple[sympy.Symbol, sympy.Expr]] = []
    if per_step:
        definitions, expressions = shared_exponentials(expressions)
        named = {}
        for dummy, value in definitions:
            named[dummy] = next(symbols)
            shared.append((named[dummy], value.xreplace(named)))
        expressions = [expr.xreplace(named) for expr in expressions]
    replacements, reduced = sympy.cse(expressions, symbols=symbols, order="canonical")
    temporaries = shared + list(replacements)
    if per_step:
        temporaries, reduced = shared_powers(temporaries, reduced, symbols)
    return RuntimeProgram(tuple(name for name, _ in inputs),
                          tuple((str(symbol), value) for symbol, value in temporaries),
                          tuple((name, expr) for (name, _), expr in zip(outputs, reduced)))


def shared_powers(temporaries: List[Tuple[sympy.Symbol, sympy.Expr]], outputs: List[sympy.Expr], symbols):
    """The integer powers b^n (n >= 2) of one symbol b at two or more exponents (the central merged law moments:
    polynomials of degree up to 16 in one expm1) over one product each: b2 = b^2, b3 = b2*b, ... defined right
    after b, instead of each power multiplied out where it is used (b^15 cost 14 products, now 1). The C
    printers' b^n is (b * b * ... * b) from the left, the chain's roundings in the same order: the same
    numbers. Gives (temporaries, outputs) with the chains' temporaries, named by `symbols`, in place."""
    exponents: Dict[sympy.Symbol, set] = {}
    for value in [value for _, value in temporaries] + list(outputs):
        for power in value.atoms(sympy.Pow):
            if power.base.is_Symbol and power.exp.is_Integer and power.exp >= 2:
                exponents.setdefault(power.base, set()).add(int(power.exp))
    chains: Dict[sympy.Symbol, List[Tuple[sympy.Symbol, sympy.Expr]]] = {}
    replaced: Dict[sympy.Expr, sympy.Symbol] = {}
    for base in sorted(exponents, key=sympy.default_sort_key):
        if len(exponents[base]) < 2:
            continue
        chain, previous = [], None
        for n in range(2, max(exponents[base]) + 1):
            symbol = next(symbols)
            chain.append((symbol, base ** 2 if previous is None else previous * base))
            previous = replaced[base ** n] = symbol
        chains[base] = chain
    if not chains:
        return temporaries, outputs
    placed = [definition for base in chains if base not in {symbol for symbol, _ in temporaries}
              for definition in chains[base]]           # powers of inputs come first
    for symbol, value in temporaries:
        placed.append((symbol, value.xreplace(replaced)))
        placed.extend(chains.get(symbol, ()))
    return placed, [expr.xreplace(replaced) for expr in outputs]


MAX_MULTIPLE = 64     # exp(n x) as a product of squares of exp(x): a few roundings per doubling


def shared_exponentials(expressions: Sequence[sympy.Expr]):
    """`expressions` with every exp(r X) and expm1(r X) whose arguments are rational multiples of one X
    (E[cos(k c w)] = q^(k^2) for a normal w: exp(-c^2 s^2/2 k^2)) written over one exp and one expm1 of the
    greatest common divisor u = g X: exp(n u) = exp(u)^n by squarings, expm1(n u) by
    expm1(2a) = e_a (e_a + 2) and expm1(a + b) = e_a + e_b + e_a e_b, whose terms never cancel by more than a
    factor 3 (|expm1(a + b)| >= max(|e_a|, |e_b|) for a, b of one sign). At the computed u, exp(n u) is within
    about 1.5 n half-ulps (exp(u)'s rounding raised to the n) and expm1(n u) within 2 log2(n) + 2, at any u
    (tests/test_runtime_fold.py); the rounding of the argument itself is the direct call's too.
    Gives (definitions, expressions): the definitions (a Dummy, its value over the Dummies before it)."""
    groups: Dict[sympy.Expr, Dict[sympy.Expr, sympy.Rational]] = {}
    for expr in expressions:
        for call in expr.atoms(sympy.exp, expm1):
            r, x = call.args[0].as_coeff_Mul()
            if r.is_Rational and x.free_symbols:
                groups.setdefault(x, {})[call] = r
    definitions: List[Tuple[sympy.Symbol, sympy.Expr]] = []
    replaced: Dict[sympy.Expr, sympy.Expr] = {}
    for x, calls in sorted(groups.items(), key=lambda item: sympy.default_sort_key(item[0])):
        ratios = set(calls.values())
        if len(calls) < 2 or len({r > 0 for r in ratios}) > 1:
            continue
        g = sympy.Rational(sympy.igcd(*[r.p for r in ratios]), sympy.ilcm(*[r.q for r in ratios]))
        g = g if next(iter(ratios)) > 0 else -g
        multiples = {call: int(r / g) for call, r in calls.items()}
        if max(multiples.values()) > MAX_MULTIPLE:
            continue
        chains = {}
        for kind, combine in ((sympy.exp, _times_exp), (expm1, _plus_expm1)):
            wanted = sorted({n for call, n in multiples.items() if isinstance(call, kind)})
            if wanted:
                chains[kind] = _chain(kind(g * x), wanted, combine, definitions)
        for call, n in sorted(multiples.items(), key=lambda item: sympy.default_sort_key(item[0])):
            replaced[call] = chains[type(call)][n]
    if not replaced:
        return [], list(expressions)
    return definitions, [expr.xreplace(replaced) for expr in expressions]


def _times_exp(a, b, same):
    return a * b


def _plus_expm1(a, b, same):
    return a * (a + 2) if same else a + b + a * b


def _chain(unit: sympy.Expr, wanted: Sequence[int], combine, definitions) -> Dict[int, sympy.Symbol]:
    """n -> a Dummy holding f(n u) for n in `wanted`, from f(u) = `unit` by doublings and sums of them (binary
    powers), each step one definition appended to `definitions`."""
    def define(value):
        symbol = sympy.Dummy(f"shared{len(definitions)}", real=True)
        definitions.append((symbol, value))
        return symbol

    doubled = {1: define(unit)}
    while 2 * max(doubled) <= max(wanted):
        k = max(doubled)
        doubled[2 * k] = define(combine(doubled[k], doubled[k], True))
    found: Dict[int, sympy.Symbol] = dict(doubled)
    for n in wanted:
        if n in found:
            continue
        bits = [k for k in sorted(doubled) if n & k]
        value, total = doubled[bits[0]], bits[0]
        for k in bits[1:]:
            total += k
            value = found[total] if total in found else define(combine(value, doubled[k], False))
            found[total] = value
    return {n: found[n] for n in wanted}
