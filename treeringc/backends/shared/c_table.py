"""The table step of the C and C++ backends: the update as data, driven by a few small loops.

Straight-line code (c_family) is the fastest step for small bases, but gcc's optimiser is superlinear in
function size and in live values: past a few thousand terms it needs minutes and gigabytes, and inputs
inside cos/sin make it worse. Here the step first fills a value array

    v = (moments, 1, products of moments, weighted values w[group] * v[column], shared sums +-v[i] +- ...)

and then computes every row as a sum of coefficient * w[group] * v[column] over its units, in loops of
fixed shape over `static const` tables. `w` holds the input monomials of one step: w[0] = 1, and each
further group is its parent group times one input atom (an input, cos/sin of a phase, a prepared atom), so
every power product of the atoms costs one multiplication. The shared sums are the straight-line printer's
factoring as data (terms of one row with the same monomial and |coefficient| summed first, each such sum
computed once for every row that reads it); the weighted values take the weights out of the terms when few
pairs serve many terms. The compiler sees loops of fixed shape whatever the basis, so compile time is that
of the tables' data. step_batch computes the same values and units with the trajectories innermost, over
blocks of trajectories, which vectorises. Small tables (UNROLL_BELOW) ask the compiler to unroll the step's
loops: it then folds the constant tables into the code, so that a table step forced on a small base runs
about as fast as straight-line code, while large ones keep the loops that make them quick to compile.

`chosen` decides between the two by size; the threshold comes from bench/bench_c_table.py (docs/c-cpp.md).
"""
from __future__ import annotations

from itertools import compress
from typing import Dict, List, Sequence, Tuple

from ...ir.types import MomentSystem, powers_at, used_atoms
from . import c_blob, c_coefficients
from .terms import BATCH_SCRATCH, TermPrinter, batch_block, phase_text

