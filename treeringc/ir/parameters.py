"""The IR of a spec with run-time parameters: prepared atoms, merged parametric terms, parameter checks.

Takes the lifted system (its parameter atoms, input atoms with parametric phases and offsets) and the
completion (its updates, the disturbance moments of parametric laws); gives `RuntimeParameters`: the step's
input atoms and updates in which every parameter-dependent coefficient is a prepared atom `a<j>`, computed once
per call by the `prepare` program over p0, p1, ..., and the checks the generated code runs on the parameters.
Everything else is folded as without parameters (treeringc.ir.step).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb
from typing import Dict, List, Tuple

import sympy
from sympy.codegen.cfunctions import expm1

from ..algebra.lift import LiftedSystem
from ..algebra.treering import Completion
from ..frontend.expr import Parameter, is_parametric, parameters_of
from .runtime import runtime_program
from .step import folded_atom
from .types import InputAtom, ParameterCheck, ParameterInfo, Term


@dataclass(frozen=True)
class RuntimeParameters:
    """The step of a spec with parameters (`input_atoms`: the step atoms, then the prepared atoms; `updates`
    over them), and what the generated code computes from the parameters before stepping."""

    input_atoms: Tuple[InputAtom, ...]
    updates: Tuple[Tuple[Term, ...], ...]
    parameters: Tuple[ParameterInfo, ...]
    inputs: Tuple[Tuple[str, sympy.Symbol], ...]       # (p<i>, the parameter's symbol)
    prepared: Tuple[Tuple[str, sympy.Expr], ...]       # (a<j>, its value)
    check_values: Tuple[Tuple[str, sympy.Expr], ...]   # (k<c>, the value check c tests)
    parameter_checks: Tuple[ParameterCheck, ...]
    # the step program's inputs: (u<i>, an input's symbol), then (a<j>, the symbol standing for prepared atom j)
    step_inputs: Tuple[Tuple[str, sympy.Symbol], ...] = ()
    computed: Tuple[Tuple[str, sympy.Expr], ...] = ()           # (b<k>, a computed atom's value)
    # symbols standing for earlier outputs b<k> in later values (a folded coefficient reads them: ir.fold)
    earlier: Tuple[Tuple[sympy.Symbol, str], ...] = ()

    def fields(self, initial_laws: Tuple[Tuple[str, sympy.Expr], ...]) -> dict:
        """The MomentSystem fields of the parameters; `initial_laws` are the (output, closed form) pairs of the
        initial laws that depend on parameters (treeringc.ir.initial)."""
        return dict(parameters=self.parameters,
                    checks=runtime_program(self.inputs, self.check_values, "s"),
                    parameter_checks=self.parameter_checks,
                    prepare=runtime_program(self.inputs, self.prepared),
                    initial_laws=runtime_program(self.inputs, initial_laws, "r"),
                    step_coefficients=runtime_program(self.step_inputs, self.computed, "q",
                                                             dict(self.earlier), per_step=True))


def needs_runtime_coefficients(system: LiftedSystem, completion: Completion) -> bool:
    """Whether the step reads run-time coefficients beyond inputs and linear phases of inputs: parameters,
    computed atoms (treeringc.algebra.lift.InputAtom.expr), or disturbance moments at run-time frequencies."""
    return bool(system.spec.parameters or any(a.expr is not None for a in system.input_atoms)
                or completion.runtime_moments)


def runtime_parameters(system: LiftedSystem, completion: Completion) -> RuntimeParameters:
    """Run-time coefficients as atoms, one per distinct expression: those that depend on parameters alone
    are prepared atoms (once per call), those that read inputs computed atoms (once per step, shared by
    every term); the lift's step atoms keep their places first."""
    spec = system.spec
    atoms: List[InputAtom] = []
    values: List[Tuple[str, sympy.Expr]] = []
    computed: List[Tuple[str, sympy.Expr]] = []
    known: Dict[str, int] = {}
    input_symbols = {spec.symbol(name): name for name in spec.inputs}
    atom_symbol = _AtomSymbols()

    def prepared(value, text) -> int:
        """The atom of run-time coefficient `value`: prepared, or computed when it reads an input."""
        key = value     # structural equality (srepr as a key printed every coefficient: seconds per spec)
        if key in known:
            return known[key]
        if any(symbol in value.free_symbols for symbol in input_symbols):
            return computed_atom(value, text)
        j = known[key] = len(atoms)
        atoms.append(InputAtom("prepared", (), 0.0, text, "prepare", (), parameters_of(value), _text(value)))
        values.append((f"a{j}", value))
        return j

    def computed_atom(value, text, j=None) -> int:
        """A computed atom (at index j, or appended): its value joins the step's program, with each parameter
        read through the prepared atom of that parameter, so the step needs no more than the prepared atoms
        and the inputs (every target already has both at hand)."""
        key = value
        through = {}
        for symbol in sorted(value.free_symbols, key=str):
            if isinstance(symbol, Parameter):
                through[symbol] = atom_symbol[prepared(symbol, symbol.name)]
        if j is None:
            j = len(atoms)
            atoms.append(None)
        known[key] = j
        output = f"b{len(computed)}"
        computed.append((output, _small_at_zero_spread(value.xreplace(through))))
        atoms[j] = InputAtom("computed", (), 0.0, text, "step", (), parameters_of(value), _text(value),
                             output=output, inputs_read=tuple(n for s, n in input_symbols.items()
                                                              if s in value.free_symbols))
        return j

    n_inputs = len(system.input_atoms)
    atoms += [None] * n_inputs        # the step atoms keep their places: inputs first, as without parameters
    for j, atom in enumerate(system.input_atoms):
        if atom.expr is not None:
            value = atom.expr if atom.kind == "value" else getattr(sympy, atom.kind)(atom.expr)
            computed_atom(value, _text(value), j)
            continue
        scales = []
        phase = []
        for i, c in atom.phase:
            if is_parametric(c):
                scales.append(prepared(c, _text(c)))
                phase.append((i, 1.0))
            else:
                scales.append(None)
                phase.append((i, float(c)))
        offset = sympy.sympify(atom.offset)
        parametric_offset = sympy.Add(*[t for t in sympy.Add.make_args(offset) if is_parametric(t)])
        offset_atom = prepared(parametric_offset, _text(parametric_offset)) if parametric_offset != 0 else None
        offset = offset - parametric_offset
        base = None
        if offset_atom is None and not any(s is not None for s in scales):
            base = folded_atom(atom, spec.inputs)
        if base is None:
            parts = [(spec.inputs[i] if c == 1.0 else f"{c!r}*{spec.inputs[i]}") if scale is None
                     else f"({atoms[scale].text})*{spec.inputs[i]}" for (i, c), scale in zip(phase, scales)]
            if offset:
                parts.append(repr(float(offset)))
            if offset_atom is not None:
                parts.append(atoms[offset_atom].text)
            uses = [s for s in scales if s is not None] + ([offset_atom] if offset_atom is not None else [])
            base = InputAtom(atom.kind, tuple(phase), float(offset), f"{atom.kind}({' + '.join(parts)})", "step",
                             tuple(scales), tuple(sorted({p for s in uses for p in atoms[s].parameters})),
                             offset_atom=offset_atom)
        atoms[j] = base
    # What multiplies a term at run time besides the step atoms: parameter coefficients of the lift and
    # disturbance moments of parametric laws, each (value, text).
    lifted = [(a.value, _text(a.value)) for a in system.parameter_atoms]
    moments = [(m.value, m.name) for m in completion.runtime_moments]
    central = completion.coordinates == "central"
    updates = [_parametric_terms(terms, n_inputs, lifted, moments, prepared, central)
               for terms in completion.updates]
    n_atoms = len(atoms)
    updates = tuple(tuple(Term(t.coefficient, t.input_powers + (0,) * (n_atoms - len(t.input_powers)), t.factors)
                          for t in terms) for terms in updates)
    check_values, checks = _parameter_checks(spec)
    return RuntimeParameters(tuple(atoms), updates,
                             tuple(ParameterInfo(p.name, float(p.default), p.description) for p in spec.parameters),
                             tuple((f"p{i}", p.symbol) for i, p in enumerate(spec.parameters)), tuple(values),
                             check_values, checks,
                             tuple((f"u{i}", spec.symbol(name)) for i, name in enumerate(spec.inputs))
                             + tuple((f"a{j}", symbol) for j, symbol in atom_symbol.items()),
                             tuple(computed))


