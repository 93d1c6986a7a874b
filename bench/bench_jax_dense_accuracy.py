"""How far the numpy module and the JAX table step's dense form are from an exact trajectory (issue 28's 1e-14
between them), and what a compensated sum of the rows would give and cost, on the order-4 car.

    PYTHONPATH=$PWD python bench/bench_jax_dense_accuracy.py [--forms raw central] [--steps 100] [--smoke]

The exact trajectory: the step's table (the same double coefficients) evaluated in mpmath at 240 bits from
the same double start, its values' products and each row's sum exact. Beside it, in double: the numpy module
(`--step-style table`), the JAX module's one product (one trajectory) and its blocks (`jax.vmap` over 32
copies of the start), each row's sum correctly rounded from the products rounded as the dot rounds them
(`math.fsum`: what an error-free dot would give), and a compensated JAX sum (each row's products added by
TwoSum, the errors added apart: Ogita-Rump-Oishi Sum2, over the row groups of `_row_groups`), with its CPU
time per step (one trajectory in a scan, and `vmap` over 1000) and its trace + compile of `jit(grad)` against
the dot's in this process. Differences: the max over the trajectory relative to each moment's scale (its
largest exact value), as bench/bench_jax.py measures; eps = 2^-52.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from bench_jax import case_system, cpu, load  # noqa: E402

EPS = 2.0 ** -52


def exact_trajectory(table, m0, steps):
    """The table's step iterated in mpmath (240 bits) from m0, rounded to double at the end only."""
    import mpmath
    mpmath.mp.prec = 240
    coefficients = [mpmath.mpf(float(c)) for c in table.coefficients]
    order = np.argsort(table.term_rows, kind="stable")
    m, out = [mpmath.mpf(float(x)) for x in m0], [np.asarray(m0, float)]
    for _ in range(steps):
        values = m + [mpmath.mpf(1)]
        for _, _, parents, factors in table.product_levels:
            values += [values[p] * values[f] for p, f in zip(parents, factors)]
        rows = [mpmath.mpf(0)] * table.rows
        for t in order:
            rows[table.term_rows[t]] += coefficients[t] * values[table.columns[t]]
        m = rows
        out.append(np.array([float(x) for x in m]))
    return np.array(out)


def correctly_rounded_rows(table, m0, steps):
    """Each row's sum correctly rounded (math.fsum) of the products rounded in double, values as in double."""
    order = np.argsort(table.term_rows, kind="stable")
    m, out = list(map(float, m0)), [np.asarray(m0, float)]
    for _ in range(steps):
        values = m + [1.0]
        for _, _, parents, factors in table.product_levels:
            values += [values[p] * values[f] for p, f in zip(parents, factors)]
        rows = [[] for _ in range(table.rows)]
        for t in order:
            rows[table.term_rows[t]].append(float(table.coefficients[t]) * values[table.columns[t]])
        m = [math.fsum(r) for r in rows]
        out.append(np.array(m))
    return np.array(out)


def compensated_step(jax, module, table):
    """One step whose rows add their products by TwoSum over the row groups (the JAX prototype measured)."""
    jnp = jax.numpy

    def two_sum(a, b):
        s = a + b
        bb = s - a
        return s, (a - (s - bb)) + (b - bb)

    def advance(m):
        batch, dtype = m.shape[:-1], m.dtype
        values = jnp.concatenate([jnp.moveaxis(m, -1, 0), jnp.ones((2,) + batch, dtype)])
        values = module._chain_product(values[module._chains(table, 0)[0]])
        sums = []
        for columns, _, coefficients in module._row_groups(table):
            columns = np.asarray(columns).reshape(-1, columns.shape[2])
            coefficients = np.asarray(coefficients).reshape(columns.shape)
            used = max(1, int(np.flatnonzero(coefficients.any(axis=1))[-1]) + 1 if coefficients.any() else 1)
            terms = values[columns[:used]] * jnp.asarray(coefficients[:used], dtype).reshape(
                (used, columns.shape[1]) + (1,) * len(batch))
            total, error = terms[0], jnp.zeros_like(terms[0])
            for j in range(1, used):
                total, e = two_sum(total, terms[j])
                error = error + e
            sums.append(total + error)
        return jnp.moveaxis(jnp.concatenate(sums)[table.stored_row], 0, -1)

    return advance


