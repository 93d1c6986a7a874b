"""What the C and C++ backends share: the printer's term spelling and the data their templates loop over.

Takes a MomentSystem, the language's printer (CFamilyTerms mixed in before SymPy's C or C++ printer), the
scalar type's spelling and the Options; `context` gives the template variables every C and C++ template
reads (docs/templates.md lists them). The parts live beside it:
- c_step: the layout of the straight-line step (locals, shared products and sums, balanced update lines);
- c_table: the table step that replaces it for large bases;
- c_starts: the start functions (point and Gaussian starts) and central coordinates' conversions;
- c_parameters: the coefficient struct and NAME_prepare of run-time parameters.
Above SPLIT_ABOVE moments the straight-line step is split into chunks of CHUNK_SIZE updates (c_step.StepPart:
what a chunk reads), each a function of its own, which keeps compile time and memory of large bases in check.
The printer decides every spelling (literals, powers, function names, the scalar type).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

from ...ir.types import MomentSystem
from ...options import Options
from ..escape import c_str as c_string
from . import c_coefficients, c_start_tables, c_table
from .c_starts import conversions, gaussian_start, point_start, point_start_table
from .plain_printing import PlainProducts, RenamedSymbols
from .c_step import CoefficientNames, StepLayout, balanced_lines, part_data  # noqa: F401 - balanced_lines for tests
from .terms import (TermPrinter, batch_block, closure_label, comment_lines, constraint_data, exponential_data,
                    stamp)


class CFamilyTerms(PlainProducts, RenamedSymbols, TermPrinter):
    """What the C and C++ printers share: integer powers as products, index-based local names. Listed
    before SymPy's printer in the bases, so these methods win."""

    def _print_Float(self, expr):
        return self.literal(float(expr))

    def _print_Pow(self, expr):
        if expr.exp.is_Integer and expr.exp > 0:
            # parenthesised: the product may land in a denominator (a / (x * x))
            text = self.power(self.parenthesize(expr.base, 100), int(expr.exp))
            return text if expr.exp == 1 else f"({text})"
        return super()._print_Pow(expr)

    def power(self, base: str, exponent: int) -> str:
        return " * ".join([base] * exponent)

    def moment(self, index: int) -> str:
        return f"m{index}"

    def atom(self, index: int) -> str:
        return f"a{index}"

    def table_literal(self, value: float) -> str:
        """A coefficient in a table of the table step (c_table): by default the literal itself."""
        return self.literal(value)

    def table_coefficient(self, text: str) -> str:
        """A coefficient read from a table, as the step multiplies by it."""
        return text

    def table_term(self, offset: int, weighted: bool, packing=None, tile: int = 0, arrays=None) -> str:
        """Term `offset` of a row of the table step: the row's coefficients `cf`, input groups `gr` and value
        columns `cl` start at its first term. `packing` "group": `cl` holds column + 65536 x group in one
        word; "pair": the columns of terms 2k and 2k + 1 in word k (low half first). With `tile`, the values
        and weights of `tile` trajectories side by side: v[value * tile + q], w[group * tile + q] (lane q).
        `arrays` maps coefficient, column and term_group to their c_blob.Tables, which spell the reads (byte
        tables through loaders); without, cf[k]."""
        def at(index: str, simple: bool = True) -> str:
            if not tile:
                return index
            return f"{index if simple else '(' + index + ')'} * {tile} + q"

        def read(key: str, cursor: str, k: int) -> str:
            return arrays[key].read(cursor, k) if arrays else f"{cursor}[{k}]"

        coefficient = self.table_coefficient(read("coefficient", "cf", offset))
        if packing == "group":
            word = read("column", "cl", offset)
            return (f"{coefficient} * w[{at(f'{word} >> 16', False)}] * "
                    f"v[{at(f'{word} & 0xFFFFu', False)}]")
        if packing == "pair":
            word = read("column", "cl", offset // 2)
            return (f"{coefficient} * v[{at(f'{word} & 0xFFFFu', False)}]" if offset % 2 == 0 else
                    f"{coefficient} * v[{at(f'{word} >> 16', False)}]")
        weight = f" * w[{at(read('term_group', 'gr', offset))}]" if weighted else ""
        return f"{coefficient}{weight} * v[{at(read('column', 'cl', offset))}]"


# A step of more than SPLIT_ABOVE moments is emitted as chunk functions of CHUNK_SIZE updates each: one
# straight-line function of thousands of terms costs gcc minutes and gigabytes in register allocation (the
# order-6 car, 607 moments: about 100 s and 1.2 GiB at -O2, split: 12 s and 0.3 GiB), while below a few
# hundred moments one function compiles in seconds and runs faster (bench/bench_c_compile.py and
# docs/c-cpp.md give the figures). Module constants, so that tests can force splitting on a small system.
SPLIT_ABOVE = 256
CHUNK_SIZE = 32
COEFFICIENT_BLOCK_DOUBLES = 4096
COEFFICIENT_BLOCK_MAX = 32


def context(system: MomentSystem, printer: TermPrinter, scalar: str, function_name, options: Options,
            program_printer=None, tables=None) -> dict:
    """Template data shared by the C and C++ templates; `function_name(kind)` spells cos/sin. Large steps
    are emitted as tables driven by loops (c_table; `table` is then set and the straight-line data empty).
    The table step reads prepared atoms (run-time parameters) from the coefficient struct as it reads
    input atoms. `program_printer` spells the step program of the computed atoms (c_coefficients), and
    `parameter(i)` the parameters it reads. `tables` (c_blob.Tables) makes the large arrays, numeric or as bytes;
    `blob_loaders` is then what the loader functions the byte tables need are made of (c_blob.Tables.loaders)."""
    initial_locals, initial_values = point_start(system, printer, function_name)
    gaussian = gaussian_start(system, printer)
    # a run-time exponential has no table step
    # a closure program (derived moments computed before the updates) is read by the straight-line step alone
    # an integrated closure neither: its updates are dm/dt, which only the straight-line RK4 step integrates
    # (a table step of them would be the rate itself, not a step)
    if (system.exponential is None and system.integrator is None and not system.closure_program
            and c_table.chosen(system, options.step_style)):
        table = c_table.context(system, printer, function_name, CoefficientNames, program_printer, tables)
        if system.initial_default is not None:
            table["initial_default"] = c_table.number_rows([printer.table_literal(v) for v in system.initial_default])
        table["point_start"] = None if system.central else point_start_table(system, initial_locals, printer)
        whole, chunks, operations, trig = {"atoms": []}, [], table["operations"], table["uses_trig"]
    else:
        table, (whole, chunks, operations, trig) = None, _straight_line(system, printer, function_name,
                                                                        program_printer)
    # the start functions as data (c_start_tables) with the table step or past STARTS_AS_DATA_ABOVE moments
    starts_as_data = c_start_tables.chosen(system, options.step_style, table is not None)
    point_table = (None if not starts_as_data else table["point_start"] if table and not system.central
                   else point_start_table(system, initial_locals, printer))
    rhs = None
    if system.rhs is not None:   # dm/dt of the moment ODE: laid out like a step over the rhs terms
        rhs_layout = StepLayout(replace(system, updates=system.rhs), printer)
        rhs = part_data(rhs_layout, rhs_layout.part(range(system.n_moments)), printer, function_name,
                        program_printer)
    exponential = exponential_data(system, printer)
    if exponential is not None:   # A(u) m and b(u) of the run-time exponential, laid out like steps
        for key in ("linear", "forcing"):
            part_layout = StepLayout(replace(system, updates=getattr(system.exponential, key)), printer)
            exponential[key + "_part"] = _exponential_part(part_layout, printer, function_name)
        exponential.update(c_coefficients.exponential_data(system, printer, program_printer))
        # a prepared flow's step, flow m + gain c over the entries that can be non-zero (the same text in C and C++)
        exponential["step_rows"] = [{"index": row["index"], "terms": [f"c->flow[{slot}] * x{j}" for slot, j in row["flow"]]
                                     + [f"c->gain[{slot}]" + ("" if k is None else f" * b[{k}]") for slot, k in row["gain"]]}
                                    for row in exponential["flow_rows"]]
    if system.integrator is not None:     # RK4 on the closed moment ODE calls one whole rate function
        chunks = []
    conversion_tables = c_start_tables.conversion_tables(system, printer, tables) if starts_as_data else None
    return {
        "blob_loaders": tables.loaders() if tables else None,
        "rhs": rhs,
        "exponential": exponential,
        "integrator": system.integrator,
        "system": system,
        "stamp": stamp(system, options),
        "description": comment_lines("\n\n".join((system.description,) + system.notes)
                                     if system.description else "\n\n".join(system.notes), 96),
        "time_step": None if system.time_step is None else repr(float(system.time_step)),
        "prefix": system.name,
        "macro_prefix": system.name.upper(),
        "scalar": scalar,
        "n_states": len(system.declared_states),
        "n_inputs": len(system.inputs),
        "n_moments": system.n_moments,
        "moment_names": [c_string(name) for name in system.moments],
        "moment_rows": comment_lines("\n".join(f"{k:4d}  {name}" for k, name in enumerate(system.moments)), 96),
        "state_rows": comment_lines("\n".join(f"{i:4d}  {name}{' (angle, in radians)' if s.is_angle else ''}"
                                              for i, (name, s) in enumerate(zip(system.declared_states,
                                                                                 system.initial_states))), 96),
        "input_rows": comment_lines("\n".join(f"{i:4d}  {name}" for i, name in enumerate(system.inputs)), 96),
        **whole,
        "whole": whole,
        "table": table,
        # the split step (empty below CHUNK_SIZE moments, where the step is one function)
        "chunks": chunks,
        "chunk_size": CHUNK_SIZE,
        "batch_block": table["batch_block"] if table else batch_block(system.n_moments),
        # step_batch computes cos/sin atoms for blocks of this many trajectories first, since a loop with
        # calls to cos/sin does not vectorise
        "atom_block": 64,
        # propagate computes the run-time coefficients of this many steps before running them (0: per step)
        "coefficient_block": coefficient_block(system, whole, chunks, table),
        "initial_locals": initial_locals,
        "initial_values": initial_values,
        **c_coefficients.coefficient_data(system, printer, scalar == "Scalar"),
        # an approximate system's propagate returns the closure's breakdown (negative codes) besides these
        "propagate_type": "long" if system.approximate else c_coefficients.coefficient_data(
            system, printer, False)["step_type"],
        "uses_math": trig or bool(exponential) or system.approximate or any(s.is_angle for s in system.initial_states)
        or gaussian["uses_math"] or bool(system.constraints),
        "gaussian": gaussian,
        "gaussian_table": c_start_tables.gaussian_table(system, printer) if starts_as_data else None,
        "point_table": point_table,
        "conversion_tables": conversion_tables,
        "initial_default": None if system.initial_default is None
        else [printer.literal(v) for v in system.initial_default],
        "constraints": constraint_data(system, printer),
        "constraint_names": [c_string(c.name) for c in system.constraints],
        "risk4": any(c.order == 4 for c in system.constraints),
        "operations": operations,
        "central": system.central,
        "closure": _closure_data(system),
        **conversions(system, printer),
    }


def coefficient_block(system: MomentSystem, whole: dict, chunks: list, table) -> int:
    """Steps whose run-time coefficients the straight-line propagate computes ahead (0: it computes them in
    each step): as many as keep the block's coefficients within COEFFICIENT_BLOCK_DOUBLES (in L1 cache)."""
    if (table or chunks or system.exponential is not None or system.integrator is not None
            or not whole.get("coefficients") or not system.inputs):   # RK4's substeps read the step's coefficients
        return 0
    return max(1, min(COEFFICIENT_BLOCK_MAX, COEFFICIENT_BLOCK_DOUBLES // len(whole["atoms"])))


def _closure_data(system: MomentSystem) -> Optional[dict]:
    """An approximate closure's label (the header comment, NAME_CLOSURE) and what check_closure checks."""
    if not system.approximate:
        return None
    closure = system.closure
    paragraph, rows = closure_label(closure, "  ", "check a trajectory with the check_closure function")
    return {"method": closure.method, "order": closure.order, "paragraph": paragraph, "rows": rows,
            "variances": list(closure.variances), "count": system.n_moments}


def _exponential_part(layout: StepLayout, printer: TermPrinter, function_name) -> dict:
    """A(u) m or b(u) of the run-time exponential: computed atoms loaded from `coef` (the step computes them
    once), so the inputs they read are not loaded."""
    system = layout.system
    part = layout.part(range(system.n_moments))
    data = part_data(layout, part, printer, function_name)
    data["coefficients"] = c_coefficients.loaded(system, part.atoms, printer)
    phase_inputs = {i for j in part.atoms for i, _ in system.input_atoms[j].phase}
    data["loaded_inputs"] = sorted(set(part.direct_inputs) | phase_inputs)
    return data


def _straight_line(system: MomentSystem, printer: TermPrinter, function_name, program_printer):
    """(whole step, chunks, operations, whether the step calls cos/sin) of the straight-line step."""
    layout = StepLayout(system, printer)
    whole = part_data(layout, layout.part(range(system.n_moments)), printer, function_name, program_printer)
    chunks = []
    if system.n_moments > SPLIT_ABOVE and not system.closure_program:
        for number, first in enumerate(range(0, system.n_moments, CHUNK_SIZE)):
            indices = range(first, min(first + CHUNK_SIZE, system.n_moments))
            chunks.append(dict(part_data(layout, layout.part(indices), printer, function_name, program_printer),
                               number=number))
    return whole, chunks, layout.operations(), bool(layout.atoms)
