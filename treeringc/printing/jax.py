"""The JAX backend: one standalone module of pure functions (no in-place writes), so that `jax.jit`,
`jax.vmap`, `jax.grad` and `jax.jacfwd` trace through every step.

The update expressions are the Python backend's (`sum_lines` with Python literals and `**` powers); only the
array library changes, and the template assembles each step with `jnp.stack` and `propagate` with
`jax.lax.scan`. treeringc never imports jax: the generated module does.
"""
from __future__ import annotations

from ..ir import MomentSystem
from . import python

TEMPLATE_DIR = "jax"
TEMPLATES = (("module.py.jinja", "{name}.py"),)


class JaxPrinter(python.PythonPrinter):
    """The Python spelling with `jnp.cos` / `jnp.sin` for the run-time atoms."""

    array_module = "jnp"


def context(system: MomentSystem, precision: str = "double") -> dict:
    del precision  # the dtype follows the arrays passed in and jax_enable_x64, not the generated text
    return python.context(system, printer=JaxPrinter())
