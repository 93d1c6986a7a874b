"""The JAX backend: one standalone module of pure functions (no in-place writes), so that `jax.jit`,
`jax.vmap`, `jax.grad` and `jax.jacfwd` trace through every step.

The update expressions are the Python backend's (`sum_lines` with Python literals and `**` powers, the same
context); only the array library changes, and the template assembles each step with `jnp.stack` and
`propagate` with `jax.lax.scan`. treeringc never imports jax: the generated module does.
"""
from __future__ import annotations

from ...errors import Location, SpecError
from ...ir.types import MomentSystem, Term
from ...options import STAMP_TAGS, TARGETS, Options
from ..python import printer as python
from ..shared.terms import stamp, sum_lines

TEMPLATE_DIR = "jax"
TEMPLATES = TARGETS["jax"]


class JaxPrinter(python.PythonPrinter):
    """The Python spelling with `jnp.cos` / `jnp.sin` for the run-time atoms."""

    array_module = "jnp"


class JaxProgramPrinter(python.NumPyProgramPrinter):
    """Run-time programs (parameters, normal starts) with jax.numpy's functions as `jnp.exp`."""

    def _module_format(self, fqn, register=True):
        if fqn.startswith("numpy."):
            fqn = "jnp." + fqn[len("numpy."):]
        return super()._module_format(fqn, register)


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


def context(system: MomentSystem, options: Options = Options()) -> dict:
    # the dtype follows the arrays passed in and jax_enable_x64, not the generated text (no --precision)
    printer = JaxPrinter()
    data = python.context(system, options, printer=printer, program_printer=JaxProgramPrinter())
    data["stamp"] = stamp(system, options, tag=STAMP_TAGS["jax"])
    data["generator"] = generator_entries(system, printer) if system.exponential is not None else []
    return data
