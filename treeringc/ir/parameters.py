"""The IR of a spec with run-time parameters: prepared atoms, merged parametric terms, parameter checks.

Takes the lifted system (its parameter atoms, input atoms with parametric phases and offsets) and the
completion (its updates, the disturbance moments of parametric laws); gives `RuntimeParameters`: the step's
input atoms and updates in which every parameter-dependent coefficient is a prepared atom `a<j>`, computed once
per call by the `prepare` program over p0, p1, ..., and the checks the generated code runs on the parameters.
Everything else is folded as without parameters (treeringc.ir.step).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Tuple

import sympy

from ..algebra.lift import LiftedSystem
from ..algebra.treering import Completion
from ..frontend.expr import is_parametric, parameters_of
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

    def fields(self, initial_laws: Tuple[Tuple[str, sympy.Expr], ...]) -> dict:
        """The MomentSystem fields of the parameters; `initial_laws` are the (output, closed form) pairs of the
        initial laws that depend on parameters (treeringc.ir.initial)."""
        return dict(parameters=self.parameters,
                    checks=runtime_program(self.inputs, self.check_values, "s"),
                    parameter_checks=self.parameter_checks,
                    prepare=runtime_program(self.inputs, self.prepared),
                    initial_laws=runtime_program(self.inputs, initial_laws, "r"))


def runtime_parameters(system: LiftedSystem, completion: Completion) -> RuntimeParameters:
    """Parameter-dependent coefficients and disturbance moments as prepared atoms (one per distinct
    expression), the step atoms keeping their places first."""
    spec = system.spec
    atoms: List[InputAtom] = []
    values: List[Tuple[str, sympy.Expr]] = []
    known: Dict[str, int] = {}

    def prepared(value, text) -> int:
        """The prepared atom of value `value` (one per distinct expression)."""
        key = sympy.srepr(value)
        if key in known:
            return known[key]
        j = known[key] = len(atoms)
        atoms.append(InputAtom("prepared", (), 0.0, text, "prepare", (), parameters_of(value), _text(value)))
        values.append((f"a{j}", value))
        return j

    n_inputs = len(system.input_atoms)
    atoms += [None] * n_inputs        # the step atoms keep their places: inputs first, as without parameters
    for j, atom in enumerate(system.input_atoms):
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
                             check_values, checks)


def _parameter_checks(spec):
    """The laws' conditions on their parameters (a variance > 0, ...): (k<c>, value) pairs and their records."""
    position = {p.name: i for i, p in enumerate(spec.parameters)}
    checks, check_values = [], []
    for laws in (spec.disturbances, spec.initial):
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

        expr = sympy.Add(*[_exact_or_float(coefficient) * sympy.Mul(*[atom(value) ** p for (value, _), p in factors])
                           for coefficient, factors in members])
        if central:
            expr = _cancelled(expr)
        expr = expr.xreplace(held)
        if expr == 0:
            continue
        text = " + ".join("*".join(([] if float(c) == 1.0 else [repr(float(c))])
                                   + [t if p == 1 else f"{t}^{p}" for (_, t), p in factors]) for c, factors in members)
        j = prepared(expr, text)
        powers = list(step_powers) + [0] * (j + 1 - len(step_powers))
        powers[j] = 1
        result.append(Term(1.0, tuple(powers), moment_factors))
    return result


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


def _exact_or_float(value) -> sympy.Expr:
    """A folded coefficient for a run-time program: an integer stays exact (1, -2), others keep 30 digits."""
    return sympy.Integer(int(value)) if value == int(value) else sympy.Float(value, 30)
