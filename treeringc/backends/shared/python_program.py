"""A run-time program as data: the step's run-time coefficients (MomentSystem.step_coefficients, a CSE'd
straight-line program of the inputs and prepared atoms) as index and coefficient arrays that a loop of a few
array operations per level evaluates, instead of one operation per node (issue 28: the central bicycle's
556-line program took XLA 14 s to compile as straight-line jnp, 32 s under jax.grad).

Takes a RuntimeProgram and the program printer of the target; gives a `ProgramTable`, which the JAX module
prints as one constant (`_COEFFICIENTS = _Program(...)`) and evaluates with `_program_values` (both in
jax/program_data.jinja); `atom_rows` hands its outputs to the table step as one array.

The program becomes a register file: register 0 holds 1.0, registers 1.. the program's inputs, and every
distinct node of its expressions one register in the block of its level (a node comes after its operands;
inputs are level 0). Nodes are placed on the least loaded level that their operands and consumers allow
(_balance), a level is split into passes where that pads less (_passes), and every pass is padded to the
same shape, so that the JAX module evaluates the passes with one `lax.scan` (a graph that grows neither with the program's length nor with its depth: XLA's compile time
is about its kernel count, and reverse mode triples a kernel). A node is either
- a polynomial node: a sum of terms, each a coefficient times a product of registers (an Add of Muls, a
  lone Mul, a number); a pass's nodes are ranked by their number of terms (most first: the rank is the
  register), and its terms laid out in `columns`: column t holds the t-th term of each node that has more
  than t, so the first `columns[t]` nodes; each term's factors are padded to `width` (the most of any term)
  with register 0 (1.0, exact) and a column to its size with coefficient 0.0. A pass gathers every term's
  factors at once, multiplies them left to right and adds column t to the first `columns[t]` sums, each
  node's terms in their order: no scatter (XLA:CPU's scatter was most of the program's time under vmap,
  issue 28; one gather of every width beat one per number of factors, measured). A node of more than
  _TERMS_PER_NODE terms is a sum of partial sums of that many, so that the columns stay few;
- a unary node: a function of one register (tan, exp, expm1, ..., a reciprocal, a square root), one run of
  slots per distinct function (its `kind`, spelled by the target's program printer exactly as the
  straight-line program spells it, so both compute the same function), padded with register 0 (1.0, in
  every function's domain); every integer power x**n is one kind whose n is data, computed from the binary
  powers of x as `lax.integer_pow` computes x**n (the same products; x**-n its reciprocal).
The CSE structure is kept (no expansion of products of sums), so the floating point operations are the
straight-line program's up to the order of each sum's terms and of a product's factors.

`chosen` decides between the straight-line and the data forms by the number of operations against a threshold
(PROGRAM_ABOVE) or `--step-style`; `data_form` gives the table where chosen.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import sympy

from ...ir.runtime import FUNCTIONS, RuntimeProgram
from .python_table import TableArray, encoded, index_dtype

# Above this many operations (sympy.count_ops over the assignments) the JAX module computes the step's
# run-time coefficients as data: the paper-size programs (tens of operations) stay straight-line, where XLA
# compiles them in milliseconds; bench/bench_jax.py measures the central bicycle (1936 operations).
PROGRAM_ABOVE = 300
# A level is split into consecutive passes of the scan where that pads less: every pass is padded to the
# widest, and the central bicycle's last level (407 terms, 203 sums) padded its other 23 levels (4-218 terms)
# to 526 terms; in passes of at most 1/parts of the widest level's terms of each width (parts up to
# _SPLIT_AT_MOST, the fewest padded entries plus _PASS_ENTRIES per pass, a pass's fixed cost), one scan still
# evaluates the program, so XLA compiles the same graph (a second scan over the widest levels, measured,
# added 1.4 s to the raw bicycle's jit(grad))
_SPLIT_AT_MOST = 16
_PASS_ENTRIES = 256
# A polynomial node of more terms is a sum of partial sums of at most this many (nodes of their own, a level
# earlier): a pass adds one column per term of its longest node, each an operation of the graph
_TERMS_PER_NODE = 4
_UNARY = tuple(FUNCTIONS) + (sympy.tan,)
_POWER = "integer power"   # the kind of x**n for an integer n: one kind whatever n (n is data)


@dataclass(frozen=True)
class ProgramLevel:
    """One pass's nodes (a level, or part of one: _passes): `polynomials` sums of products and `unary`
    functions of one register, with `terms` products in all (for the figures in the module's comment; the
    data pads every pass to the widest)."""

    polynomials: int
    unary: int
    terms: int


@dataclass(frozen=True)
class ProgramTable:
    """A run-time program as data (see the module docstring). `inputs` names the locals the evaluation reads
    (in register order from 1), `kinds` spells each unary function but the integer powers as an expression of
    `x`, `outputs` the register of each of the program's outputs (in its order), `output_names` their names.
    Every level is padded to the same shape: `columns` of terms (column t: the t-th term of the first
    `columns[t]` polynomial nodes, ranked by their number of terms: columns[0] is their number), `width`
    factors of each term, and `runs` (kind, nodes) of unary nodes (a kind indexes `kinds`, then x**n, x**-n); `bits` is the number of bits of the largest integer power (0: none)."""

    constant: str
    inputs: Tuple[str, ...]
    kinds: Tuple[str, ...]
    levels: Tuple[ProgramLevel, ...]
    n_levels: int
    width: int
    columns: Tuple[int, ...]
    runs: Tuple[Tuple[int, int], ...]
    bits: int
    n_registers: int
    output_names: Tuple[str, ...]
    arrays: Tuple[TableArray, ...]

    @property
    def in_tables_file(self) -> bool:
        """Whether the arrays are read from the module's tables file (the constant is then built on first use)."""
        return any(array.offset is not None for array in self.arrays)

    @property
    def input_tuple(self) -> str:
        return "(" + "".join(f"{name}, " for name in self.inputs) + ")"

    def output_index(self, name: str) -> int:
        return self.output_names.index(name)


