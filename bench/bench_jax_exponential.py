"""The JAX module's run-time exponential (`discretise: exact` with A reading inputs or parameters, issue 28):
trace + compile and run times of this tree's module against a baseline tree's, in one run, on the CPU.

    PYTHONPATH=$PWD python bench/bench_jax_exponential.py [--baseline TREE] [--rounds 3] [--steps 100]
        [--batch 1000] [--trials 3] [--spec PATH ...] [--smoke]

Cases (raw coordinates: central ones refuse a run-time exponential): bench/specs/unicycle_sde.yaml (A(u)
reads both inputs) and bench/specs/ou_params_sde.yaml (A reads the parameters alone: the flow once per call);
`--spec PATH` replaces them (tests/data/runtime_coefficients/sde_rtc.yaml, run-time coefficients of u in
b(u), is not among them: its numpy module's propagate names an undefined `u0` in `_atoms`). Each in two regimes: `slow` inputs/parameters, whose steps need at most 8 Taylor substeps,
and `fast` ones (the inputs x 250, the parameters x 100) that need more. Per tree and regime:
- jit s, grad jit s: trace + XLA compile (CPU seconds of this process, all threads) of jit(propagate) over
  STEPS steps and of jit(grad(loss)), loss the sum of the final moments as a function of every input (or of
  the parameters without inputs);
- step us: the compiled propagate per step on one trajectory; batch us and vmap us: per trajectory-step over
  BATCH trajectories (each its own start and inputs), propagate on the batch (its own batch axes) and
  jit(vmap(propagate)), over STEPS steps;
- max rel diff: propagate's moments against the numpy module's (relative to each moment's scale).
With `--baseline TREE` the same module as TREE's treeringc renders it (its CLI in a child interpreter) is
measured too, in `--rounds` rounds (default 3) alternating the order, each module imported afresh every round
(so every round traces and compiles anew); the rows give medians over rounds and a ratio row this / baseline.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_jax import best, cpu, import_file, load, render_baseline  # noqa: E402
from treeringc import Options, build_system, load_spec  # noqa: E402

SPECS = (ROOT / "bench" / "specs" / "unicycle_sde.yaml", ROOT / "bench" / "specs" / "ou_params_sde.yaml")
FAST_INPUTS, FAST_PARAMETERS = 250.0, 100.0
COLUMNS = ("compile", "grad_compile", "step_us", "batch_us", "vmap_us", "difference")


def problem(numpy_module, system, regime: str, batch: int, steps: int, rng):
    """Starts (batch, n), inputs (steps, batch, inputs) or None, and parameters (a dict of floats) or None."""
    m0 = np.asarray(numpy_module.initial_moments())
    m0 = m0 * rng.uniform(0.9, 1.1, (batch, 1))
    u = rng.uniform(0.1, 0.5, (steps, batch, len(system.inputs))) if system.inputs else None
    params = {p.name: float(p.default) for p in system.parameters} or None
    if regime == "fast" and u is not None:
        u = u * FAST_INPUTS
    elif regime == "fast" and params:
        params = {name: value * FAST_PARAMETERS for name, value in params.items()}
    return m0, u, params


def figures(jax, module, m0, u, params, steps: int, trials: int):
    jnp = jax.numpy
    single, inputs = jnp.asarray(m0[0]), None if u is None else jnp.asarray(u[:, 0])
    keyword = {} if params is None else {"params": params}
    propagate = jax.jit(lambda m, v: module.propagate(m, steps, v, **keyword))
    compiled, compile_cpu = cpu(lambda: propagate.lower(single, inputs).compile())
    result = np.asarray(compiled(single, inputs))
    step_us = best(lambda: jax.block_until_ready(compiled(single, inputs)), trials) / steps * 1e6
    if u is not None:
        def loss(v):
            return jnp.sum(module.propagate(single, steps, v, **keyword)[-1])
        argument = inputs
    else:
        names = sorted(params)

        def loss(values):
            return jnp.sum(module.propagate(single, steps, None, params=dict(zip(names, values)))[-1])
        argument = jnp.asarray([params[name] for name in names])
    _, grad_cpu = cpu(lambda: jax.jit(jax.grad(loss)).lower(argument).compile())
    starts, batch_inputs = jnp.asarray(m0), None if u is None else jnp.asarray(u)
    batched = jax.jit(lambda m, v: module.propagate(m, steps, v, **keyword))
    batched_compiled = batched.lower(starts, batch_inputs).compile()
    batch_us = best(lambda: jax.block_until_ready(batched_compiled(starts, batch_inputs)), trials)
    mapped = jax.jit(jax.vmap(lambda m, v: module.propagate(m, steps, v, **keyword),
                              in_axes=(0, None if u is None else 1)))
    mapped_compiled = mapped.lower(starts, batch_inputs).compile()
    vmap_us = best(lambda: jax.block_until_ready(mapped_compiled(starts, batch_inputs)), trials)
    per = 1e6 / (len(m0) * steps)
    return {"compile": compile_cpu, "grad_compile": grad_cpu, "step_us": step_us, "batch_us": batch_us * per,
            "vmap_us": vmap_us * per, "result": result}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", action="append", type=Path, default=[], help="a spec to measure (repeatable)")
    parser.add_argument("--regimes", nargs="+", choices=("slow", "fast"), default=["slow", "fast"])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--baseline", type=Path, default=None, help="another checkout, measured alternately")
    parser.add_argument("--rounds", type=int, default=None, help="rounds with --baseline (default 3; else 1)")
    parser.add_argument("--smoke", action="store_true", help="the unicycle, tiny sizes: only checks that the script runs")
    args = parser.parse_args(argv)
    specs = [path.resolve() for path in args.spec] or list(SPECS)
    if args.smoke:
        specs, args.regimes, args.steps, args.batch, args.trials = specs[:1], ["slow"], 3, 4, 1
    rounds = args.rounds or (3 if args.baseline is not None else 1)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax

    jax.config.update("jax_enable_x64", True)
    print(f"# JAX {jax.__version__} on {jax.devices()[0].platform} ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores); propagate over {args.steps} steps, batches of {args.batch}; best of "
          f"{args.trials}; float64" + (f"; against {args.baseline.resolve()}, medians of {rounds} alternating rounds"
                                        if args.baseline else "")
          + f"; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| spec | regime | moments | tree | jit s | grad jit s | step us | batch us/traj-step | vmap us/traj-step "
          "| max rel diff |")
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---:|")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for spec in specs:
            system = build_system(load_spec(str(spec)), Options(central=False))
            numpy_module = load(system, "python", "auto", directory)
            trees = {"this": lambda: load(system, "jax", "auto", directory)}
            if args.baseline is not None:
                baseline_path = render_baseline(args.baseline, spec, False, "auto", directory)
                trees["baseline"] = lambda: import_file(baseline_path)
            for regime in args.regimes:
                m0, u, params = problem(numpy_module, system, regime, args.batch, args.steps, rng)
                keyword = {} if params is None else {"params": params}
                expected = numpy_module.propagate(m0[0], args.steps, None if u is None else u[:, 0], **keyword)
                scale = np.max(np.abs(expected), axis=0)
                scale[scale == 0] = 1.0
                runs = {label: [] for label in trees}
                for round_number in range(rounds):
                    for label in (list(trees) if round_number % 2 == 0 else list(trees)[::-1]):
                        started = time.perf_counter()
                        measured = figures(jax, trees[label](), m0, u, params, args.steps, args.trials)
                        measured["difference"] = float(np.max(np.abs(measured.pop("result") - expected) / scale))
                        measured["wall"] = time.perf_counter() - started
                        runs[label].append(measured)
                medians = {label: {key: float(np.median([run[key] for run in values])) for key in COLUMNS}
                           for label, values in runs.items()}
                for label, row in medians.items():
                    print(f"| {spec.stem} | {regime} | {system.n_moments} | {label} | {row['compile']:.2f} | "
                          f"{row['grad_compile']:.2f} | {row['step_us']:.1f} | {row['batch_us']:.3f} | "
                          f"{row['vmap_us']:.3f} | {row['difference']:.1e} |")
                if args.baseline is not None:
                    this, base = medians["this"], medians["baseline"]
                    print(f"| {spec.stem} | {regime} | | this / baseline | "
                          + " | ".join(f"{this[key] / base[key]:.2f}x" for key in COLUMNS[:-1]) + " | |")
                sys.stdout.flush()
    print(f"\n# load average at the end {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
