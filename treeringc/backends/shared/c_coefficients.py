"""Run-time coefficients in the C and C++ backends: the step program that computes the computed atoms once per
step (per trajectory in batches), and the finiteness checks of its outputs.

Takes a MomentSystem (its computed atoms and `step_coefficients`, a RuntimeProgram over u0, u1, ... and p0,
p1, ...) and the target's program printer; gives `step_program`, the locals (CSE temporaries `rc<k>`, then
each computed atom as the step's local `a<j>`) of the atoms a part of the step reads, pruned to what they need,
and `coefficient_data`, the template variables of the error path: a step that computes such atoms returns 0, or
1 + the index of the first coefficient (in `MomentSystem.computed_atoms` order) that is not finite, named by
NAME_coefficient_text(code) (docs/c-cpp.md). Systems without computed atoms get empty data, so their
generated code does not change.
"""
from __future__ import annotations

from typing import Callable, Dict, List, Sequence

from ...ir.types import MomentSystem
from ..escape import c_str as c_string
from .terms import comment_lines, symbol_renaming

# the functions a step program may call (C++: brought in by using-declarations next to cos and sin)
CXX_FUNCTIONS = ("abs", "atan", "atan2", "exp", "expm1", "log", "max", "min", "pow", "sqrt", "tan", "tanh")


def codes(system: MomentSystem) -> Dict[int, int]:
    """Atom index -> the error code of its coefficient (1 + its position among the computed atoms)."""
    return {j: k + 1 for k, j in enumerate(system.computed_atoms)}


def step_program(system: MomentSystem, atoms: Sequence[int], printer, input_name: Callable[[int], str]) -> List[dict]:
    """`{"name", "value"}` of the assignments computing the computed atoms `atoms` (indices into input_atoms;
    others are ignored): the temporaries they need, in program order, then each atom as `printer.atom(j)`.
    Inputs are spelled `input_name(i)`; the prepared atoms the program reads (a<j>: a parameter, or a
    coefficient of parameters alone) as the program printer's `prepared(j)`, from the coefficient struct."""
    program = system.step_coefficients
    atoms = system.atoms_computed(atoms)       # with the coefficients the folded ones read
    wanted = {system.input_atoms[j].output: j for j in atoms if system.input_atoms[j].kind == "computed"}
    if not wanted:
        return []
    names = {}
    for name in program.inputs:
        index = int(name[1:])
        names[name] = input_name(index) if name[0] == "u" else printer.prepared(index)
    temporaries = dict(program.temporaries)
    for position, (name, _) in enumerate(program.temporaries):
        names[name] = f"rc{position}"
    for name, j in wanted.items():
        names[name] = printer.atom(j)
    needed = set()
    stack = [expr for name, expr in program.outputs if name in wanted]
    while stack:
        for symbol in stack.pop().free_symbols:
            if str(symbol) in temporaries and str(symbol) not in needed:
                needed.add(str(symbol))
                stack.append(temporaries[str(symbol)])
    renamed = symbol_renaming(names)
    lines = [(name, expr) for name, expr in program.temporaries if name in needed]
    lines += [(name, expr) for name, expr in program.outputs if name in wanted]
    return [{"name": names[name], "value": printer.doprint_renamed(expr, renamed)} for name, expr in lines]


def program_inputs(system: MomentSystem, atoms: Sequence[int]) -> List[int]:
    """The inputs the computed atoms `atoms` read."""
    position = {name: i for i, name in enumerate(system.inputs)}
    return sorted({position[name] for j in system.atoms_computed(atoms) if system.input_atoms[j].kind == "computed"
                   for name in system.input_atoms[j].inputs_read})


def checks(system: MomentSystem, atoms: Sequence[int], printer) -> List[dict]:
    """`{"name", "code", "text"}` per computed atom of `atoms` (and those their folded coefficients read; a
    folded coefficient itself is not tested): the local to test and the code to report."""
    code = codes(system)
    return [{"name": printer.atom(j), "code": code[j], "text": comment_lines(system.input_atoms[j].text)[0]}
            for j in system.atoms_computed(atoms) if j in code]


def loaded(system: MomentSystem, atoms: Sequence[int], printer, array: str = "coef") -> List[dict]:
    """The computed atoms of `atoms` as loads from `array` (indexed by code - 1): the run-time exponential
    computes them once per step and its A(u) m and b(u) functions, called once per Taylor term, read them."""
    code = codes(system)
    return [{"name": printer.atom(j), "value": f"{array}[{code[j] - 1}]"}
            for j in atoms if system.input_atoms[j].kind == "computed"]


def exponential_data(system: MomentSystem, printer, program_printer) -> dict:
    """The run-time exponential's step program (over `u[i]`), its tests and the stores `coef[slot] = a<j>`."""
    if program_printer is None or not system.computed_atoms:
        return {"coefficients": [], "coefficient_checks": [], "coefficient_slots": []}
    atoms = system.computed_atoms
    return {"coefficients": step_program(system, atoms, program_printer, lambda i: f"u[{i}]"),
            "coefficient_checks": checks(system, atoms, printer),
            "coefficient_slots": [{"name": printer.atom(j), "slot": k} for k, j in enumerate(atoms)]}


def coefficient_data(system: MomentSystem, printer, cxx: bool) -> dict:
    """Template variables of the error path (the same names in C and C++): `coefficient_texts` (C strings of
    the computed coefficients, in code order), `step_type` ("int" with computed atoms, else "void"),
    `coefficient_zero` (the literal finiteness checks compare with) and, in C++, `coefficient_functions`
    (the using-declarations a step program needs besides cos and sin)."""
    texts = [c_string(system.input_atoms[j].text) for j in system.computed_atoms]
    return {"coefficient_texts": texts, "step_type": "int" if texts else "void",
            "coefficient_zero": printer.literal(0.0),
            "coefficient_functions": list(CXX_FUNCTIONS) if texts and cxx else []}