# Above this many terms x (1 + input-atom factors) the table step is the default (`--step-style auto`):
# bench/bench_c_table.py measured gcc -O2 on the straight-line step passing ~5 s around there, while the
# table step compiles in well under a second at any size. A module constant so that tests can force it.
TABLE_ABOVE = 5000
NUMBERS_PER_LINE = 16
# step: rows of up to SHORT_ROW terms are grouped by their number of terms, one loop per number with the
# row's sum written out (a fixed trip count: no branch to mispredict per row); longer rows are padded with
# zero terms to a multiple of LONG_STRIDE and summed by one loop into LONG_STRIDE partial sums. Short rows of
# one length go ROW_LANES at a time, their terms interleaved, so the sums proceed side by side
# (bench/bench_c_table.py: 1.4x faster than one row at a time on the order-4 car).
SHORT_ROW = 16
LONG_STRIDE = 4
ROW_LANES = 2
# step's value array (moments, products, weighted values, shared sums) lives on the stack: weighted values and
# then shared sums are given up (the terms multiply by w[group] and their coefficients themselves) rather than
# let it pass this many scalars
VALUES_ON_STACK = 8192
# step_batch takes the step's values (weighted values, shared sums) as rows of its scratch while the scratch
# stays within this many scalars (128 KiB of doubles: BATCH_SCRATCH); beyond, it runs the terms themselves
# (bench: car6's batch 5.5 against 8.2 us per trajectory-step at blocks of 8 with the value rows against 16
# without)
RICH_SCRATCH = BATCH_SCRATCH
# step's loops are unrolled (#pragma GCC unroll, which gcc and clang honour) while they run at most this many
# units, sum members, products, weighted values and groups: the compilers then fold the constant tables into
# the code, as fast as straight-line code or nearly, and still compile in about a second (bench_c_table.py);
# larger tables keep their loops, the point of the table step
UNROLL_BELOW = 2000
# step_batch (C and C++: shared/c_table_tile.jinja) runs step itself over tiles of TILE trajectories side by
# side (each value and weight a row of TILE lanes, v[value * TILE + q]): the same tables, units and order of sums as step, every table entry read
# once per tile and each term a multiply-add across the lanes (vector instructions), while the tile's values,
# weights and outputs stay within TILE_SCRATCH scalars of stack (512 KiB of doubles: the order-8 car's 1846
# moments fit); larger systems keep the blocks of trajectories. TILE = 8: a tile reads and writes a whole cache
# line of each column of the structure of arrays (bench/bench_batch.py: tiles of 4 ran 0.7x one-trajectory
# propagate at 20 moments over 256 trajectories, where the columns' power-of-two stride evicts the half line
# before the next tile reads it; tiles of 8 1.0-1.4x)
TILE = 8
TILE_SCRATCH = 65536
# step_batch over blocks reads the step's own tables where each row's sum stays the same (context); False keeps
# tables of its own in row order, the form before: a module constant so that tests can compare the two bit for bit
BATCH_READS_STEP = True
# ... and its loops are unrolled (the straight-line step vectorised across the tile) only up to this many units,
# sum members, products, weighted values and groups: unrolled over the tile's lanes, the order-4 car's table
# (about 2000) cost gcc -O2 7.5 s against 1.4 s for the rest of the file, while its loops run as fast there
TILE_UNROLL_BELOW = 400
# ... and where the columns' stride (n scalars) puts many rows of a tile within one 64-byte line of each other
# modulo 4 KiB (n a multiple of 128 doubles: 256, 512, 1024 trajectories), their lines share an L1 set and a
# tile's stores to out 4K-alias the next tile's loads from m: tile by tile ran 0.5-0.8x one-trajectory
# propagate at 20 moments. When at least BLOCK_ALIASED_ROWS rows besides the first do, step_batch moves blocks
# of BLOCK trajectories instead: copied in row by row (BLOCK scalars contiguous) into BLOCK / TILE tiles, each
# tile stepped into a row-major block, copied out row by row (bench/bench_cpp_batch.py --batch 256 512, 20
# moments, -O3 -march=native: 1.24-1.59x propagate against 0.67-1.03x for the tiles alone).
# Only while the block's values and outputs fit BLOCK_SCRATCH scalars (the L1 cache of doubles); larger steps
# are bound by their arithmetic, not the layout (order-4 car, 1024 trajectories: 1.9x tile by tile). Blocks of
# BLOCK trajectories where the stride is a whole ALIAS_PERIOD or more (512 trajectories and up: 1.2-1.4x the
# time of half blocks), of BLOCK // 2 below it (256: 0.80-0.87x the time of whole blocks; bench_cpp_batch.py
# with another tree as baseline, C and C++, -O3 -march=native; at -O2 half blocks ran faster at every size).
BLOCK = 64
# ... and only where the compiler targets AVX (-march=native on x86-64): with SSE2 alone (gcc's default x86-64
# target) the blocks ran 0.5-0.9x the tiles' speed at -O2 and -O3 (256-4096 trajectories, C and C++), with AVX
# 1.03-2.4x at -O2 and -O3 -march=native (256-1024; 4096: 0.80-1.24x); elsewhere step_batch runs the tiles
BLOCK_CONDITION = "defined(__AVX__)"
BLOCK_ALIASED_ROWS = 3
BLOCK_SCRATCH = 4096
ALIAS_PERIOD = 4096
LINE_BYTES = 64