def _parameter_checks(spec):
    """The laws' conditions on their parameters (a variance > 0, a joint law's principal minors >= 0, ...):
    (k<c>, value) pairs and their records."""
    position = {p.name: i for i, p in enumerate(spec.parameters)}
    checks, check_values = [], []
    for laws in (spec.disturbances, spec.initial, tuple((group.name, group) for group in spec.initial_groups)):
        for _, law in laws:
            for _, value, relation, message in law.checks:
                k = len(check_values)
                check_values.append((f"k{k}", value))
                first = min(position[name] for name in parameters_of(value))
                checks.append(ParameterCheck(f"k{k}", relation, first, message))
    return tuple(check_values), tuple(checks)


def _text(expr) -> str:
    return str(expr).replace("**", "^")


def _parametric_terms(terms, n_inputs: int, lifted, moments, prepared, central: bool = False) -> List[Term]:
    """The terms of one update with parameter-dependent factors merged: the terms that share their step atoms
    and moments make one term whose coefficient is one prepared atom (sum of coefficient x parameter factors),
    so that the step does the arithmetic of the folded system. A lone term times a single parameter factor
    keeps it as its atom (2.0 * dt * E[v]), and terms without parameter factors stay folded."""
    groups: Dict[tuple, list] = {}
    for term in terms:
        factors = [(lifted[k], p) for k, p in enumerate(term.input_powers[n_inputs:]) if p]
        factors += [(moments[r], 1) for r in term.runtime_moments]
        groups.setdefault((term.input_powers[:n_inputs], term.factors), []).append((term.coefficient, factors))
    result = []
    for (step_powers, moment_factors), members in groups.items():
        if len(members) == 1 and len(members[0][1]) <= 1 and all(p == 1 for _, p in members[0][1]):
            coefficient, factors = members[0]
            value = float(coefficient)
            if value == 0.0:
                continue
            powers = list(step_powers)
            for (expr, text), _ in factors:
                j = prepared(expr, text)
                powers += [0] * (j + 1 - len(powers))
                powers[j] += 1
            result.append(Term(value, tuple(powers), moment_factors))
            continue
        # a run-time disturbance moment is a closed form stable as it stands ((hi - lo)^2/12): a placeholder
        # while the merged sum is cancelled, so that its expansion never multiplies it out
        held: Dict[sympy.Symbol, sympy.Expr] = {}
        law_moments = {value for value, _ in moments}

        def atom(value):
            if value not in law_moments:
                return value
            symbol = next((s for s, v in held.items() if v == value), None) or sympy.Dummy(f"moment{len(held)}")
            held[symbol] = value
            return symbol

        expr = sympy.Add(*[exact_or_float(coefficient) * sympy.Mul(*[atom(value) ** p for (value, _), p in factors])
                           for coefficient, factors in members])
        if central:
            expr = _cancelled(expr)
        expr = expr.xreplace(held)
        if central:
            expr = _in_expm1(expr)
        if expr == 0:
            continue
        j = prepared(expr, _sum_text(members))
        powers = list(step_powers) + [0] * (j + 1 - len(step_powers))
        powers[j] = 1
        result.append(Term(1.0, tuple(powers), moment_factors))
    return result


