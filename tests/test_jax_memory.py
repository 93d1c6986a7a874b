"""Reverse mode's memory in the JAX module (issue 28): XLA's own analysis of the compiled jit(grad)
(`memory_analysis().temp_size_in_bytes`) stays under bounds derived from the structure, so that a return to
differentiating the loops themselves (a register file per pass of the run-time program, the gathered terms
per pass of the row sums, the moments of every step) fails here. bench/bench_jax_memory.py measures the
shipped cases; docs/jax.md has the figures."""
from __future__ import annotations

import re

import numpy as np
import pytest
import sympy

from conftest import system_of
from test_step_data import SPECS, _program_module, generated, problem
from treeringc.ir.runtime import runtime_program
from treeringc.options import Options

B = 256          # trajectories: XLA's temporaries grow with them, its fixed allocations do not
DOUBLE = 8


def temporaries(jax, function, *args) -> int:
    return jax.jit(function).lower(*args).compile().memory_analysis().temp_size_in_bytes


def test_the_run_time_programs_gradient_keeps_a_few_register_files(tmp_path):
    """A program of many passes (a chain of functions, each reading the one before): jit(grad) keeps the
    filled register file and its tangent's, some 6 files per trajectory, where differentiating the scan over
    the levels kept one per pass."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    u, v, p = sympy.symbols("u v p", real=True)
    chain, outputs = u, []
    for k in range(24):
        chain = sympy.sin(chain * v + p) + k * u
        outputs.append((f"b{k}", chain * p + v))
    module, table = _program_module(runtime_program([("u0", u), ("u1", v), ("a3", p)], outputs), tmp_path)
    passes, registers = table.n_levels, table.n_registers
    module._REGISTER_RULE_ABOVE = 0   # a small program: its own rule forced (the scan's form below)
    register_file = registers * B * DOUBLE
    points = np.stack([np.linspace(-1, 1, B), np.linspace(1, -0.5, B), np.linspace(0.5, 2, B)])

    def total(x):
        return module._program_values(module._COEFFICIENTS, (x[0], x[1], x[2]), (B,), jax.numpy.float64).sum()

    used = temporaries(jax, jax.grad(total), points)
    assert passes >= 24, passes
    assert used <= 6 * register_file, (used / register_file, passes)
    gradient = jax.jit(jax.grad(total))(points)
    # below _REGISTER_RULE_ABOVE the scan itself is differentiated: a register file per pass, the same gradient
    module._REGISTER_RULE_ABOVE = passes * registers
    assert temporaries(jax, jax.grad(total), points) >= passes / 2 * register_file
    assert np.allclose(jax.jit(jax.grad(total))(points), gradient, rtol=1e-14, atol=0)


@pytest.mark.parametrize("name, central", [("unicycle_inputs", False), ("dubins", True)])
def test_the_row_sums_gradient_keeps_no_gathered_terms(name, central, tmp_path):
    """The table step's gathering form (forced by _DENSE_ENTRIES = 0), to order 4: a table with weights
    (monomials of the inputs; the raw unicycle, 186 values) and one without (the central car, 1095 values):
    jit(grad) of one step over B trajectories transposes the row sums by row sums of the transposed table,
    within 1.75x the forward's temporaries (0.25x and 1.36x measured), where differentiating the loop kept
    the terms each pass gathered (4.0x before the rules), and JAX's transpose of the row sums' loop (the
    rule before this one) scattered each group of rows into a cotangent of all the values (2.0x, 4.0x)."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    order4 = re.sub(r"^moments: .*$", "moments: [{order: 4, of: [x, y]}]", SPECS[name], flags=re.M)
    table, _ = generated(system_of(order4, Options(central=central)), tmp_path, "jax", "table")
    table._DENSE_ENTRIES = 0
    assert (table._STEP.groups is not None) == (name == "unicycle_inputs")
    assert len(table._row_groups(table._STEP)) == table._ROW_GROUPS   # the groups a scatter each would cost
    m0, inputs, _ = problem(table, np.random.default_rng(3), B)
    u = inputs["inputs"][0] if "inputs" in inputs else None
    forward = temporaries(jax, lambda m: table.step(m, u).sum(), m0)
    used = temporaries(jax, jax.grad(lambda m: table.step(m, u).sum()), m0)
    assert used <= 1.75 * forward, used / forward