def block_sizes(rows: int) -> list:
    """step_batch's blocks for a step of `rows` value and output rows (tb.batch.tile_blocks): (trajectories per
    block, the least stride of the columns in bytes that takes it), tried in turn; none where no block fits."""
    fitting = [block for block in (BLOCK, BLOCK // 2) if rows * block <= BLOCK_SCRATCH]
    return [(block, ALIAS_PERIOD if block == BLOCK and len(fitting) > 1 else 0) for block in fitting]


def size(system: MomentSystem) -> int:
    """What the straight-line step costs a compiler: its terms, each weighted by its input-atom factors
    (live values that gcc's register allocator must keep, the expensive part with inputs inside cos/sin)."""
    return sum(1 + sum(t.input_powers) for terms in system.updates for t in terms)


def chosen(system: MomentSystem, style: str) -> bool:
    if not any(system.updates):
        return False   # no term at all: nothing to tabulate (C has no empty arrays)
    if style == "table":
        return True
    if style == "straight":
        return False
    return size(system) > TABLE_ABOVE


def number_rows(values: Sequence[str], indent: str = "    ") -> List[str]:
    """Array initialiser lines, NUMBERS_PER_LINE values a line."""
    return [indent + ", ".join(values[k:k + NUMBERS_PER_LINE]) + ","
            for k in range(0, len(values), NUMBERS_PER_LINE)]


def input_monomials(powers: Sequence[Tuple[int, ...]],
                    n_atoms: int) -> Tuple[List[Tuple[int, ...]], List[Tuple[int, int]]]:
    """Every input monomial the terms use, closed under "one power less of the last atom", in order of
    degree: group 0 is the empty monomial, and group g > 0 is (parent, atom)."""
    zero = (0,) * n_atoms
    found = {zero}
    for p in powers:
        while p not in found:
            found.add(p)
            last = max(compress(range(len(p)), p))
            p = p[:last] + (p[last] - 1,) + p[last + 1:]
    ordered = sorted(found, key=lambda p: (sum(p), p))
    index = {p: g for g, p in enumerate(ordered)}
    links = []
    for p in ordered[1:]:
        last = max(compress(range(len(p)), p))
        links.append((index[p[:last] + (p[last] - 1,) + p[last + 1:]], last))
    return ordered, links


def moment_products(factors, n_moments: int):
    """The values a term reads, as (every moment, then 1.0, then each product of two or more moments closed
    under dropping its last factor): (factor tuples in value order, (parent value, moment) of each product)."""
    found = set()
    for f in factors:
        while len(f) >= 2 and f not in found:
            found.add(f)
            f = f[:-1]
    ordered = [(i,) for i in range(n_moments)] + [()] + sorted(found, key=lambda f: (len(f), f))
    index = {f: k for k, f in enumerate(ordered)}
    links = [(index[f[:-1]], f[-1]) for f in ordered[n_moments + 1:]]
    return ordered, links


def _sum_text(terms: Sequence[str], printer: TermPrinter) -> str:
    """A balanced sum of `terms` on one line ((a + b) + (c + d) ...): dependency depth log2(terms)."""
    if not terms:
        return printer.literal(0.0)
    if len(terms) == 1:
        return terms[0]
    half = (len(terms) + 1) // 2
    left, right = _sum_text(terms[:half], printer), _sum_text(terms[half:], printer)
    return f"{left} + {right if len(terms) - half == 1 else '(' + right + ')'}"


def _weighted_values(rows, first: int):
    """Each (input monomial, value) pair the weighted terms read, as a value of its own, w[group] * v[column]
    computed once per step, when that pays: at most a third as many pairs as weighted terms (a pair costs two
    index loads, two loads, a multiplication and a store; a term it serves saves a load and a multiplication)
    and the value array staying below VALUES_ON_STACK. `rows` holds (coefficient, group, value) per term;
    returns the pairs (group, column) in order of group, and the rows with the pairs' terms reading them
    (group 0, value `first` + the pair's position)."""
    pairs = sorted({(group, value) for terms in rows for _, group, value in terms if group})
    weighted_terms = sum(1 for terms in rows for _, group, _ in terms if group)
    if not pairs or 3 * len(pairs) > weighted_terms or first + len(pairs) > VALUES_ON_STACK:
        return [], rows
    position = {pair: first + k for k, pair in enumerate(pairs)}
    return pairs, [[(c, 0, position[(g, v)]) if g else (c, g, v) for c, g, v in terms] for terms in rows]


def _words(entries: int, packing) -> int:
    """Column words that `entries` terms take: half as many (rounded up) with two columns a word."""
    return (entries + 1) // 2 if packing == "pair" else entries


def _shared_sums(rows, n_values: int):
    """The straight-line printer's shared factoring, as data. Terms of one row with the same input monomial
    and |coefficient| are summed first, c * w * (x + y - z); a signed sum that two or more rows (or input
    monomials) read is computed once per step (the car's cos/sin rotations give the same sums to many rows),
    the others stay terms. `rows` holds (coefficient, group, value) per term; returns the shared sums as
    member tuples ((+1 or -1, value), ...), the plus members first, in order of shape (plus members, length),
    and every row as units (coefficient, group, value), a sum's value being n_values + its position."""
    def classes(terms):
        by_key: Dict[Tuple[int, float], List[Tuple[int, int]]] = {}
        for coefficient, group, value in terms:
            by_key.setdefault((group, abs(coefficient)), []).append((1 if coefficient > 0 else -1, value))
        for (group, magnitude), members in by_key.items():
            sign = max(members)[0]     # +1 when any member is positive: the sum's plus members come first
            key = tuple(sorted(((s * sign, v) for s, v in members), key=lambda m: (-m[0], m[1])))
            yield group, magnitude * sign, members, key

    uses: Dict[tuple, int] = {}
    for terms in rows:
        for _, _, members, key in classes(terms):
            if len(members) > 1:
                uses[key] = uses.get(key, 0) + 1
    shared = sorted((key for key, count in uses.items() if count > 1),
                    key=lambda key: (sum(s > 0 for s, _ in key), len(key), key))
    if n_values + len(shared) > VALUES_ON_STACK:
        shared = []
    position = {key: n_values + k for k, key in enumerate(shared)}
    units_of = []
    for terms in rows:
        units = []
        for group, coefficient, members, key in classes(terms):
            if key in position:
                units.append((coefficient, group, position[key]))
            else:
                units.extend((abs(coefficient) * s, group, v) for s, v in members)
        units_of.append(units)
    return shared, units_of


def _sum_classes(sums) -> List[dict]:
    """The loops over the shared sums: one per shape, its sum written out v[sm[0]] + v[sm[1]] - v[sm[2]] (left to
    right; in step_batch over rows a0[j] + a1[j] - a2[j], over a tile v[sm[0] * TILE + q] + ..., the same order)."""
    shapes: Dict[Tuple[int, int], int] = {}
    for key in sums:
        shape = (sum(s > 0 for s, _ in key), len(key))
        shapes[shape] = shapes.get(shape, 0) + 1

    def spelled(n_plus: int, length: int, member) -> str:
        return " + ".join(member(q) for q in range(n_plus)) + "".join(f" - {member(q)}" for q in range(n_plus, length))

    classes = []
    for (n_plus, length), count in shapes.items():
        classes.append({"count": count, "length": length, "text": spelled(n_plus, length, lambda q: f"v[sm[{q}]]"),
                        "batch_text": spelled(n_plus, length, lambda q: f"a{q}[j]"),
                        "tile_text": spelled(n_plus, length, lambda q: f"v[sm[{q}] * {TILE} + q]")})
    return classes


def _step_reads(arrays, printer: TermPrinter, packing, scope: str) -> Dict[str, str]:
    """How step_batch over blocks reads the step's tables: the coefficient, value column and input group of the
    entry at position `t` of a row group whose first entry is `first` (and, two columns a word, whose first
    column word is `first_word`); `scope` names the tables from step_batch (C++: detail::)."""
    def at(key: str, index: str) -> str:
        return arrays[key].at(index, scope)

    reads = {"coefficient": printer.table_coefficient(at("coefficient", "first + t"))}
    if packing == "pair":
        reads["column"] = f"(({at('column', 'first_word + (t >> 1)')} >> (16 * (t & 1))) & 0xFFFFu)"
        reads["group"] = "0"
    elif packing == "group":
        reads["column"] = f"({at('column', 'first + t')} & 0xFFFFu)"
        reads["group"] = f"({at('column', 'first + t')} >> 16)"
    else:
        reads["column"] = at("column", "first + t")
        reads["group"] = at("term_group", "first + t")
    return reads


def context(system: MomentSystem, printer: TermPrinter, function_name, coefficient_names,
            program_printer=None, tables=None) -> Dict[str, object]:
    """Template data of the table step (the `table` variable of the C and C++ templates); `coefficient_names`
    wraps the printer so that prepared atoms are spelled as members of the coefficient struct (c->a3);
    `program_printer` spells the step program of the computed atoms (`step_program`, `coefficient_checks`:
    computed in NAME_weights_, which then returns their error code). `tables` (c_blob.Tables) makes the large
    arrays (`arrays`: coefficient, column, term_group, batch_*), numeric or bytes, and spells their reads."""
    used = used_atoms(t for terms in system.updates for t in terms)
    at_used = powers_at(used)
    slot = {j: s for s, j in enumerate(used)}

    def value(j: int) -> str:
        atom = system.input_atoms[j]
        if atom.kind == "input":
            return f"u[{atom.phase[0][0]} * stride]"
        if atom.stage == "prepare":   # computed once per call by NAME_prepare, read from the coefficients
            return f"c->{printer.atom(j)}"
        if atom.kind == "computed":   # a local of the step program
            return printer.atom(j)
        # a phase coefficient that is a parameter is read from the coefficients (c->a3 * u[0 * stride])
        reads = any(scale is not None for scale in atom.scales) or atom.offset_atom is not None
        phase = phase_text(atom.phase, atom.offset, coefficient_names(printer) if reads else printer,
                           lambda i: f"u[{i} * stride]", atom.scales, atom.offset_atom)
        return f"{function_name(atom.kind)}({phase})"

    atoms = [{"slot": slot[j], "value": value(j), "text": system.input_atoms[j].text} for j in used]
    program = [] if program_printer is None else c_coefficients.step_program(
        system, used, program_printer, lambda i: f"u[{i} * stride]")
    powers = {at_used(t.input_powers) for terms in system.updates for t in terms}
    groups, links = input_monomials(sorted(powers), len(used))
    group_of = {p: g for g, p in enumerate(groups)}
    products, product_links = moment_products({t.factors for terms in system.updates for t in terms}, system.n_moments)
    column = {f: k for k, f in enumerate(products)}
    weighted = bool(used)    # some term has an input factor: the weights w are computed
    rows = [[(t.coefficient, group_of[at_used(t.input_powers)], column[t.factors]) for t in terms]
            for terms in system.updates]
    pairs, rows = _weighted_values(rows, len(products))
    sums, units_of = _shared_sums(rows, len(products) + len(pairs))
    n_values = len(products) + len(pairs) + len(sums)
    step_weighted = any(group for units in units_of for _, group, _ in units)   # step's terms multiply by w[group]
    # two 16-bit indices in one 32-bit word, one load instead of two: a weighted term's column and group
    # ("group"), or the columns of two neighbouring terms ("pair")
    packing = ("group" if step_weighted else "pair") if max(n_values, len(groups)) <= 0xFFFF else None
    n_updates = len(system.updates)
    n_units = sum(map(len, units_of))
    table_size = n_units + sum(map(len, sums)) + len(product_links) + len(pairs) + len(groups)
    unrolled = table_size <= UNROLL_BELOW
    # unrolled, every row is written out (the compiler folds it into straight-line code); else rows longer than
    # SHORT_ROW go through the loop over partial sums
    short_row = max([SHORT_ROW] + [len(units) for units in units_of]) if unrolled else SHORT_ROW
    by_length: Dict[int, List[int]] = {}
    for row in range(n_updates):
        by_length.setdefault(min(len(units_of[row]), short_row + 1), []).append(row)
    order: List[int] = []
    columns, coefficients, term_groups, long_ends = [], [], [], []
    row_classes: List[dict] = []

    # step's row groups in its order (the first entry of each, its rows: `lanes` rows of a class, or one long row),
    # and each row's entries and a long row's padding entries, for step_batch's reading of the same tables
    row_groups: List[Tuple[int, List[int]]] = []
    row_entries: Dict[int, List[int]] = {}
    padding_entries: Dict[int, List[int]] = {}

    def add(unit, row):
        row_entries.setdefault(row, []).append(len(coefficients))
        coefficients.append(printer.table_literal(unit[0]))
        term_groups.append(unit[1])
        columns.append(unit[2] + (unit[1] << 16 if packing == "group" else 0))

    arrays: Dict[str, object] = {}

    def term(offset: int, tile: int = 0) -> str:
        return printer.table_term(offset, step_weighted, packing, tile, arrays)

    for length in sorted(by_length):
        rows = by_length[length]
        if length > short_row:
            for row in rows:
                terms = units_of[row]
                order.append(row)
                row_groups.append((len(coefficients), [row]))
                for t in terms:
                    add(t, row)
                padding = -len(terms) % LONG_STRIDE
                padding_entries[row] = list(range(len(coefficients), len(coefficients) + padding))
                columns.extend([system.n_moments] * padding)   # the value 1.0, times a zero coefficient
                coefficients.extend([printer.table_literal(0.0)] * padding)
                term_groups.extend([0] * padding)
                long_ends.append(len(coefficients))
            continue
        # rows in pairs, their terms interleaved (term i of the pair's first row, then of its second), so that
        # the two sums proceed side by side on neighbouring coefficients
        width = ROW_LANES if len(rows) >= ROW_LANES else 1
        paired = len(rows) - len(rows) % width
        for first in range(0, paired, width):
            lanes = rows[first:first + width]
            order.extend(lanes)
            row_groups.append((len(coefficients), lanes))
            for i in range(length):
                for row in lanes:
                    add(units_of[row][i], row)
            if packing == "pair" and length * width % 2:
                columns.append(system.n_moments)   # so that each row's columns start a word (never read)
        if paired:
            row_classes.append({"length": length, "count": paired // width, "lanes": width, "step": length * width,
                                "column_step": _words(length * width, packing)})
        for row in rows[paired:]:
            order.append(row)
            row_groups.append((len(coefficients), [row]))
            for t in units_of[row]:
                add(t, row)
            if packing == "pair" and length % 2:
                columns.append(system.n_moments)   # so that each row's columns start a word (never read)
        if len(rows) > paired:
            row_classes.append({"length": length, "count": len(rows) - paired, "lanes": 1, "step": length,
                                "column_step": _words(length, packing)})
    sum_members = [v for key in sums for _, v in key]
    words = [columns[k] | columns[k + 1] << 16 for k in range(0, len(columns), 2)] if packing == "pair" else columns
    largest = max([system.n_moments, len(groups), n_values, len(term_groups), len(sum_members), len(pairs)])
    index_type = "unsigned short" if largest <= 0xFFFF else "unsigned int"
    column_type = "uint_least32_t" if packing else index_type
    n_terms = sum(len(terms) for terms in system.updates)
    arithmetic = (n_units * (3 if step_weighted else 2) + len(sum_members) - len(sums) + len(pairs)
                  + len(product_links) + len(links))
    # step_batch: rows of p for the step's values above the moments, computed once per block, and the step's
    # units, trajectories innermost, while the scratch stays within RICH_SCRATCH; beyond, every term over
    # p = (1, products) as they come (the weights multiplied in per term)
    weight_rows = len(groups) if weighted else 0
    rich = (n_values + weight_rows) * batch_block(n_values + weight_rows) <= RICH_SCRATCH
    terms_of = [[(t.coefficient, group_of[at_used(t.input_powers)], column[t.factors]) for t in terms]
                for terms in system.updates]
    # Over blocks, step_batch reads the step's own tables (coefficients, columns, groups, row order: no copy in
    # another layout, half the order-8 central car's file otherwise) row group by row group, summing each row's
    # units one after the other: with the value rows, the step's units in the step's order; without, the row's
    # terms, which are the step's units where the row has no shared sum or weighted value, in the terms' order
    # (so the sums are those of the terms, as before), each term read at its position among the row group's
    # entries (batch_offset, only where some row's terms come in another order than its units). A long row's
    # zero padding is summed too: 0 * 1 added to a sum that starts at +0 changes no bit. Where a row's units
    # are not its terms and there are no value rows, step_batch keeps tables of its own, every term in row order.
    tile_step = TILE if (n_values + weight_rows + system.n_moments) * TILE <= TILE_SCRATCH else 0
    reads_step = BATCH_READS_STEP and not tile_step and (
        rich or all(sorted(terms) == sorted(units) for terms, units in zip(terms_of, units_of)))

    def batch_entries(row: int) -> List[int]:
        """The row's entries in the order step_batch sums them, then its padding."""
        entries = row_entries.get(row, [])
        if not rich:
            free: Dict[tuple, List[int]] = {}
            for entry, unit in zip(reversed(entries), reversed(units_of[row])):
                free.setdefault(unit, []).append(entry)
            entries = [free[term].pop() for term in terms_of[row]]
        return entries + padding_entries.get(row, [])

    batch_units = [(row, c, g, v) for row, units in enumerate(units_of if rich else terms_of) for c, g, v in units]
    positions = in_step_order = []
    if reads_step:
        positions = [e - first for first, rows in row_groups for row in rows for e in batch_entries(row)]
        in_step_order = [e - first for first, rows in row_groups for row in rows
                         for e in row_entries.get(row, []) + padding_entries.get(row, [])]
    p_rows = len(products) - system.n_moments    # 1 and the products; the weighted values and sums in arrays
    # of their own, so that gcc sees each sweep writing one array and reading others (vectorised at -O2)
    batch = {
        "n_units": len(batch_units),
        "weighted": any(g for _, _, g, _ in batch_units),
        "p_rows": p_rows,
        "n_weighted": len(pairs) if rich else 0,
        "n_sums": len(sums) if rich else 0,
        "first_weighted": len(products),
        "first_sum": len(products) + len(pairs),
        "sum_classes": _sum_classes(sums) if rich else [],
        # step over tiles of TILE trajectories, while a tile's values and weights fit TILE_SCRATCH (else 0)
        "tile_step": tile_step,
        "tile_unrolled": unrolled and table_size <= TILE_UNROLL_BELOW,
        # blocks of BLOCK trajectories for aliasing strides, while the block's tiles fit BLOCK_SCRATCH (else 0)
        "tile_blocks": block_sizes(n_values + system.n_moments),
        "block_aliased_rows": BLOCK_ALIASED_ROWS,
        "block_condition": BLOCK_CONDITION,
        "alias_period": ALIAS_PERIOD,
        "line_bytes": LINE_BYTES,
        "tile_long_sum": _sum_text([f"s{i}[q]" for i in range(LONG_STRIDE)], printer),
        "reads_step": reads_step,
        "offsets": positions != in_step_order,
    }
    # the values of the tables that may be emitted as bytes (c_blob; the printers make them Tables)
    if tables is None:
        tables = c_blob.Tables("c", system.name)
    scalar_type = tables.table_scalar
    arrays["coefficient"] = tables.make(tables.name("coefficient"), scalar_type, len(columns), coefficients)
    for key, ctype, n, values in (
            # declared with an entry per column (pair packing pads the columns; the rest of the array is zero)
            ("column", tables.column_type(column_type, packing), len(words), [str(c) for c in words]),
            ("term_group", index_type, len(columns), [str(g) for g in term_groups])):
        arrays[key] = tables.make(tables.name(key), ctype, n, values)
    if reads_step:
        batch.update(_step_reads(arrays, printer, packing, tables.scope), long_position="i")
        for cls in row_classes:   # term i % step of its group: the step's entries in turn, the lanes interleaved
            cls["batch_position"] = f"i % {cls['step']}"
            cls["batch_lane"] = f"i % {cls['lanes']}"
            # the ranges of i, each a loop over the block's trajectories: one, except for a class of one group,
            # whose entries all write the same rows: gcc -O3's unroll-and-jam fuses such a short loop's
            # iterations and then leaves the fused trajectory loop scalar (test_table_step_batch_vectorises)
            entries = cls["count"] * cls["step"]
            cls["batch_spans"] = [(i, i + 1) for i in range(entries)] if cls["count"] == 1 else [(0, entries)]
        if batch["offsets"]:
            largest_position = max(positions)
            offset_type = ("unsigned char" if largest_position <= 0xFF else
                           "unsigned short" if largest_position <= 0xFFFF else "unsigned int")
            arrays["batch_offset"] = tables.make(tables.name("batch_offset"), offset_type, len(positions),
                                                 [str(e) for e in positions])
            batch["long_position"] = arrays["batch_offset"].at("k", tables.scope)
            for cls in row_classes:   # the positions of the group's first row, then of its second
                cls["batch_position"] = batch["long_position"]
                cls["batch_lane"] = f"i % {cls['step']} / {cls['length']}"
    elif not tile_step:
        n_batch = len(batch_units)
        for key, ctype, values in (
                ("batch_row", index_type, [str(row) for row, _, _, _ in batch_units]),
                ("batch_coefficient", scalar_type, [printer.table_literal(c) for _, c, _, _ in batch_units]),
                ("batch_column", index_type, [str(v) for _, _, _, v in batch_units]),
                ("batch_group", index_type, [str(g) for _, _, g, _ in batch_units])):
            arrays[key] = tables.make(tables.name(key), ctype, n_batch, values)
        batch.update(coefficient=printer.table_coefficient(arrays["batch_coefficient"].at("k", tables.scope)),
                     column=arrays["batch_column"].at("k", tables.scope),
                     group=arrays["batch_group"].at("k", tables.scope))
    for cls in row_classes:
        length, width = cls["length"], cls["lanes"]
        cls["sums"] = [_sum_text([term(width * i + lane) for i in range(length)], printer) for lane in range(width)]
        cls["tile_sums"] = [_sum_text([term(width * i + lane, TILE) for i in range(length)], printer)
                            for lane in range(width)]
    batch["tile_long_terms"] = [term(i, TILE) for i in range(LONG_STRIDE)]

    def advance(terms: int, words: int) -> str:
        """The cursors' step past `terms` terms (their coefficients, `words` column words, their groups)."""
        steps = [("cf", arrays["coefficient"].advance(terms)), ("cl", arrays["column"].advance(words))]
        steps += [("gr", arrays["term_group"].advance(terms))] if step_weighted and not packing else []
        return ", ".join(f"{cursor} += {count}" for cursor, count in steps)

    for cls in row_classes:
        cls["advance"] = ", " + advance(cls["step"], cls["column_step"]) if cls["length"] else ""
    return {
        "arrays": arrays,
        # step: values v = (m, 1, products, shared sums), then each row a sum over its units
        # coefficient * w[group] * v[column]
        "n_values": n_values,
        "n_plain_values": len(products) + len(pairs),
        "n_sums": len(sums),
        "n_sum_members": len(sum_members),
        "sum_members": number_rows([str(v) for v in sum_members]),
        "sum_classes": _sum_classes(sums),
        "n_units": n_units,
        "n_products": len(product_links),
        "product_parent": number_rows([str(p) for p, _ in product_links]),
        "product_factor": number_rows([str(f) for _, f in product_links]),
        "row_order": number_rows([str(row) for row in order]),
        "row_classes": row_classes,
        "long_ends": number_rows([str(end) for end in long_ends]),
        "n_long": len(long_ends),
        "long_stride": LONG_STRIDE,
        "short_row": short_row,
        "row_lanes": ROW_LANES,
        "long_terms": [term(i) for i in range(LONG_STRIDE)],
        "long_column_step": _words(LONG_STRIDE, packing),
        "long_advance": advance(LONG_STRIDE, _words(LONG_STRIDE, packing)),
        "long_sum": _sum_text([f"s{i}" for i in range(LONG_STRIDE)], printer),
        "n_entries": len(columns),
        "column_type": column_type,
        "packing": packing,
        "n_column_words": len(words),
        "separate_groups": step_weighted and not packing,
        "n_weighted": len(pairs),
        "first_weighted": len(products),
        "weighted_group": number_rows([str(g) for g, _ in pairs]),
        "weighted_column": number_rows([str(c) for _, c in pairs]),
        "used_atoms": used,
        "weighted": weighted,
        "operations": {"arithmetic": arithmetic,
                       "transcendental": sum(system.input_atoms[j].kind in ("cos", "sin") for j in used)},
        "atoms": atoms,
        "atom_inputs": sorted({i for j in used for i, _ in system.input_atoms[j].phase}),
        "n_atoms": len(used),
        "n_groups": len(groups),
        "group_parent": number_rows([str(p) for p, _ in links]),
        "group_atom": number_rows([str(a) for _, a in links]),
        "batch": batch,
        "index_type": index_type,
        "n_terms": n_terms,
        "reads_moments": any(t.factors for terms in system.updates for t in terms),
        "uses_trig": any(system.input_atoms[j].kind in ("cos", "sin", "computed") for j in used),
        # some input monomial reads the coefficient struct (a prepared atom, or one inside a phase)
        "reads_coefficients": any("c->" in atom["value"] for atom in atoms + program),
        "step_program": program,
        "coefficient_checks": c_coefficients.checks(system, used, printer) if program else [],
        "reads_inputs": any(system.input_atoms[j].stage != "prepare" for j in used),
        "zero": printer.literal(0.0),
        "one": printer.literal(1.0),
        "size": size(system),
        "threshold": TABLE_ABOVE,
        "batch_block": batch_block((n_values if rich else len(products)) + weight_rows),
        "unrolled": unrolled,
    }