def program_size(program: RuntimeProgram) -> int:
    return sum(int(sympy.count_ops(value)) for _, value in program.assignments)


def chosen(program: RuntimeProgram, style: str, above: int = PROGRAM_ABOVE) -> bool:
    """Whether `program` is to be printed as data: forced by `style` ("table", "straight"), else ("auto")
    when it has more than `above` operations."""
    if not program or style == "straight":
        return False
    return style == "table" or program_size(program) > above


def data_form(program: RuntimeProgram, style: str, above: int, printer) -> Optional["ProgramTable"]:
    """The ProgramTable of `program` where `chosen`, else None; None as well when a node is one the data form
    does not evaluate (a function of several arguments): that program stays straight-line code."""
    if not chosen(program, style, above):
        return None
    try:
        return program_table("_COEFFICIENTS", program, printer)
    except _Unsupported:
        return None


class _Unsupported(Exception):
    """A node the data form does not evaluate (a function of several arguments): the program stays code."""


@dataclass
class _Node:
    level: int
    terms: Optional[List[Tuple[float, Tuple[int, ...]]]] = None   # a polynomial node: (coefficient, node ids)
    kind: Optional[str] = None                                     # a unary node: its function and operand
    operand: int = 0
    exponent: int = 0                                              # kind _POWER: the integer power
    register: int = -1