def test_a_long_propagate_keeps_about_two_sqrt_steps_of_moments(tmp_path):
    """Past _NESTED_STEPS_ABOVE bytes of moments (forced to 0 here), propagate's scan runs in checkpointed
    chunks of sqrt(steps) steps: jit(grad) keeps the cotangent of the trajectory (steps moment vectors, the
    output's own size) and about 2 sqrt(steps) more, where the flat scan keeps every step's moments besides;
    the gradient and the moments are the flat scan's to the last bit."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    steps = 100
    system = system_of(SPECS["unicycle_inputs"], Options())
    modules = [generated(system, tmp_path, "jax", "table")[0] for _ in range(2)]
    modules[1]._NESTED_STEPS_ABOVE = 0
    m0, _, _ = problem(modules[0], np.random.default_rng(5), B)
    u = np.random.default_rng(6).uniform(-0.5, 0.5, (steps, B, 2))
    trajectory = steps * system.n_moments * B * DOUBLE
    used, results = [], []
    for module in modules:
        def loss(v, module=module):
            return module.propagate(m0, steps, v)[-1].sum()
        used.append(temporaries(jax, jax.grad(loss), u))
        results.append((np.asarray(jax.jit(jax.grad(loss))(u)), np.asarray(module.propagate(m0, steps, u))))
    assert used[0] >= 2 * trajectory, used[0] / trajectory          # flat: the check below can fail
    # the cotangent (1.0), 2 sqrt(steps) moment vectors (0.2), the inputs' cotangent and a step's temporaries
    assert used[1] <= 1.75 * trajectory, used[1] / trajectory
    assert all(np.array_equal(a, b) for a, b in zip(*results))


def test_propagate_final_and_observe_keep_no_trajectory(tmp_path):
    """`propagate(..., final=True)` and `observe=` over a long horizon with the chunks forced: jit(grad) of a
    loss of the last step (or of one number per step) keeps about 2 sqrt(steps) moment vectors, the inputs'
    cotangent and a step's temporaries, within half the trajectory's size, where reading the loss from the
    returned trajectory keeps the trajectory's cotangent besides (at least its size)."""
    jax = pytest.importorskip("jax")
    jnp = jax.numpy
    jax.config.update("jax_enable_x64", True)
    steps = 400
    system = system_of(SPECS["unicycle_inputs"], Options())
    module = generated(system, tmp_path, "jax", "table")[0]
    module._NESTED_STEPS_ABOVE = 0
    m0, _, _ = problem(module, np.random.default_rng(5), B)
    u = np.random.default_rng(6).uniform(-0.5, 0.5, (steps, B, 2))
    trajectory = steps * system.n_moments * B * DOUBLE

    def spread(m):
        return jnp.trace(module.covariance(m), axis1=-2, axis2=-1)

    losses = {"trajectory": lambda v: spread(module.propagate(m0, steps, v)[-1]).sum(),
              "final": lambda v: spread(module.propagate(m0, steps, v, final=True)).sum(),
              "observe": lambda v: module.propagate(m0, steps, v, observe=spread)[-1].sum()}
    used = {name: temporaries(jax, jax.grad(loss), u) for name, loss in losses.items()}
    assert used["trajectory"] >= trajectory, used["trajectory"] / trajectory
    assert used["final"] <= 0.5 * trajectory, used["final"] / trajectory
    assert used["observe"] <= 0.5 * trajectory, used["observe"] / trajectory


def test_the_product_levels_gradient_keeps_about_two_values_arrays(tmp_path):
    """The central car to order 4 (1095 values, 181 moments, no weights) in the gathering form: the step
    builds its values in one array (product levels written in place) and its jit(grad) transposes the levels
    by their own rule (one scatter-add per level into one cotangent, the values rebuilt after the row sums'
    transpose): forward and gradient within 3.25 values-sized arrays per trajectory (2.77 and 2.75
    measured), where a concatenation per level and JAX's transpose of its gathers took 3.81 and 5.16."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    order4 = re.sub(r"^moments: .*$", "moments: [{order: 4, of: [x, y]}]", SPECS["dubins"], flags=re.M)
    table, _ = generated(system_of(order4, Options(central=True)), tmp_path, "jax", "table")
    table._DENSE_ENTRIES = 0
    assert table._STEP.groups is None and len(table._STEP.product_levels) >= 3
    m0, _, _ = problem(table, np.random.default_rng(3), B)
    values_array = table._STEP.values * B * DOUBLE
    forward = temporaries(jax, lambda m: table.step(m).sum(), m0)
    used = temporaries(jax, jax.grad(lambda m: table.step(m).sum()), m0)
    assert forward <= 3.25 * values_array, forward / values_array
    assert used <= 3.25 * values_array, used / values_array