def timings(jax, propagate, m0, steps, trials=10):
    """CPU us per step of one trajectory, per trajectory-step of vmap over 1000 (5 steps), jit(grad) CPU s."""
    jnp = jax.numpy
    single = jax.jit(lambda m: propagate(m, steps)).lower(jnp.asarray(m0)).compile()
    started = time.process_time()
    for _ in range(trials):
        jax.block_until_ready(single(jnp.asarray(m0)))
    step_us = (time.process_time() - started) / trials / steps * 1e6
    starts = jnp.asarray(m0 * np.random.default_rng(0).uniform(0.9, 1.1, (1000, 1)))
    mapped = jax.jit(jax.vmap(lambda m: propagate(m, 5)[-1])).lower(starts).compile()
    started = time.process_time()
    for _ in range(3):
        jax.block_until_ready(mapped(starts))
    vmap_us = (time.process_time() - started) / 3 / 5 / 1000 * 1e6
    _, grad_s = cpu(lambda: jax.jit(jax.grad(lambda m: jax.numpy.sum(propagate(m, steps)[-1])))
                    .lower(jnp.asarray(m0)).compile())
    return step_us, vmap_us, grad_s


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--forms", nargs="+", choices=("raw", "central"), default=["raw", "central"])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--smoke", action="store_true", help="raw, 3 steps: only checks that the script runs")
    args = parser.parse_args(argv)
    if args.smoke:
        args.forms, args.steps = ["raw"], 3
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    print(f"# JAX {jax.__version__}, the order-4 car, {args.steps} steps from its initial laws; load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| form | trajectory | from exact | eps | from numpy | step us (CPU) | vmap us (CPU) | grad jit s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for form in args.forms:
            folder = Path(tmp) / form
            folder.mkdir()
            _, _, system = case_system("car4", form, folder)
            numpy_module = load(system, "python", "table", folder)
            jax_module = load(system, "jax", "table", folder)
            table = jax_module._STEP
            m0 = np.asarray(numpy_module.initial_moments(), float)
            exact = exact_trajectory(table, m0, args.steps)
            scale = np.max(np.abs(exact), axis=0)
            scale[scale == 0] = 1.0
            numpy_result = np.asarray(numpy_module.propagate(m0, args.steps))
            advance = compensated_step(jax, jax_module, table)

            def compensated(m, steps):
                return jnp.concatenate([m[None], jax.lax.scan(lambda x, _: (advance(x), advance(x)), m, None,
                                                              length=steps)[1]])

            def dot(m, steps):
                return jax_module.propagate(m, steps)

            rows = {"numpy module": (numpy_result, None),
                    "JAX one product (B = 1)": (np.asarray(dot(jnp.asarray(m0), args.steps)), dot),
                    "JAX blocks (vmap of 32)": (np.asarray(jax.vmap(lambda m: dot(m, args.steps))(
                        jnp.asarray(np.tile(m0, (32, 1)))))[0], None),
                    "rows correctly rounded (fsum)": (correctly_rounded_rows(table, m0, args.steps), None),
                    "JAX compensated (Sum2)": (np.asarray(compensated(jnp.asarray(m0), args.steps)), compensated)}
            for label, (result, propagate) in rows.items():
                error = float(np.max(np.abs(result - exact) / scale))
                apart = float(np.max(np.abs(result - numpy_result) / scale))
                times = " | | | |" if propagate is None else " | {:.2f} | {:.2f} | {:.2f} |".format(
                    *timings(jax, propagate, m0, args.steps))
                print(f"| {form} | {label} | {error:.2e} | {error / EPS:.0f} | {apart:.2e}{times}")
                sys.stdout.flush()
    print(f"\n# load average at the end {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
