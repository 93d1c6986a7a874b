"""The start functions of the C and C++ backends as data: `initial_moments_gaussian` and the to_raw / from_raw
conversions of central coordinates as tables driven by small loops, for large bases.

Straight-line start code grows with the basis: the Gaussian start of a 96-state chain (4752 moments) is a
function of 15,000 lines that alone costs gcc -O2 about 40 s (issue 29), and the conversions of a central
order-9 car are as long. gcc's optimiser is superlinear in function size, so past STARTS_AS_DATA_ABOVE
moments (or whenever the table step is chosen) these become:
- the covariance entries that must be zero: a table of indices into cov, checked by one loop;
- each initial group's closed-form program: every group's assignments in order, with inputs read from
  mean / cov / rest directly, temporaries in a scratch array `t` and outputs into one flat array `g`, cut
  into functions of at most PROGRAM_CHUNK assignments (the expressions are the straight-line ones, so the
  values are the same);
- the moments: each the product of its row of g (g[n] = 1, g[n + 1] = 0), left to right as the straight-line
  product, so bit for bit the same;
- to_raw / from_raw: per entry its terms (coefficient, factor range) over a factor table, the entries in an
  order in which none is written before every entry that reads it has been computed (so out may equal in);
  the sums run left to right where the straight-line code balances them: equal to rounding.

Takes a MomentSystem and the language's printer; gives the
template data `gaussian_table` and `conversion_tables` of the C and C++ templates.
"""
from __future__ import annotations

import re
from typing import Dict, List, Optional, Sequence

from ...ir.types import MomentSystem, central_zero
from . import c_blob, c_table
from .terms import TermPrinter, program_lines

# Above this many moments the start functions are tables whatever the step style (except a forced
# `--step-style straight`); with the table step they are tables at any size. bench/bench_gcc.py: a straight-line
# Gaussian start of ~1000 moments costs gcc about a second, and grows superlinearly from there.
STARTS_AS_DATA_ABOVE = 1000
# assignments of the Gaussian groups' programs per generated function (each a few operations)
PROGRAM_CHUNK = 128
_NAME = re.compile(r"(?<![\w.])[A-Za-z_]\w*")


def chosen(system: MomentSystem, style: str, table_step: bool) -> bool:
    """Whether the start functions are emitted as data (module docstring)."""
    if style == "straight":
        return False
    return table_step or style == "table" or system.n_moments > STARTS_AS_DATA_ABOVE


def _index_type(largest: int) -> str:
    return "unsigned short" if largest <= 0xFFFF else "unsigned int"


def product_rows(rows: Sequence[Sequence[int]], one: int) -> dict:
    """Each row a product of slots of an array, as a start table (row k's factors are factor[start[k]] ..
    factor[start[k + 1] - 1]); an empty row reads the slot `one` (which holds 1)."""
    starts, indices = [0], []
    for row in rows:
        indices += list(row) or [one]
        starts.append(len(indices))
    return {"starts": c_table.number_rows([str(v) for v in starts]),
            "factors": c_table.number_rows([str(v) for v in indices]), "n_factors": len(indices),
            "index_type": _index_type(max(len(indices), one + 1))}