class _Nodes:
    """The program's distinct nodes (deduplicated by expression), each with its level."""

    def __init__(self, program: RuntimeProgram, spell):
        self.program, self.spell = program, spell
        self.nodes: List[_Node] = [_Node(0)] + [_Node(0) for _ in program.inputs]   # 1.0, then the inputs
        self.named: Dict[str, int] = {name: k + 1 for k, name in enumerate(program.inputs)}
        self.seen: Dict[sympy.Expr, int] = {}
        self.kinds: List[str] = []

    def build(self) -> List[int]:
        """The node of each output, having added every node of the program's assignments."""
        for name, value in self.program.assignments:
            self.named[name] = self.node(value)
        return [self.named[name] for name in self.program.output_names]

    def add(self, node: _Node, key: sympy.Expr) -> int:
        self.nodes.append(node)
        self.seen[key] = len(self.nodes) - 1
        return len(self.nodes) - 1

    def node(self, expr: sympy.Expr) -> int:
        if expr.is_Symbol:
            return self.named[expr.name]
        if expr in self.seen:
            return self.seen[expr]
        if expr.is_Add:
            return self.polynomial([self.term(arg) for arg in expr.args], expr)
        if expr.is_Pow and expr.exp.is_Integer:
            operand = self.node(expr.base)
            node = _Node(self.nodes[operand].level + 1, kind=_POWER, operand=operand, exponent=int(expr.exp))
            return self.add(node, expr)
        if expr.is_Pow and expr.exp.is_Number:
            return self.unary(sympy.Pow(sympy.Symbol("x", real=True), expr.exp), expr.base, expr)
        if isinstance(expr, _UNARY) and len(expr.args) == 1:
            return self.unary(expr.func(sympy.Symbol("x", real=True)), expr.args[0], expr)
        if expr.is_Number or expr.is_Mul:
            coefficient, factors = self.term(expr)
            if coefficient == 1.0 and len(factors) == 1:
                return factors[0]
            return self.polynomial([(coefficient, factors)], expr)
        raise _Unsupported(str(expr.func))

    def term(self, expr: sympy.Expr) -> Tuple[float, Tuple[int, ...]]:
        """(coefficient, factor nodes) of one term of a sum: its numbers multiplied, each other factor a node."""
        numbers = [arg for arg in sympy.Mul.make_args(expr) if arg.is_Number]
        factors = tuple(self.node(arg) for arg in sympy.Mul.make_args(expr) if not arg.is_Number)
        return float(sympy.Mul(*numbers)), factors

    def polynomial(self, terms, key) -> int:
        if len(terms) > _TERMS_PER_NODE:   # partial sums of consecutive terms, each a node (not shared by key)
            partial = []
            for start in range(0, len(terms), _TERMS_PER_NODE):
                chunk = terms[start:start + _TERMS_PER_NODE]
                level = 1 + max([self.nodes[f].level for _, factors in chunk for f in factors] + [0])
                self.nodes.append(_Node(level, terms=chunk))
                partial.append((1.0, (len(self.nodes) - 1,)))
            terms = partial
            if len(terms) > _TERMS_PER_NODE:
                return self.polynomial(terms, key)
        level = 1 + max([self.nodes[f].level for _, factors in terms for f in factors] + [0])
        return self.add(_Node(level, terms=terms), key)

    def unary(self, function: sympy.Expr, argument: sympy.Expr, key) -> int:
        kind = self.spell(function)
        if kind not in self.kinds:
            self.kinds.append(kind)
        operand = self.node(argument)
        return self.add(_Node(self.nodes[operand].level + 1, kind=kind, operand=operand), key)


def atom_rows(indices, system, table: ProgramTable, atom_name) -> str:
    """The argument a step table takes for its atoms `indices` (of system.input_atoms) when the run-time
    coefficients are the array `coefficients` (the values of `table`): `_atom_rows((parts), batch, dtype)`,
    each part a tuple of atoms by name or a slice of `coefficients` (a run of consecutive outputs), so that
    the atoms reach the table as one array, not one slice and one stack entry per atom (a graph that grows
    with the coefficients: 300 slices were a third of the central bicycle's jit(grad) graph)."""
    parts: List[list] = []
    for j in indices:
        atom = system.input_atoms[j]
        row = table.output_index(atom.output) if atom.kind == "computed" else None
        last = parts[-1] if parts else None
        if row is None:
            if last is not None and last[0] is None:
                last[1].append(atom_name(j))
            else:
                parts.append([None, [atom_name(j)]])
        elif last is not None and last[0] is not None and last[1] == row:
            last[1] += 1
        else:
            parts.append([row, row + 1])
    text = "".join(f"({''.join(name + ', ' for name in names)}), " if start is None
                   else f"coefficients[{start}:{names}], " for start, names in parts)
    return f"_atom_rows(({text}), batch, dtype)"