def _sum_text(members) -> str:
    """A merged coefficient as a person writes it: 0.5*dt - 2*E[cos(w)], not 0.5*dt + -2.0*E[cos(w)]."""
    parts = []
    for c, factors in members:
        magnitude = abs(float(c))
        # an integer in %g has no trailing zeros to strip (stripping "0" made 10 into 1)
        body = "*".join(([] if magnitude == 1.0 else [f"{magnitude:.17g}" if magnitude == int(magnitude)
                                                       else repr(magnitude)])
                        + [t if p == 1 else f"{t}^{p}" for (_, t), p in factors])
        parts.append(("-" if float(c) < 0 else "+", body or "1"))
    text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
    return text + "".join(f" {sign} {body}" for sign, body in parts[1:])


def _cancelled(expr: sympy.Expr) -> sympy.Expr:
    """A merged central-form coefficient with its cancellations done exactly: the subtracted means make
    sums of parameter coefficients, expanded instead of cancelling in floating point (a disturbance's moments
    are central moments from its spread, laws.central_moments, held as placeholders here).
    Rational functions of the parameters with exact coefficients are expanded (not factored: one fraction over
    a common denominator would mix the independent disturbances' terms); anything else (exp, cos, rounded
    numbers) is kept."""
    symbols = sorted(expr.free_symbols, key=str)
    if not symbols or expr.has(sympy.Float) or not expr.is_rational_function(*symbols):
        return expr
    return sympy.expand(expr)


