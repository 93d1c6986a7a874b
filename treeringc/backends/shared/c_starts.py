"""The start functions of the C and C++ backends: `initial_moments` from a point, `initial_moments_gaussian`
from a normal law, and the to_raw / from_raw conversions of central coordinates.

Takes a MomentSystem and a language printer; gives the template data of each: `point_start` (locals and
per-moment products), `point_start_table` (the same as tables, for the table step), `gaussian_start` (each
initial group's closed-form program and the moments as their products) and `conversions` (one balanced sum
per entry, c_step.balanced_lines).
"""
from __future__ import annotations

from typing import List, Sequence, Tuple

import sympy
from sympy.codegen.cfunctions import expm1

from ...ir.types import MomentSystem, central_zero
from ..escape import c_str as c_string
from .c_start_tables import product_rows
from .c_step import balanced_lines
from .terms import TermPrinter, comment_lines, program_lines


def point_start(system: MomentSystem, printer: TermPrinter, function_name) -> Tuple[list, list]:
    """Locals and per-moment products for `initial_moments` from a point x0 (angles as angles).

    State s is x0[s]; a polynomial state enters as s{i} = x0[i], an angle as c{i} = cos(x0[i]) and
    n{i} = sin(x0[i]), each only when some moment needs it. Returns (locals, values)."""
    needs_cos, needs_sin, needs_poly = set(), set(), set()
    for factors in system.initial_factors:
        for i, j in factors:
            state = system.initial_states[i]
            key = state.needed[j]
            if state.is_angle:
                if key[0]:
                    needs_cos.add(i)
                if key[1]:
                    needs_sin.add(i)
            else:
                needs_poly.add(i)
    if system.central:   # a point start: only the means are nonzero
        needs_poly = {i for i in needs_poly if (1,) in system.initial_states[i].needed}
        needs_cos = {i for i in needs_cos if (1, 0) in system.initial_states[i].needed}
        needs_sin = {i for i in needs_sin if (0, 1) in system.initial_states[i].needed}
    locals_ = []
    for i, state in enumerate(system.initial_states):
        if i in needs_poly:
            locals_.append({"name": f"s{i}", "value": f"x0[{i}]", "text": comment_lines(state.name)[0]})
        if i in needs_cos:
            locals_.append({"name": f"c{i}", "value": f"{function_name('cos')}(x0[{i}])", "text": comment_lines(f"cos({state.name})")[0]})
        if i in needs_sin:
            locals_.append({"name": f"n{i}", "value": f"{function_name('sin')}(x0[{i}])", "text": comment_lines(f"sin({state.name})")[0]})
    if system.central:
        return locals_, _central_point_values(system, printer)
    values = [" * ".join(names) if names else printer.literal(1.0) for names in point_factors(system)]
    return locals_, values


def point_factors(system: MomentSystem) -> List[List[str]]:
    """Per moment of a point start (not central), the locals it multiplies, a power as repeated names."""
    rows = []
    for factors in system.initial_factors:
        names: List[str] = []
        for i, j in factors:
            state = system.initial_states[i]
            key = state.needed[j]
            if state.is_angle:
                names += [f"c{i}"] * key[0] + [f"n{i}"] * key[1]
            else:
                names += [f"s{i}"] * key[0]
        rows.append(names)
    return rows


def point_start_table(system: MomentSystem, locals_: list, printer: TermPrinter) -> dict:
    """initial_moments as tables (with the table step, or past c_start_tables.STARTS_AS_DATA_ABOVE moments):
    the locals into x (x[n_locals] = 1), and each moment the product of its row of x, left to right as the
    straight-line product (so bit for bit the same); in central coordinates each row is one local or
    x[zero_slot] = 0."""
    slot = {local["name"]: k for k, local in enumerate(locals_)}
    n = len(locals_)
    if system.central:
        rows = [[slot[value]] if value in slot else [n + 1] for value in _central_point_values(system, printer)]
        return {"n_locals": n, "zero_slot": n + 1, **product_rows(rows, n)}
    return {"n_locals": n, "zero_slot": None,
            **product_rows([[slot[name] for name in names] for names in point_factors(system)], n)}


def _central_point_values(system: MomentSystem, printer: TermPrinter) -> list:
    """A point start in central coordinates: each mean is the state (or its cos/sin), every central moment 0."""
    values = []
    for k, factors in enumerate(system.initial_factors):
        value = printer.literal(0.0)
        if sum(system.exponents[k]) == 1:
            ((i, j),) = factors
            state = system.initial_states[i]
            key = state.needed[j]
            value = (f"c{i}" if key == (1, 0) else f"n{i}") if state.is_angle else f"s{i}"
        values.append(value)
    return values