def _balance(nodes: List[_Node], base: int) -> None:
    """Moves each polynomial node to the level with the fewest terms so far among those its operands and its
    consumers allow (between one past its operands' and one before its first consumer's latest level; unary
    nodes as early as they can be): every level is padded to the longest, so balanced levels pad least
    (the central bicycle's 1740 terms in 9 levels: the longest 660 as early as possible, 277 balanced)."""
    def operands(node: _Node) -> List[int]:
        return [f for _, factors in node.terms for f in factors] if node.terms is not None else [node.operand]

    last = max(node.level for node in nodes)
    latest = [last] * len(nodes)
    for k in reversed(range(base, len(nodes))):
        for operand in operands(nodes[k]):
            latest[operand] = min(latest[operand], latest[k] - 1)
    load: Dict[int, int] = {}
    for k in range(base, len(nodes)):
        node = nodes[k]
        earliest = 1 + max([nodes[operand].level for operand in operands(node)] + [0])
        if node.terms is not None:
            node.level = min(range(earliest, latest[k] + 1), key=lambda level: (load.get(level, 0), level))
            load[node.level] = load.get(node.level, 0) + len(node.terms)
        else:
            node.level = earliest


def _passes(levels: List[List[_Node]]) -> List[List[_Node]]:
    """The levels' nodes as passes of the scan: each level's polynomial nodes in order, in passes of at most
    a cap of terms of each number of factors (the widest level's over `parts`, at least the largest node's),
    its unary nodes in its first pass; of the caps for parts = 1.._SPLIT_AT_MOST the one whose passes, each
    padded to the same columns (program_table), have the fewest entries (a term: its `width` reads and
    itself; and _PASS_ENTRIES per pass). A pass reads only earlier levels' registers, so any split is exact."""
    widths = sorted({len(f) or 1 for level in levels for n in level if n.terms is not None for _, f in n.terms}
                    or {1})

    def counts(nodes: List[_Node]) -> List[int]:
        return [sum(1 for n in nodes if n.terms is not None for _, f in n.terms if (len(f) or 1) == w)
                for w in widths]

    largest_node = [max([counts([n])[c] for level in levels for n in level] + [0]) for c in range(len(widths))]
    widest_level = [max(counts(level)[c] for level in levels) for c in range(len(widths))]
    best: Optional[Tuple[int, List[List[_Node]]]] = None
    for parts in range(1, _SPLIT_AT_MOST + 1):
        caps = [max(node, -(-level // parts)) for node, level in zip(largest_node, widest_level)]
        passes = []
        for level in levels:
            current = [n for n in level if n.terms is None]
            filled = [0] * len(widths)
            for node in (n for n in level if n.terms is not None):
                terms = counts([node])
                if any(f + t > cap for f, t, cap in zip(filled, terms, caps)) and filled != [0] * len(widths):
                    passes.append(current)
                    current, filled = [], [0] * len(widths)
                current.append(node)
                filled = [f + t for f, t in zip(filled, terms)]
            passes.append(current)
        columns = _columns([[n for n in p if n.terms is not None] for p in passes])
        entries = len(passes) * ((widths[-1] + 1) * sum(columns) + _PASS_ENTRIES)
        if best is None or entries < best[0]:
            best = (entries, passes)
    return best[1]


def _columns(polynomial: List[List[_Node]]) -> Tuple[int, ...]:
    """Column t's size: the most nodes of more than t terms in any pass (at least one sum in column 0)."""
    longest = max([len(n.terms) for nodes in polynomial for n in nodes] + [1])
    columns = [max([sum(1 for n in nodes if len(n.terms) > t) for nodes in polynomial] + [0]) for t in range(longest)]
    return (max(1, columns[0]),) + tuple(columns[1:])


def program_table(constant: str, program: RuntimeProgram, printer) -> ProgramTable:
    """The ProgramTable of `program`, its unary functions spelled by `printer` (the target's program printer)."""
    nodes = _Nodes(program, printer.doprint)
    outputs = nodes.build()
    kind_order = sorted(nodes.kinds)   # a node's kind index, independent of the order of first use
    # the kinds after the spelled ones: x**n, x**-n, and the padding's (which computes nothing)
    kind_index = {**{kind: k for k, kind in enumerate(kind_order)}, _POWER: len(kind_order)}
    base = 1 + len(program.inputs)
    for k in range(base):
        nodes.nodes[k].register = k
    _balance(nodes.nodes, base)
    by_level: Dict[int, List[_Node]] = {}
    for node in nodes.nodes[base:]:
        by_level.setdefault(node.level, []).append(node)
    levels = _passes([by_level[level] for level in sorted(by_level)])
    # each pass's sums ranked by their number of terms, most first (ties in the program's order)
    polynomial = [sorted((n for n in level if n.terms is not None), key=lambda n: -len(n.terms)) for level in levels]
    def kind_of(node: _Node) -> int:   # x**-n a kind after x**n
        return kind_index[node.kind] + (node.kind == _POWER and node.exponent < 0)

    # per kind the same number of slots in every level (the most any level has), so that each function runs
    # on its own nodes only
    runs = tuple((kind, max(sum(1 for n in level if n.terms is None and kind_of(n) == kind) for level in levels))
                 for kind in sorted({kind_of(n) for level in levels for n in level if n.terms is None}))
    unary = [[n for kind, _ in runs for n in level if n.terms is None and kind_of(n) == kind] for level in levels]
    width = max([len(f) for level in polynomial for n in level for _, f in n.terms] + [1])
    columns = _columns(polynomial)
    polynomials = columns[0]
    unaries = sum(count for _, count in runs)
    block = polynomials + unaries
    for k, level in enumerate(levels):   # level k's registers: base + k * block + its polynomials, its unaries
        for j, node in enumerate(polynomial[k]):
            node.register = base + k * block + j
        slot = base + k * block + polynomials
        for kind, count in runs:
            for j, node in enumerate(n for n in unary[k] if kind_of(n) == kind):
                node.register = slot + j
            slot += count
    reads, coefficients, operands, exponents = [], [], [], []
    for k in range(len(levels)):
        for t, count in enumerate(columns):   # the first `count` nodes' t-th terms
            for node in polynomial[k][:count]:   # 0.0 * 1.0 past a node's last
                coefficient, factors = node.terms[t] if t < len(node.terms) else (0.0, ())
                reads += [nodes.nodes[f].register for f in factors] + [0] * (width - len(factors))
                coefficients.append(coefficient)
            reads += [0] * (width * (count - len(polynomial[k][:count])))
            coefficients += [0.0] * (count - len(polynomial[k][:count]))
        for kind, count in runs:   # padded with register 0 (1.0, in every function's domain) and n = 0
            run = [n for n in unary[k] if kind_of(n) == kind]
            operands += [nodes.nodes[n.operand].register for n in run] + [0] * (count - len(run))
            exponents += [abs(n.exponent) for n in run] + [0] * (count - len(run))
    n_registers = base + len(levels) * block
    index = index_dtype(n_registers)
    arrays = (encoded("coefficients", "f8", coefficients), encoded("reads", index, reads),
              encoded("operands", index, operands),
              encoded("exponents", "u2", exponents),
              encoded("outputs", index, [nodes.nodes[k].register for k in outputs]))
    summary = tuple(ProgramLevel(len(p), len(u), sum(len(n.terms) for n in p)) for p, u in zip(polynomial, unary))
    bits = max([abs(n.exponent) for level in unary for n in level]).bit_length() if any(
        n.kind == _POWER for level in unary for n in level) else 0
    return ProgramTable(constant, tuple(program.inputs), tuple(kind_order), summary,
                        len(levels), width, columns, runs, bits, n_registers,
                        program.output_names, arrays)
