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
(_balance), and the levels are cut into at most PROGRAM_GROUPS runs of consecutive levels, every level of a
run padded to the same shape (_level_groups: the cut that pads least), so that the JAX module evaluates each
run with one `lax.scan` (a graph that grows neither with the program's length nor with its depth: XLA's
compile time is about its kernel count, and reverse mode triples a kernel). A node is either
- a polynomial node: a sum of terms, each a coefficient times a product of registers (an Add of Muls, a
  lone Mul, a number); a level's terms are gathered by their number of factors (one class per number, each
  padded to the most any level of its run has), multiplied left to right and summed into their nodes by one segment
  sum (padding: coefficient 0.0, into a slot past the level's nodes);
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
# The levels of a program as data are evaluated in at most this many runs, each padded to its own widest
# level: one run padded every level of the central bicycle's program to its last (526 terms, where the others
# have 4-218), and the evaluation gathered 6x the terms it had; two runs take its vmapped step from 3x the numpy
# module's to ~1x, for 0.2-0.4 s more of jit(grad) compile (a scan more; bench/bench_jax.py, docs/jax.md)
PROGRAM_GROUPS = 2
_UNARY = tuple(FUNCTIONS) + (sympy.tan,)
_POWER = "integer power"   # the kind of x**n for an integer n: one kind whatever n (n is data)


@dataclass(frozen=True)
class ProgramLevel:
    """One level's nodes: `polynomials` sums of products and `unary` functions of one register, with `terms`
    products in all (for the figures in the module's comment; the data pads every level to the widest)."""

    polynomials: int
    unary: int
    terms: int


@dataclass(frozen=True)
class ProgramGroup:
    """A run of consecutive levels padded to one shape: `levels` of them, `classes` (factors, terms) of each
    number of factors of a term and `polynomials` nodes per level."""

    levels: int
    classes: Tuple[Tuple[int, int], ...]
    polynomials: int

    @property
    def shape(self) -> tuple:
        """(levels, classes, polynomials), as the module's `_Program` takes each run."""
        return (self.levels, self.classes, self.polynomials)


@dataclass(frozen=True)
class ProgramTable:
    """A run-time program as data (see the module docstring). `inputs` names the locals the evaluation reads
    (in register order from 1), `kinds` spells each unary function but the integer powers as an expression of
    `x`, `outputs` the register of each of the program's outputs (in its order), `output_names` their names.
    The levels are cut into `groups`, runs of levels of one shape (ProgramGroup), and every level has `runs`
    (kind, nodes) of unary nodes (a kind indexes `kinds`, then x**n, x**-n); `bits` is the number of bits of
    the largest integer power (0: none)."""

    constant: str
    inputs: Tuple[str, ...]
    kinds: Tuple[str, ...]
    levels: Tuple[ProgramLevel, ...]
    groups: Tuple[ProgramGroup, ...]
    runs: Tuple[Tuple[int, int], ...]
    bits: int
    n_registers: int
    output_names: Tuple[str, ...]
    arrays: Tuple[TableArray, ...]

    @property
    def input_tuple(self) -> str:
        return "(" + "".join(f"{name}, " for name in self.inputs) + ")"

    def output_index(self, name: str) -> int:
        return self.output_names.index(name)

    @property
    def group_shapes(self) -> tuple:
        """Each run's (levels, classes, polynomials), the literal the module's `_Program` takes."""
        return tuple(group.shape for group in self.groups)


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


def _level_groups(level_counts: List[List[int]], widths: List[int], runs: int) -> List[Tuple[int, int]]:
    """(first, last) levels of at most `runs` runs of consecutive levels whose levels, each padded to its run's
    most terms of every width, gather the fewest entries (a term of w factors reads w registers and is one
    term); `level_counts[k]` are level k's terms of each width. A small dynamic programme over the cuts."""
    levels = len(level_counts)

    def padded(first: int, last: int) -> int:
        return (last - first) * sum((w + 1) * max(level_counts[k][c] for k in range(first, last))
                                    for c, w in enumerate(widths))

    # best[j]: (entries, cuts) of the levels < j in the runs so far; each pass allows one run more
    best: List[Tuple[float, List[Tuple[int, int]]]] = [(0, [])] + [(float("inf"), [])] * levels
    for _ in range(max(1, min(runs, levels))):
        best = [best[0]] + [min(((best[i][0] + padded(i, j), best[i][1] + [(i, j)]) for i in range(j)
                                 if best[i][0] < float("inf")), key=lambda entry: entry[0])
                            for j in range(1, levels + 1)]
    return best[levels][1]


def program_table(constant: str, program: RuntimeProgram, printer,
                  groups_at_most: int = PROGRAM_GROUPS) -> ProgramTable:
    """The ProgramTable of `program`, its unary functions spelled by `printer` (the target's program printer),
    its levels in at most `groups_at_most` runs."""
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
    levels = [by_level[level] for level in sorted(by_level)]
    polynomial = [[n for n in level if n.terms is not None] for level in levels]
    def kind_of(node: _Node) -> int:   # x**-n a kind after x**n
        return kind_index[node.kind] + (node.kind == _POWER and node.exponent < 0)

    # per kind the same number of slots in every level (the most any level has), so that each function runs
    # on its own nodes only
    runs = tuple((kind, max(sum(1 for n in level if n.terms is None and kind_of(n) == kind) for level in levels))
                 for kind in sorted({kind_of(n) for level in levels for n in level if n.terms is None}))
    unary = [[n for kind, _ in runs for n in level if n.terms is None and kind_of(n) == kind] for level in levels]
    # the terms of each number of factors in a class of their own, so that a term of one factor reads one
    widths = sorted({len(f) or 1 for level in polynomial for n in level for _, f in n.terms} or {1})
    level_counts = [[sum(1 for n in level for _, f in n.terms if (len(f) or 1) == w) for w in widths]
                    for level in polynomial]
    unaries = sum(count for _, count in runs)
    groups, register = [], base
    for first, last in _level_groups(level_counts, widths, groups_at_most):
        counts = [max(level_counts[k][c] for k in range(first, last)) for c in range(len(widths))]
        counts[0] = max(counts[0], 1)   # a run of unary nodes alone still has a (padding) term
        polynomials = max([len(polynomial[k]) for k in range(first, last)] + [1])
        groups.append(ProgramGroup(last - first, tuple(zip(widths, counts)), polynomials))
        block = polynomials + unaries
        for k in range(first, last):   # level k's registers: its run's block k, its polynomials, its unaries
            start = register + (k - first) * block
            for j, node in enumerate(polynomial[k]):
                node.register = start + j
            slot = start + polynomials
            for kind, count in runs:
                for j, node in enumerate(n for n in unary[k] if kind_of(n) == kind):
                    node.register = slot + j
                slot += count
        register += (last - first) * block
    reads, coefficients, slots, operands, exponents = [], [], [], [], []
    level_group = [group for group in groups for _ in range(group.levels)]
    for k in range(len(levels)):
        group = level_group[k]
        for width, count in group.classes:
            filled = 0
            for j, node in enumerate(polynomial[k]):
                for coefficient, factors in node.terms:
                    if (len(factors) or 1) == width:
                        reads += [nodes.nodes[f].register for f in factors] + [0] * (width - len(factors))
                        coefficients.append(coefficient)
                        slots.append(j)
                        filled += 1
            reads += [0] * (width * (count - filled))
            coefficients += [0.0] * (count - filled)
            slots += [group.polynomials] * (count - filled)   # a slot past the level's nodes, dropped
        for kind, count in runs:   # padded with register 0 (1.0, in every function's domain) and n = 0
            run = [n for n in unary[k] if kind_of(n) == kind]
            operands += [nodes.nodes[n.operand].register for n in run] + [0] * (count - len(run))
            exponents += [abs(n.exponent) for n in run] + [0] * (count - len(run))
    n_registers = register
    index = index_dtype(max(n_registers, max(g.polynomials for g in groups) + unaries + 1))
    arrays = (encoded("coefficients", "f8", coefficients), encoded("reads", index, reads),
              encoded("slots", index, slots), encoded("operands", index, operands),
              encoded("exponents", "u2", exponents),
              encoded("outputs", index, [nodes.nodes[k].register for k in outputs]))
    summary = tuple(ProgramLevel(len(p), len(u), sum(len(n.terms) for n in p)) for p, u in zip(polynomial, unary))
    bits = max([abs(n.exponent) for level in unary for n in level]).bit_length() if any(
        n.kind == _POWER for level in unary for n in level) else 0
    return ProgramTable(constant, tuple(program.inputs), tuple(kind_order), summary, tuple(groups), runs, bits,
                        n_registers, program.output_names, arrays)