@lru_cache(maxsize=4096)     # the same merged coefficient recurs across updates (1267 calls, 300 distinct: bicycle)
def _in_expm1(expr: sympy.Expr) -> sympy.Expr:
    """A merged central coefficient whose exponentials share one base, rewritten so its constant terms cancel
    in SymPy: with e^(n b) = (1 + E)^n and E = expm1(b), the sum is a polynomial in E whose constant term
    cancels exactly. The variance of cos(c w) for w ~ N(0, s^2), (1 + e^(-2 c^2 s^2))/2 - e^(-c^2 s^2),
    becomes expm1(-c^2 s^2)^2 / 2: every digit at any spread, where the differences lose them as c s -> 0.
    Anything else is returned as it is."""
    exponentials = sorted(expr.atoms(sympy.exp), key=sympy.default_sort_key)
    if not exponentials or expr.has(sympy.cos, sympy.sin):
        return expr
    first = exponentials[0].args[0]
    ratios = [e.args[0] / first for e in exponentials]
    ratios = [r if r.is_Rational else sympy.nsimplify(r) for r in ratios]
    if not all(r.is_Rational and r > 0 for r in ratios):
        return expr
    scale = sympy.ilcm(1, *[r.q for r in ratios])
    binomials = {e: {k: sympy.Integer(comb(int(r * scale), k)) for k in range(int(r * scale) + 1)}
                 for e, r in zip(exponentials, ratios)}
    try:
        coefficients = _polynomial_in_step(expr, binomials)
    except _NotPolynomial:
        return expr
    step = sympy.Dummy("E")
    rewritten = sympy.Add(*[sympy.expand(c * step ** k) for k, c in coefficients.items()])
    return rewritten.xreplace({step: expm1(first / scale)})


def _small_at_zero_spread(value: sympy.Expr) -> sympy.Expr:
    """A run-time law moment that vanishes as its exponentials go to 1 (E[sin(c w)^4] = 3/8 - exp(-2 c^2 s^2)/2
    + exp(-8 c^2 s^2)/8 ~ 3 (c s)^4 of a normal w) over expm1 (_in_expm1), so its constant terms cancel in
    SymPy: to every digit at small c s, where the exponentials' sum in doubles lost 7 of them (the central
    bicycle's 7e-11, 1e-7 relative). A law moment near 1 (E[cos(c w)^2]) stays in exponentials, which keep
    their digits at large c s."""
    exponentials = value.atoms(sympy.exp)
    if not exponentials or value.has(sympy.cos, sympy.sin, sympy.Piecewise, expm1):
        return value
    if sympy.expand(value.xreplace({e: sympy.Integer(1) for e in exponentials})) != 0:
        return value
    stable = _in_expm1(value)
    return value if stable.has(sympy.exp) else stable


class _NotPolynomial(Exception):
    pass


def _polynomial_in_step(expr: sympy.Expr, binomials) -> Dict[int, sympy.Expr]:
    """`expr` as {k: coefficient of E^k} with each exponential of `binomials` (its {k: C(n, k)}) standing
    for (1 + E)^n: the expansion of _in_expm1 done on coefficient lists (SymPy's expand of the substituted
    expression took 0.1 s per coefficient, minutes for the central bicycle)."""
    if expr in binomials:
        return binomials[expr]
    if not expr.has(sympy.exp):
        return {0: expr}
    if expr.is_Add or expr.is_Mul:
        combine = _plus if expr.is_Add else _times
        parts = [_polynomial_in_step(arg, binomials) for arg in expr.args]
        result = parts[0]
        for part in parts[1:]:
            result = combine(result, part)
        return result
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
        base, result = _polynomial_in_step(expr.base, binomials), {0: sympy.Integer(1)}
        for _ in range(int(expr.exp)):
            result = _times(result, base)
        return result
    raise _NotPolynomial


def _plus(a: Dict[int, sympy.Expr], b: Dict[int, sympy.Expr]) -> Dict[int, sympy.Expr]:
    total = dict(a)
    for k, c in b.items():
        total[k] = total[k] + c if k in total else c
    return total


def _times(a: Dict[int, sympy.Expr], b: Dict[int, sympy.Expr]) -> Dict[int, sympy.Expr]:
    product: Dict[int, sympy.Expr] = {}
    for i, c in a.items():
        for j, d in b.items():
            product[i + j] = product[i + j] + c * d if i + j in product else c * d
    return product


def exact_or_float(value) -> sympy.Expr:
    """A folded coefficient for a run-time program: an integer stays exact (1, -2), others keep 30 digits."""
    return sympy.Integer(int(value)) if value == int(value) else sympy.Float(value, 30)


class _AtomSymbols(dict):
    """Prepared atom index -> a symbol standing for its value inside the step program (made on first use)."""

    def __missing__(self, j: int) -> sympy.Symbol:
        symbol = self[j] = sympy.Dummy(f"a{j}", real=True)
        return symbol
