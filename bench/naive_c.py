"""A naive C transcription of a moment system, the baseline of bench_c.py.

It is what earlier moment-propagation tools emitted: for every basis moment, the raw update
E[prod f_i^alpha_i] expanded monomial by monomial, printed as it is by SymPy's C printer (pow() for powers,
one term per ring monomial), with the disturbance moments E[w...] as fields of a struct passed in at run time
instead of folded constants, and input atoms (cos(dt*u)) recomputed wherever they occur.

It uses the same TreeRing completion as treeringc (same basis, same moment order), re-expanding each update
from the lifted ring instead of taking the folded IR, so the two codes compute the same numbers.
"""
from __future__ import annotations

from typing import Dict, List, Tuple

import sympy

from treeringc.algebra.dependence import infer_dependence
from treeringc.algebra.lift import lift
from treeringc.laws.moment_values import disturbance_moments
from treeringc.frontend.spec import load_spec
from treeringc.algebra.expansion import _Packing, _Powers
from treeringc.algebra.treering import complete


def naive_c(spec_path: str, prefix: str = "naive") -> Tuple[str, str, List[Tuple[str, float]]]:
    """(header, source, [(struct field comment, value)]) of the naive transcription."""
    spec = load_spec(spec_path)
    lifted = lift(spec)
    dependence = infer_dependence(lifted)
    values = disturbance_moments(lifted)
    completion = complete(lifted, dependence, values, spec.form)
    n_vars, n_dist, n_inputs = len(lifted.variables), len(lifted.disturbance_atoms), len(lifted.input_atoms)
    index = {e: i for i, e in enumerate(completion.basis)}
    packing = _Packing.for_expansion(lifted.ring.ngens, (lifted.updates,), max(map(sum, completion.basis)))
    powers = _Powers(lifted.updates, packing)
    u = [sympy.Symbol(f"u[{i}]") for i in range(len(spec.inputs))]
    input_atoms = []
    for atom in lifted.input_atoms:
        phase = sum((c * u[i] for i, c in atom.phase), sympy.Integer(0)) + atom.offset
        input_atoms.append(phase if atom.kind == "input" else getattr(sympy, atom.kind)(phase))
    constants = [atom.value for atom in lifted.constant_atoms]
    fields: Dict[Tuple[int, ...], sympy.Symbol] = {}
    field_values: List[Tuple[str, float]] = []

    def disturbance(w):
        if w not in fields:
            fields[w] = sympy.Symbol(f"d->e{len(fields)}")
            field_values.append((values.name(lifted, w), float(values.value(w))))
        return fields[w]

    def state_part(state):
        if not any(state):
            return sympy.Integer(1)
        factors = (state,) if completion.form == "unreduced" else dependence.components(state)
        return sympy.Mul(*[sympy.Symbol(f"m[{index[f]}]") for f in factors])

    lines = []
    for k, alpha in enumerate(completion.basis):
        terms = []
        denominator = powers.denominator(alpha)     # the expansion's integers are D * f^alpha
        for packed, coefficient in powers(alpha).items():
            monomial = packing.unpack(packed)
            w = monomial[n_vars:n_vars + n_dist]
            state = monomial[:n_vars]
            if any(w) and not values.value(w):
                continue        # a vanishing disturbance moment: its state factor need not be in the basis
            term = sympy.Rational(coefficient, denominator)
            if any(w):
                term *= disturbance(w)
            for atom, e in zip(input_atoms, monomial[n_vars + n_dist:n_vars + n_dist + n_inputs]):
                term *= atom ** e
            for value, e in zip(constants, monomial[n_vars + n_dist + n_inputs:]):
                term *= value ** e
            terms.append(term * state_part(state))
        lines.append(sympy.ccode(sympy.Add(*terms), assign_to=f"out[{k}]", standard="c99"))
    struct = f"{prefix}_disturbance_moments"
    header = "\n".join([
        f"#ifndef {prefix.upper()}_H", f"#define {prefix.upper()}_H",
        "typedef struct {",
        *[f"    double e{i};  /* {name} */" for i, (name, _) in enumerate(field_values)],
        *(["    double unused;"] if not field_values else []),
        f"}} {struct};",
        f"void {prefix}_init({struct} *d);",
        f"void {prefix}_step(const double *m, const double *u, const {struct} *d, double *out);",
        "#endif", ""])
    source = "\n".join([
        "#include <math.h>", f'#include "{prefix}.h"', "",
        f"void {prefix}_init({struct} *d)", "{",
        *[f"    d->e{i} = {value!r};" for i, (_, value) in enumerate(field_values)],
        *(["    d->unused = 0.0;"] if not field_values else []),
        "}", "",
        f"void {prefix}_step(const double *m, const double *u, const {struct} *d, double *out)", "{",
        "    (void)u;", "    (void)d;",
        *[f"    {line}" for line in lines],
        "}", ""])
    return header, source, field_values
