"""The step of the IR, folded: the completion's terms and the lift's input atoms with every number a float.

Takes the update terms of a completion (or a moment ODE) and the lifted input atoms; gives `Term`s whose
coefficients are rounded once to doubles (`float_terms`) and `InputAtom`s (`folded_atom`). A spec with
run-time parameters builds on these (treeringc.ir.parameters).
"""
from __future__ import annotations

from typing import Tuple

from .types import InputAtom, Term


def float_terms(terms) -> Tuple[Term, ...]:
    """Each coefficient rounded once to a float (terms that round to 0.0 are dropped)."""
    rounded = []
    for term in terms:
        value = float(term.coefficient)
        if value != 0.0:
            rounded.append(Term(value, term.input_powers, term.factors))
    return tuple(rounded)


def folded_atom(atom, inputs) -> InputAtom:
    """A lifted input atom (an input, or cos/sin of a linear phase of inputs) with float coefficients."""
    phase = tuple((i, float(c)) for i, c in atom.phase)
    offset = float(atom.offset)
    if atom.kind == "input":
        return InputAtom("input", phase, 0.0, inputs[phase[0][0]])
    parts = [inputs[i] if c == 1.0 else f"{c!r}*{inputs[i]}" for i, c in phase]
    if offset:
        parts.append(repr(offset))
    return InputAtom(atom.kind, phase, offset, f"{atom.kind}({' + '.join(parts)})")

