"""The JAX backend: one standalone module of pure functions (no in-place writes), so that `jax.jit`,
`jax.vmap`, `jax.grad` and `jax.jacfwd` trace through every step.

Takes a MomentSystem and the Options; gives the dict jax/module.py.jinja renders: the Python family's context
(shared/python_family.py: the same update expressions, Python literals and `**` powers) with `jnp` as the
array library, and the generator of a run-time exponential. The template assembles each step with
`jnp.stack` and `propagate` with `jax.lax.scan`. treeringc never imports jax: the generated module does.
"""
from __future__ import annotations

import textwrap

from ...ir.types import MomentSystem, Term
from ...options import STAMP_TAGS, TARGETS, Options
from ..shared.python_family import ArrayLibrary, ProgramPrinter, PythonPrinter
from ..shared.python_family import context as family_context
from ..shared.python_program import PROGRAM_ABOVE
from ..shared.terms import sum_lines

TEMPLATE_DIR = "jax"
TEMPLATES = TARGETS["jax"]
# Above this many terms a function is printed as data (shared/python_table.py), which XLA compiles in a time
# that does not grow with the terms: bench/bench_jax.py measured the crossing (README, "JAX speed").
TABLE_ABOVE = 200


class JaxPrinter(PythonPrinter):
    """The Python spelling with `jnp.cos` / `jnp.sin` for the run-time atoms."""

    array_module = "jnp"


class JaxProgramPrinter(ProgramPrinter):
    """Run-time programs (parameters, normal starts) with jax.numpy's functions as `jnp.exp`."""

    array_module = "jnp"


def library() -> ArrayLibrary:
    """JAX: no fast path on Python floats (everything traces), and parameters are checked before a trace,
    so `_law_tables` takes checked values."""
    return ArrayLibrary(printer=JaxPrinter(), program_printer=JaxProgramPrinter(), stamp_tag=STAMP_TAGS["jax"],
                        scalar_fast_path=False, tables_check_params=False, array_type="jax.Array",
                        file_name=TEMPLATES[0][1], cancellation_warning=False, propagate_checks_closure=False,
                        table_above=TABLE_ABOVE, program_above=PROGRAM_ABOVE,
                        rate_takes_prepared=True)


def generator_entries(system: MomentSystem, printer) -> list:
    """The non-zero entries (row, column, lines) of the augmented generator [[A(u), b(u)], [0, 0]] of a run-time
    exponential (column n_moments is b(u)), spelled by `printer`: the step is expm(DT * G) applied to [m; 1]."""
    entries = []
    n = system.n_moments
    for k, (linear, forcing) in enumerate(zip(system.exponential.linear, system.exponential.forcing)):
        columns: dict = {}
        for term in linear:
            (j,) = term.factors   # A(u) m is linear in m
            columns.setdefault(j, []).append(Term(term.coefficient, term.input_powers, ()))
        if forcing:
            columns[n] = list(forcing)
        entries += [(k, j, sum_lines(columns[j], printer)) for j in sorted(columns)]
    return entries


def generator_cell_lines(entries: list, n_moments: int, width: int = 100) -> list:
    """Each cell of the augmented generator, (n + 1) x (n + 1) row by row, as 1 + the index of its entry in
    `entries` (generator_entries) or 0 for a zero cell, in lines of at most `width` characters."""
    cells = [0] * (n_moments + 1) ** 2
    for index, (row, column, _) in enumerate(entries):
        cells[row * (n_moments + 1) + column] = index + 1
    return textwrap.wrap(" ".join(f"{cell}," for cell in cells), width)


def context(system: MomentSystem, options: Options = Options()) -> dict:
    # the dtype follows the arrays passed in and jax_enable_x64, not the generated text (no --precision)
    jax = library()
    data = family_context(system, options, jax)
    tabled = data["tables"]["step"] is not None   # the generator is then built from its table
    data["generator"] = generator_entries(system, jax.printer) if system.exponential is not None and not tabled else []
    data["generator_cells"] = generator_cell_lines(data["generator"], system.n_moments) if data["generator"] else []
    # a step that gathers (a table, a program as data) takes vmap's axis as a batch axis of its own
    # (jax/table_evaluation.jinja: _batched_natively); the run-time exponential batches as vmap does
    data["native_batch"] = system.exponential is None and (tabled or data["program_table"] is not None)
    data["step_function"] = "_advance_batched" if data["native_batch"] else "_advance"
    # inside propagate's scan: rematerialised in reverse mode where the step keeps large residuals
    data["scan_step"] = "_advance_in_scan" if system.exponential is not None or tabled else data["step_function"]
    return data
