"""The Python family's functions as data: a sum of terms (the step, the moment ODE, the conversions to and
from raw moments, the run-time exponential's generator) as index and coefficient arrays that a few lines of
numpy or JAX evaluate, instead of one line of code per term.

Takes rows of `Term`s (ir.types.Term) and the input atoms they read; gives a `TermTable`, what the module
templates print as one constant (`_STEP = _Table(...)`, shared/python_table.jinja). The layout is the C table
step's (c_table): a value array v = (the moments read, 1.0, each product of two or more moments closed under
dropping its last factor, c_table.moment_products) and a weight array w = (1, each input monomial closed
under "one power less of the last atom", c_table.input_monomials); a row is the sum over its terms of
coefficient * w[group] * v[column]. The products and monomials are computed level by level (all of one
degree at once: one gather and one multiplication per degree), the terms by a gather and a multiplication,
and the rows' sums block by block, the rows of one number of terms at once (a reshape and a sum). So the
generated text grows only by the tables' bytes, which Python decodes in microseconds, and the graph JAX
traces and XLA compiles has a fixed number of operations whatever the basis (one per degree and per row
length).

The arrays are printed as base64 of their little-endian bytes (struct, no numpy at compile time), wrapped in
lines of B64_LINE characters, inside the module: compact, exact (a float64 coefficient is its 8 bytes) and
reproducible byte for byte. Past TABLES_FILE_ABOVE bytes of arrays in a module (`with_tables_file`), the same
bytes go into one file beside the module instead (backends/tables_file.py), which the module maps at import:
CPython compiles string literals at ~30 ms per MB, so the central order-8 car's 60 MB module took 1.8 s to
import. `chosen` decides between the straight-line and the table forms by the number of terms of a function
against the library's threshold (ArrayLibrary.table_above, measured by bench/bench_jax.py and
bench/bench_python_import.py); `--step-style table|straight` forces either for every such function.
"""
from __future__ import annotations

import base64
import struct
from dataclasses import dataclass, replace
from typing import Dict, List, Optional, Sequence, Tuple

from ...ir.types import MomentSystem, Term, powers_at, used_atoms
from .. import tables_file
from .c_table import input_monomials, moment_products

B64_LINE = 100   # characters of base64 per line of a table literal (75 bytes)
# Above this many bytes of arrays (all of a module's tables) they go into the tables file beside the module:
# bench/bench_python_import.py --pickles saves ~30 ms of import per MB of arrays that way (raw order-8 car,
# 1.4 MB: 0.127 -> 0.076 s), and nothing measurable at 0.2 MB (README, issue 29).
TABLES_FILE_ABOVE = 1 << 20
EVERY_SIZE = -1   # a threshold below every size: the module writes its tables file even with no arrays


@dataclass(frozen=True)
class TableArray:
    """One array of a table: its keyword in `_table(...)`, its numpy dtype code and its little-endian bytes;
    `offset` is where they start in the module's tables file (None: printed inline, as `lines`)."""

    name: str
    dtype: str
    data: bytes
    offset: Optional[int] = None

    @property
    def lines(self) -> Tuple[str, ...]:
        """The bytes in base64, in lines of B64_LINE characters (one empty line for no bytes)."""
        text = base64.b64encode(self.data).decode("ascii")
        return tuple(text[k:k + B64_LINE] for k in range(0, len(text), B64_LINE)) or ("",)

    @property
    def count(self) -> int:
        """The entries of the array."""
        return len(self.data) // struct.calcsize(_STRUCT_CODES[self.dtype])


@dataclass(frozen=True)
class TermTable:
    """A function's sum of terms as data (see the module docstring). `atoms` names the input atoms the
    terms read, in the order of the weight links' atom slots; `product_ends` and `group_ends` end each
    degree's level of products (in the value array) and of monomials (in the weight array). The rows are
    stored by their number of terms (`lengths`; `row_order` the output row of each stored row): a segmented
    sum along the term axis (np.add.reduceat, segment_sum) is some 20x slower in numpy than summing each
    (rows, length) block at once."""

    constant: str                        # the module constant, e.g. "_STEP"
    n_rows: int
    n_moments: int                       # moments read (the value array's first entries)
    n_values: int
    n_groups: int
    n_terms: int
    atoms: Tuple[str, ...]
    lengths: Tuple[Tuple[int, int], ...]   # (terms per row, rows of that many), the rows stored in this order
    product_ends: Tuple[int, ...]
    group_ends: Tuple[int, ...]
    arrays: Tuple[TableArray, ...]
    atom_indices: Tuple[int, ...] = ()   # each atom's index in MomentSystem.input_atoms
    argument: str = ""                   # the atoms' argument when not `atom_tuple` (python_program.atom_rows)

    @property
    def in_tables_file(self) -> bool:
        """Whether the arrays are read from the module's tables file (the constant is then built on first use)."""
        return any(array.offset is not None for array in self.arrays)

    @property
    def atom_tuple(self) -> str:
        """The atoms as a Python tuple display, the argument the module's table functions take."""
        return self.argument or "(" + "".join(f"{name}, " for name in self.atoms) + ")"


def function_size(rows: Sequence[Sequence[Term]]) -> int:
    """The terms of a function: what its straight-line form costs to import, trace and compile."""
    return sum(len(terms) for terms in rows)


def chosen(rows: Sequence[Sequence[Term]], style: str, above: int) -> bool:
    """Whether the function of these rows is printed as a table: forced by `style` ("table", "straight"),
    else ("auto") when it has more than `above` terms."""
    if style == "table":
        return True
    if style == "straight":
        return False
    return function_size(rows) > above


def index_dtype(largest: int) -> str:
    """The narrowest unsigned dtype code of an index array whose entries are at most `largest`."""
    return "u2" if largest <= 0xFFFF else "u4"


