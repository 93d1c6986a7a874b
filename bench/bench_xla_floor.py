"""How low can jit(grad) of a 100-step propagate compile? XLA's floor against treeringc's own compile (issue 28's
goal "for bases up to 150 moments no more CPU than treeringc's own compile of the same spec"), in one run.

    PYTHONPATH=$PWD python bench/bench_xla_floor.py [--cases car2 bicycle car4] [--forms raw central]
        [--steps 100] [--rounds 3] [--smoke]

For each case (bench_jax.py's: the paper's car, the bicycle, the car with every moment of x, y up to order 4)
and form, in CPU seconds of this process, medians of ROUNDS rounds (the three measured one after the other
within a round, each traced afresh):
- treeringc: build_system and rendering the JAX module (bench_jax.py's "treeringc s"), in a fresh interpreter
  each round after `import treeringc` (so that no cache of an earlier round's compile is read);
- module: trace + XLA compile of jit(grad(loss)) of the generated module's `propagate` over STEPS steps, loss
  the final covariance trace, as bench_jax.py measures it (by the inputs when the system has inputs, else by
  the start);
- floor: the same for the least step a propagate of that many moments can have: m -> A m + b with a dense
  A (n x n), a lax.scan over STEPS steps whose outputs are stacked as the module's are, and the loss the sum of
  the last row. Any step that reads every moment does at least this; what XLA spends on it is the floor under
  every representation of the step.
The ratio columns say how far the goal's reference (treeringc's compile) sits from that floor: where
floor / treeringc is near or above 1, no representation of the step meets the goal.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_jax import case_system, cpu, load, problem  # noqa: E402


COMPILE = """import json, sys, time
sys.path.insert(0, {root!r})
from treeringc import Options, build_system, load_spec, render
from treeringc.options import Budget
options = Options(central={central!r}, budget=Budget(max_seconds=1200.0))
started = time.process_time()
render(build_system(load_spec({path!r}), options), "jax", options=options)
print(json.dumps(time.process_time() - started))
"""


def treeringc_cpu(path: Path, central: bool) -> float:
    """CPU seconds of build_system + render of the JAX module in a fresh interpreter (its imports excluded)."""
    code = COMPILE.format(root=str(ROOT), central=central, path=str(path))
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def module_gradient_cpu(jax, module, m0, u, steps: int) -> float:
    """Trace + compile CPU of jit(grad) of the module's propagate, bench_jax.jax_figures' loss and argument."""
    jnp = jax.numpy
    single, inputs = jnp.asarray(m0[0]), None if u is None else jnp.asarray(u[:, 0])

    def loss(m, v):
        final = module.propagate(m, steps, v)[-1]
        return jnp.trace(module.covariance(final)) if hasattr(module, "covariance") else jnp.sum(final)

    gradient = jax.jit(jax.grad(loss, argnums=1 if u is not None else 0))
    return cpu(lambda: gradient.lower(single, inputs).compile())[1]


def floor_gradient_cpu(jax, n: int, steps: int, seed: int) -> float:
    """Trace + compile CPU of jit(grad) of a STEPS-step scan of m -> A m + b over n moments (a fresh A each
    call, so nothing is reused from an earlier compile)."""
    jnp = jax.numpy
    rng = np.random.default_rng(seed)
    a = jnp.asarray(rng.uniform(-1.0, 1.0, (n, n)) / n)
    b = jnp.asarray(rng.uniform(-1.0, 1.0, n))

    def loss(m):
        def advance(x, _):
            x = a @ x + b
            return x, x

        return jnp.sum(jax.lax.scan(advance, m, None, length=steps)[1][-1])

    return cpu(lambda: jax.jit(jax.grad(loss)).lower(jnp.ones(n)).compile())[1]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["car2", "bicycle", "car4"])
    parser.add_argument("--forms", nargs="+", choices=("raw", "central"), default=["raw", "central"])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="car2 raw, 5 steps, one round: only checks it runs")
    args = parser.parse_args(argv)
    if args.smoke:
        args.cases, args.forms, args.steps, args.rounds = ["car2"], ["raw"], 5, 1
    import jax

    jax.config.update("jax_enable_x64", True)
    jax.jit(lambda x: x * 2.0).lower(jax.numpy.ones(3)).compile()   # XLA's one-time start, paid before any row
    print(f"jit(grad) of a {args.steps}-step propagate, CPU seconds (trace + XLA compile), medians of {args.rounds} "
          f"rounds; jax {jax.__version__}; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| case | form | moments | treeringc s | module s | floor s | module / treeringc | floor / treeringc |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for case, form in itertools.product(args.cases, args.forms):
            path, options, system = case_system(case, form, directory)
            figures = {"treeringc": [], "module": [], "floor": []}
            for round_number in range(args.rounds):
                figures["treeringc"].append(treeringc_cpu(path, options.central))
                numpy_module = load(system, "python", "auto", directory)
                m0, u = problem(numpy_module, system, 1, args.steps, rng)
                module = load(system, "jax", "auto", directory)
                figures["module"].append(module_gradient_cpu(jax, module, m0, u, args.steps))
                figures["floor"].append(floor_gradient_cpu(jax, system.n_moments, args.steps, round_number))
            median = {key: statistics.median(values) for key, values in figures.items()}
            print(f"| {case} | {form} | {system.n_moments} | {median['treeringc']:.2f} | {median['module']:.2f} | "
                  f"{median['floor']:.2f} | {median['module'] / median['treeringc']:.1f}x | "
                  f"{median['floor'] / median['treeringc']:.2f}x |", flush=True)


if __name__ == "__main__":
    main()
