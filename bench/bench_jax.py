"""Jitted batched propagation in JAX (`--lang jax`) against the numpy module, in one run, on the CPU.

    PYTHONPATH=$PWD python bench/bench_jax.py [--batch 10000] [--steps 100] [--trials 5] [--spec PATH ...] [--smoke]

For each spec (default: the car without inputs, specs/dubins.yaml, the car with inputs,
specs/unicycle_inputs.yaml, and the car with run-time parameters, examples/noise_sweep/unicycle.yaml, with
its own parameter set per trajectory; `--spec bench/specs/dubins_order4.yaml` adds a 145-moment basis, whose
XLA compiles take minutes)
both modules are generated into a temporary directory and propagate BATCH trajectories (leading batch axis,
each from its own point start, each with its own inputs) over STEPS steps:
- numpy: the numpy module's `propagate` (one vectorised step per time step);
- jax: the JAX module's `propagate` (already `jax.jit`-ed, one `lax.scan`), in float64 (jax_enable_x64) and
  in float32. Tracing + lowering (`.lower`) and XLA compilation (`.compile`) are timed separately and once;
  the run time is that of the compiled executable (inputs already on the device, `block_until_ready`);
- grad: one jitted reverse-mode gradient of the summed final covariance traces with respect to every input
  (what a trajectory optimiser calls), or to every trajectory's parameters for a spec with parameters,
  compile and run time.
Run times are the minimum over TRIALS. The float64 result is checked against numpy (max relative
difference per moment scale). Output: a Markdown table on stdout.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec

from treeringc import render  # noqa: E402

DEFAULT_SPECS = (ROOT / "specs" / "dubins.yaml", ROOT / "specs" / "unicycle_inputs.yaml",
                 ROOT / "examples" / "noise_sweep" / "unicycle.yaml")


def _import(system, language: str, directory: Path):
    (generated,) = render(system, language)
    path = directory / f"{system.name}_{language}.py"
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _best(function, trials: int) -> float:
    best = float("inf")
    for _ in range(trials):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def _problem(numpy_module, system, batch: int, steps: int):
    rng = np.random.default_rng(0)
    point = {}
    for state in system.initial_states:
        point[state.name] = rng.uniform(-0.5, 0.5, batch) + (1.0 if state.name == "v" else 0.0)
    params = None
    if system.parameters:   # one parameter set per trajectory, the defaults scaled by 0.8..1.2
        params = {p.name: p.default * rng.uniform(0.8, 1.2, batch) for p in system.parameters}
    m0 = numpy_module.initial_moments(**point, **({"params": params} if params else {}))
    u = rng.uniform(-1.0, 1.0, (steps, batch, len(system.inputs))) if system.inputs else None
    return m0, u, params


def _jax_figures(jax, module, m0, u, params, steps: int, trials: int, dtype):
    jnp = jax.numpy
    m0, u = jnp.asarray(m0, dtype), (None if u is None else jnp.asarray(u, dtype))
    if params is None:
        function, arguments = module.propagate, (m0, steps, u)
    else:   # the jitted propagate behind the parameter check (which runs once, eagerly)
        function = module._propagate
        arguments = (m0, steps, u, module._checked({k: jnp.asarray(v, dtype) for k, v in params.items()}))
    started = time.perf_counter()
    lowered = function.lower(*arguments)
    trace = time.perf_counter() - started
    started = time.perf_counter()
    compiled = lowered.compile()
    compile_seconds = time.perf_counter() - started
    dynamic = [a for a in arguments if not isinstance(a, int)]
    result = compiled(*dynamic)
    run = _best(lambda: compiled(*dynamic).block_until_ready(), trials)
    return result, trace, compile_seconds, run


def _grad_figures(jax, module, m0, u, params, steps: int, trials: int):
    jnp = jax.numpy
    m0 = jnp.asarray(m0)
    wrt = "parameters" if params is not None else "inputs" if u is not None else "start"

    def loss(x):
        start, inputs, values = m0, u, params
        if wrt == "parameters":
            values = x
        elif wrt == "inputs":
            inputs = x
        else:
            start = x
        final = module.propagate(start, steps, inputs, **({"params": values} if values is not None else {}))[-1]
        return jnp.trace(module.covariance(final), axis1=-2, axis2=-1).sum()

    x = {k: jnp.asarray(v) for k, v in params.items()} if wrt == "parameters" else jnp.asarray(u) if u is not None else m0
    gradient = jax.jit(jax.grad(loss))
    started = time.perf_counter()
    compiled = gradient.lower(x).compile()
    compile_seconds = time.perf_counter() - started
    run = _best(lambda: jax.block_until_ready(compiled(x)), trials)
    return compile_seconds, run, wrt


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", action="append", type=Path, help="spec(s) to run (repeatable)")
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, one spec, no float32 run: only checks "
                        "that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.spec, args.batch, args.steps, args.trials = args.spec or DEFAULT_SPECS[:1], 4, 3, 1
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax

    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    print(f"# JAX {jax.__version__} on {jax.devices()[0].platform} ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores), numpy {np.__version__}; batch {args.batch}, {args.steps} steps, "
          f"best of {args.trials}\n")
    print("| spec | moments | numpy s | jax f64 s | speed-up | jax f32 s | speed-up | trace s | XLA compile s "
          "| max rel diff f64 | grad compile s | grad run s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for path in args.spec or DEFAULT_SPECS:
            system = build_system(load_spec(str(path)))
            numpy_module = _import(system, "python", Path(tmp))
            jax_module = _import(system, "jax", Path(tmp))
            m0, u, params = _problem(numpy_module, system, args.batch, args.steps)
            given = {"params": params} if params else {}
            expected = numpy_module.propagate(m0, args.steps, u, **given)
            numpy_seconds = _best(lambda: numpy_module.propagate(m0, args.steps, u, **given), args.trials)
            result, trace, compile_seconds, f64 = _jax_figures(jax, jax_module, m0, u, params, args.steps,
                                                               args.trials, jnp.float64)
            scale = np.max(np.abs(expected.reshape(-1, system.n_moments)), axis=0)
            difference = float(np.max(np.abs(np.asarray(result) - expected) / scale))
            f32 = f64 if args.smoke else _jax_figures(jax, jax_module, m0, u, params, args.steps, args.trials,
                                                      jnp.float32)[3]
            grad_compile, grad_run, wrt = _grad_figures(jax, jax_module, m0, u, params, args.steps, args.trials)
            print(f"| {path.name} | {system.n_moments} | {numpy_seconds:.3f} | {f64:.3f} | "
                  f"{numpy_seconds / f64:.1f}x | {f32:.3f} | {numpy_seconds / f32:.1f}x | {trace:.2f} | "
                  f"{compile_seconds:.2f} | {difference:.1e} | {grad_compile:.2f} | {grad_run:.3f} (d/d {wrt}) |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