_STRUCT_CODES = {"f8": "d", "u2": "H", "u4": "I"}


def encoded(name: str, dtype: str, values: Sequence) -> TableArray:
    """`values` as a TableArray `name` of numpy dtype code `dtype` (f8, u2, u4)."""
    return TableArray(name, dtype, struct.pack(f"<{len(values)}{_STRUCT_CODES[dtype]}", *values))


def with_tables_file(constants: Sequence, module_file: str, above: Optional[int] = None):
    """`constants` (TermTables and ProgramTables, each with `arrays`) and the tables file of the module file
    `module_file` that holds their arrays, when those have more than `above` bytes (TABLES_FILE_ABOVE);
    else `constants` unchanged and None. Each array of the returned constants has its `offset` in the file."""
    above = TABLES_FILE_ABOVE if above is None else above
    arrays = [array for constant in constants for array in constant.arrays]
    if sum(len(array.data) for array in arrays) <= above:
        return list(constants), None
    packed, offsets = tables_file.pack(tables_file.file_name(module_file), [array.data for array in arrays])
    placed = iter(offsets)
    return [replace(constant, arrays=tuple(replace(array, offset=next(placed)) for array in constant.arrays))
            for constant in constants], packed


def _level_ends(degrees: Sequence[int], first: int) -> Tuple[int, ...]:
    """Where each run of equal degree ends, as positions counted from `first`."""
    return tuple(first + k + 1 for k in range(len(degrees)) if k + 1 == len(degrees) or degrees[k + 1] != degrees[k])


def table(constant: str, rows: Sequence[Sequence[Term]], n_moments: int, system: MomentSystem,
          atom_name) -> TermTable:
    """The TermTable of `rows` (one sum of Terms per output), reading `n_moments` moments and the input
    atoms of `system` (spelled by `atom_name(j)`)."""
    used = used_atoms(t for terms in rows for t in terms)
    at_used = powers_at(used)
    powers = {at_used(t.input_powers) for terms in rows for t in terms}
    monomials, group_links = input_monomials(sorted(powers), len(used))
    group_of = {p: g for g, p in enumerate(monomials)}
    products, product_links = moment_products({t.factors for terms in rows for t in terms}, n_moments)
    column = {f: k for k, f in enumerate(products)}
    # rows stored by their number of terms, so that rows of one length sum as one (rows, length) block
    order = sorted(range(len(rows)), key=lambda r: (len(rows[r]), r))
    lengths: Dict[int, int] = {}
    coefficients: List[float] = []
    columns: List[int] = []
    groups: List[int] = []
    for r in order:
        lengths[len(rows[r])] = lengths.get(len(rows[r]), 0) + 1
        for t in rows[r]:
            coefficients.append(float(t.coefficient))
            columns.append(column[t.factors])
            groups.append(group_of[at_used(t.input_powers)])
    index = index_dtype(max(len(products), len(monomials), len(coefficients), len(rows), 1))
    arrays = [encoded("coefficients", "f8", coefficients), encoded("columns", index, columns),
              encoded("row_order", index, order)]
    if used:
        arrays.append(encoded("groups", index, groups))
    if product_links:
        arrays += [encoded("product_parent", index, [p for p, _ in product_links]),
                   encoded("product_factor", index, [f for _, f in product_links])]
    if group_links:
        arrays += [encoded("group_parent", index, [p for p, _ in group_links]),
                   encoded("group_atom", index, [a for _, a in group_links])]
    return TermTable(
        constant=constant, n_rows=len(rows), n_moments=n_moments, n_values=len(products),
        n_groups=len(monomials), n_terms=len(coefficients), atoms=tuple(atom_name(j) for j in used),
        lengths=tuple(sorted(lengths.items())),
        product_ends=_level_ends([len(f) for f in products[n_moments + 1:]], n_moments + 1),
        group_ends=_level_ends([sum(p) for p in monomials[1:]], 1), arrays=tuple(arrays), atom_indices=tuple(used))


def generator_rows(system: MomentSystem) -> List[List[Term]]:
    """The run-time exponential's augmented generator [A(u), b(u)] as rows of Terms over (m, 1): A(u) m is
    linear in m (each term one factor), b(u) the terms of no factor, which read the value 1.0 in column
    n_moments, so that the table's (row, column) is the entry of the augmented matrix."""
    exponential = system.exponential
    return [list(linear) + list(forcing) for linear, forcing in zip(exponential.linear, exponential.forcing)]


def tables(system: MomentSystem, style: str, above: int, atom_name) -> Dict[str, Optional[TermTable]]:
    """The functions of the module printed as tables (None: straight-line code): `step` (the updates, or the
    run-time exponential's generator), `rhs`, `to_raw`, `from_raw`."""
    out: Dict[str, Optional[TermTable]] = {"step": None, "rhs": None, "to_raw": None, "from_raw": None}
    if system.exponential is not None:
        rows = generator_rows(system)
        if chosen(rows, style, above):
            out["step"] = table("_GENERATOR", rows, system.n_moments, system, atom_name)
    elif chosen(system.updates, style, above):
        out["step"] = table("_STEP", system.updates, system.n_moments, system, atom_name)
    if system.rhs is not None and chosen(system.rhs, style, above):
        out["rhs"] = table("_RHS", system.rhs, system.n_moments, system, atom_name)
    if system.central:
        if chosen(system.to_raw, style, above):
            out["to_raw"] = table("_TO_RAW", system.to_raw, system.n_moments, system, atom_name)
        if chosen(system.from_raw, style, above):
            out["from_raw"] = table("_FROM_RAW", system.from_raw, system.n_moments, system, atom_name)
    return out