def conversions(system: MomentSystem, printer: TermPrinter) -> dict:
    """to_raw / from_raw of a central system: the entries each reads, and one balanced sum per entry."""
    if not system.central:
        return {"raw_moment_names": [], "to_raw": None, "from_raw": None}

    def lines(polynomials, names):
        out = []
        for k, terms in enumerate(polynomials):
            signed = []
            for term in terms:
                parts = [printer.moment(i) for i in term.factors]
                magnitude = abs(term.coefficient)
                if magnitude != 1.0 or not parts:
                    parts.insert(0, printer.literal(magnitude))
                signed.append(("-" if term.coefficient < 0 else "+", " * ".join(parts)))
            out.append({"index": k, "text": comment_lines(names[k])[0],
                        "lines": balanced_lines(signed) if signed else [printer.literal(0.0)]})
        return out

    def reads(polynomials):
        return sorted({i for polynomial in polynomials for term in polynomial for i in term.factors})

    return {
        "raw_moment_names": [c_string(name) for name in system.raw_moments],
        "to_raw": {"lines": lines(system.to_raw, system.raw_moments), "reads": reads(system.to_raw)},
        "from_raw": {"lines": lines(system.from_raw, system.moments), "reads": reads(system.from_raw)},
    }

def gaussian_start(system: MomentSystem, printer) -> dict:
    """Template data of `initial_moments_gaussian`: per initial group, the array reads binding its program's
    inputs (mean[a], the upper triangle cov[a * k + b], rest[r], or 0) and the program's lines, filling the
    group's moments g<group>[j]; then each moment as a product of those; and the covariance entries that
    must be zero."""
    start = system.gaussian_start
    k = len(start.states)
    zero = printer.literal(0.0)

    def read(binding):
        kind = binding[0]
        if kind == "mean":
            return f"mean[{binding[1]}]"
        if kind == "cov":
            return f"cov[{binding[1] * k + binding[2]}]"
        if kind == "rest":
            return f"rest[{binding[1]}]"
        return zero

    groups, read_kinds, uses_math, uses_expm1 = [], set(), False, False
    for g, (group, bindings) in enumerate(zip(system.initial_groups, start.bindings)):
        if not group.needed:
            continue
        program = group.program
        used = {symbol.name for _, value in program.assignments for symbol in value.free_symbols}
        reads = [(name, read(binding)) for name, binding in bindings if name in used]
        read_kinds |= {binding[0] for name, binding in bindings if name in used}
        lines = program_lines(program, printer)
        outputs = set(program.output_names)
        uses_math = uses_math or any(value.atoms(*_FUNCTIONS) for _, value in program.assignments)
        uses_expm1 = uses_expm1 or any(value.has(expm1) for _, value in program.assignments)
        groups.append({"index": g, "size": len(group.needed), "reads": reads,
                       "temporaries": [(name, text) for name, text in lines if name not in outputs],
                       "outputs": [(int(name[1:]), text) for name, text in lines if name in outputs]})
    # x < 0 || x > 0 rather than x != 0, which -Wfloat-equal flags
    checks = [f"cov[{i}] < {zero} || cov[{i}] > {zero}" for a, b in start.independent for i in (a * k + b, b * k + a)]
    values = [zero if system.central and central_zero(exponents, [system.initial_groups[g].needed[j] for g, j in row])
              else " * ".join(f"g{g}[{j}]" for g, j in row) if row else printer.literal(1.0)
              for exponents, row in zip(system.exponents, system.initial_group_factors)]
    return {
        "n_gaussian": k,
        "zero": zero,
        "one": printer.literal(1.0),
        "n_rest": len(start.rest),
        "groups": groups,
        "moment_values": values,
        "reads_mean": "mean" in read_kinds,
        "reads_cov": "cov" in read_kinds or bool(checks),
        "reads_rest": "rest" in read_kinds,
        "checks": checks,
        "state_rows": _state_rows(system, start.states),
        "rest_rows": _state_rows(system, start.rest),
        "uses_math": uses_math,
        "uses_expm1": uses_expm1,      # central coordinates: the angles' closed forms factor out expm1
    }


_FUNCTIONS = (sympy.exp, sympy.cos, sympy.sin)


def _state_rows(system: MomentSystem, indices: Sequence[int]) -> List[str]:
    """(position, name) comment rows of some declared states, angles marked."""
    rows = []
    for position, i in enumerate(indices):
        angle = " (angle, in radians)" if system.initial_states[i].is_angle else ""
        rows.append(f"{position:4d}  {system.declared_states[i]}{angle}")
    return comment_lines("\n".join(rows), 96)