def gaussian_table(system: MomentSystem, printer: TermPrinter) -> dict:
    """initial_moments_gaussian as data (module docstring): the parts of the groups' programs, the moments'
    product table over g and the covariance entries that must be zero."""
    start = system.gaussian_start
    k = len(start.states)
    zero = printer.literal(0.0)
    offsets: Dict[int, int] = {}
    assignments: List[tuple] = []   # (target, value) in order, over every group
    n_temporaries = 0
    for g, (group, bindings) in enumerate(zip(system.initial_groups, start.bindings)):
        if not group.needed:
            continue
        offsets[g] = sum(len(system.initial_groups[h].needed) for h in offsets)
        names = {}
        for name, binding in bindings:
            kind = binding[0]
            names[name] = (f"mean[{binding[1]}]" if kind == "mean" else f"cov[{binding[1] * k + binding[2]}]"
                           if kind == "cov" else f"rest[{binding[1]}]" if kind == "rest" else zero)
        outputs = set(group.program.output_names)
        for name, _ in group.program.assignments:
            if name in outputs:
                names[name] = f"g[{offsets[g] + int(name[1:])}]"
            else:
                names[name] = f"t[{n_temporaries}]"
                n_temporaries += 1
        for name, text in program_lines(group.program, printer):
            assignments.append((names[name], _NAME.sub(lambda match: names.get(match.group(), match.group()), text)))
    n_values = sum(len(system.initial_groups[g].needed) for g in offsets)
    parts = [{"number": number, "lines": assignments[first:first + PROGRAM_CHUNK],
              "reads": _reads(assignments[first:first + PROGRAM_CHUNK])}
             for number, first in enumerate(range(0, len(assignments), PROGRAM_CHUNK))]
    one, nought = n_values, n_values + 1
    rows = [[nought] if system.central and central_zero(exponents, [system.initial_groups[g].needed[j]
                                                                    for g, j in row])
            else [offsets[g] + j for g, j in row] for exponents, row in zip(system.exponents,
                                                                              system.initial_group_factors)]
    zero_checks = [i for a, b in start.independent for i in (a * k + b, b * k + a)]
    return {"n_values": n_values, "n_temporaries": n_temporaries, "parts": parts,
            "reads": {name: any(part["reads"][name] for part in parts) for name in ("mean", "cov", "rest")},
            "products": product_rows(rows, one), "one_slot": one, "zero_slot": nought,
            "zero_checks": c_table.number_rows([str(i) for i in zero_checks]), "n_zero_checks": len(zero_checks),
            "zero_check_type": _index_type(max(zero_checks, default=0))}


def _reads(lines) -> Dict[str, bool]:
    """Which of the arrays mean, cov, rest, t and g a part of the programs reads or writes."""
    text = " ".join(f"{target} {value}" for target, value in lines)
    return {name: re.search(rf"(?<![\w.]){name}\[", text) is not None for name in ("mean", "cov", "rest", "t", "g")}


def _safe_order(polynomials, degrees: Sequence[int]) -> Optional[List[int]]:
    """An order of the entries in which each is computed before any entry it reads is overwritten (entries of
    higher degree first: a moment's conversion reads itself and moments of lower degree), or None."""
    order = sorted(range(len(polynomials)), key=lambda k: (-degrees[k], k))
    position = {entry: p for p, entry in enumerate(order)}
    for entry, terms in enumerate(polynomials):
        if any(position[i] < position[entry] for term in terms for i in term.factors if i != entry):
            return None
    return order


def conversion_tables(system: MomentSystem, printer: TermPrinter, tables=None) -> Optional[dict]:
    """to_raw and from_raw as data (module docstring), or None when the system is raw or no safe in-place
    order exists (the straight-line conversions then stay). `tables` (c_blob.Tables) makes each conversion's
    `arrays` (order, terms, factor_starts, factors, coefficients), numeric or as bytes."""
    if not system.central:
        return None
    degrees = [sum(exponents) for exponents in system.exponents]
    made = tables if tables is not None else c_blob.Tables("c", system.name)
    converted = {}
    for key, polynomials in (("to_raw", system.to_raw), ("from_raw", system.from_raw)):
        order = _safe_order(polynomials, degrees)
        if order is None:
            return None
        term_starts, factor_starts, factors, coefficients = [0], [0], [], []
        for entry in order:
            for term in polynomials[entry]:
                coefficients.append(printer.table_literal(term.coefficient))
                factors.extend(term.factors)
                factor_starts.append(len(factors))
            term_starts.append(len(coefficients))
        index_type = _index_type(max(len(coefficients), len(factors), system.n_moments))
        arrays = {
            "order": (index_type, system.n_moments, [str(v) for v in order]),
            "terms": (index_type, system.n_moments + 1, [str(v) for v in term_starts]),
            "factor_starts": (index_type, len(coefficients) + 1, [str(v) for v in factor_starts]),
            # C has no empty arrays: a conversion without any factor keeps one unread entry
            "factors": (index_type, max(len(factors), 1), [str(v) for v in factors or [0]]),
            "coefficients": (made.table_scalar, max(len(coefficients), 1),
                             coefficients or [printer.table_literal(0.0)]),
        }
        converted[key] = {
            "arrays": {name: made.make(made.name(f"{key}_{name}"), *array) for name, array in arrays.items()},
            "n_terms": len(coefficients), "n_factors": max(len(factors), 1), "index_type": index_type,
        }
    return converted
