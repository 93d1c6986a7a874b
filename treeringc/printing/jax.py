"""The JAX backend: one standalone module of pure functions (no in-place writes), so that `jax.jit`,
`jax.vmap`, `jax.grad` and `jax.jacfwd` trace through every step.

The update expressions are the Python backend's (`sum_lines` with Python literals and `**` powers, the same
context); only the array library changes, and the template assembles each step with `jnp.stack` and
`propagate` with `jax.lax.scan`. treeringc never imports jax: the generated module does.
"""
from __future__ import annotations

from ..errors import Location, SpecError
from ..ir import MomentSystem
from ..options import STAMP_TAGS, TARGETS, Options
from . import python, stamp

TEMPLATE_DIR = "jax"
TEMPLATES = TARGETS["jax"]


class JaxPrinter(python.PythonPrinter):
    """The Python spelling with `jnp.cos` / `jnp.sin` for the run-time atoms."""

    array_module = "jnp"


def context(system: MomentSystem, options: Options = Options()) -> dict:
    # the dtype follows the arrays passed in and jax_enable_x64, not the generated text (no --precision)
    if system.parameters:
        raise SpecError(Location(system.source_name), "the jax target does not support run-time parameters yet",
                        "compile to python, c or cpp, or give the parameters as constants")
    if system.exponential is not None:
        raise SpecError(Location(system.source_name), "the jax target does not support run-time exponentials "
                        "(discretise: exact with inputs inside A) yet", "compile to python, c or cpp")
    if system.central and system.constraints:
        raise SpecError(Location(system.source_name),
                        "the jax target does not support chance constraints in central coordinates yet",
                        "compile to python, c or cpp, or compile for jax with --raw (or central: false)")
    data = python.context(system, options, printer=JaxPrinter())
    data["stamp"] = stamp(system, options, tag=STAMP_TAGS["jax"])
    return data
