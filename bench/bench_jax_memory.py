"""Memory of the JAX module's reverse mode (issue 28): jit(grad(loss of propagate)) over STEPS steps and B
trajectories, measured, per case and batch size, in a fresh interpreter each.

    PYTHONPATH=$PWD python bench/bench_jax_memory.py [--cases car2 bicycle car4 car6] [--forms raw central]
        [--batches 100 1000 10000] [--run-batches B ...] [--steps 100] [--run-below 6] [--baseline TREE]
        [--returns trajectory final step] [--smoke]

Cases as bench/bench_jax.py's (`car2` the paper's car, `bicycle`, `car4`, `car6` the car to order 4 and 6),
rendered with `--step-style auto`. The B trajectories are the module's own leading batch axis (starts (B, n),
inputs (STEPS, B, inputs)), each its own start and inputs; the loss is the sum over trajectories of the final
covariance's trace, differentiated with respect to every input (or the starts without inputs), read from
the trajectory `propagate` returns (`--returns trajectory`, the default) or from `propagate(..., final=True)`
(`final`: the last step's moments only, the JAX module's keyword); `step`, one piece of those figures:
jit(grad) of the sum of one step's moments (what a gradient adds to the moments the scan keeps, 2
ceil(sqrt(steps)) vectors per trajectory past propagate's _NESTED_STEPS_ABOVE, else all of them). Per row:
- XLA's own analysis of the compiled program (`jax.jit(f).lower(...).compile().memory_analysis()`): the
  temporaries (temp_size_in_bytes, the peak of everything XLA allocates besides arguments and outputs) and
  the argument and output sizes, in MB;
- the child's peak RSS (resource.getrusage, MB) after the compile, and after one run of the compiled gradient
  (the run only at the RUN_BATCHES sizes, default every one, and where XLA's temp + argument + output sizes
  are below RUN_BELOW GB; else "-"): the difference is what the run itself added to the process.
With `--baseline TREE` each module is also rendered by TREE's treeringc (its CLI) and measured the same way,
a row per tree.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

CASES = ("car2", "bicycle", "car4", "car6")
_MB = 1 << 20


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024   # Linux: KiB


def child(module_path: str, batch: int, steps: int, run_below: float, returns: str = "trajectory") -> dict:
    """The figures of one (module, batch): run in a fresh interpreter (so that the peak RSS is this program's)."""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    jax.config.update("jax_enable_x64", True)
    from bench_jax import import_file

    jnp = jax.numpy
    module = import_file(Path(module_path))
    rng = np.random.default_rng(0)
    point = {}
    for name in module.DECLARED_STATES:   # a point start per trajectory, as bench_jax.problem builds it
        try:
            module.initial_moments(**point)
            break
        except ValueError:
            point[name] = jnp.asarray(rng.uniform(-0.5, 0.5, batch))
    m0 = jnp.broadcast_to(module.initial_moments(**point), (batch, len(module.MOMENTS)))
    inputs = jnp.asarray(rng.uniform(-0.5, 0.5, (steps, batch, len(module.INPUTS)))) if module.INPUTS else None

    def loss(m, u):
        if returns == "step":
            return jnp.sum(module.step(m, None if u is None else u[0]))
        last = module.propagate(m, steps, u, final=True) if returns == "final" else module.propagate(m, steps, u)[-1]
        return jnp.sum(jnp.trace(module.covariance(last), axis1=-2, axis2=-1))

    gradient = jax.jit(jax.grad(loss, argnums=1 if inputs is not None and returns != "step" else 0))
    compiled = gradient.lower(m0, inputs).compile()
    analysis = compiled.memory_analysis()
    figures = {"temp": analysis.temp_size_in_bytes / _MB, "arguments": analysis.argument_size_in_bytes / _MB,
               "outputs": analysis.output_size_in_bytes / _MB, "rss_compiled": peak_rss_mb(), "rss_run": None}
    if (figures["temp"] + figures["arguments"] + figures["outputs"]) / 1024 < run_below:
        value = np.asarray(jax.block_until_ready(compiled(m0, inputs)))
        figures["rss_run"] = peak_rss_mb()
        figures["finite"] = bool(np.all(np.isfinite(value)))
    return figures


def measure(module_path: Path, batch: int, steps: int, run_below: float, returns: str = "trajectory") -> dict:
    command = [sys.executable, __file__, "--child", str(module_path), str(batch), str(steps), str(run_below),
               returns]
    done = subprocess.run(command, capture_output=True, text=True, env=dict(os.environ, JAX_PLATFORMS="cpu"))
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument("--forms", nargs="+", choices=("raw", "central"), default=["raw", "central"])
    parser.add_argument("--batches", nargs="+", type=int, default=[100, 1000, 10000])
    parser.add_argument("--run-batches", nargs="+", type=int, default=None,
                        help="run the gradient at these batch sizes only (default: every one)")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--run-below", type=float, default=6.0,
                        help="run the gradient only where XLA's total is below this many GB")
    parser.add_argument("--baseline", type=Path, default=None, help="another checkout, measured the same way")
    parser.add_argument("--returns", nargs="+", choices=("trajectory", "final", "step"), default=["trajectory"],
                        help="the loss read from the returned trajectory, from propagate(..., final=True), or "
                             "one step's (its gradient's own temporaries)")
    parser.add_argument("--smoke", action="store_true", help="car2 raw, tiny sizes: only checks that the script runs")
    args = parser.parse_args(argv)
    if args.child:
        path, batch, steps, run_below, returns = args.child
        print(json.dumps(child(path, int(batch), int(steps), float(run_below), returns)))
        return 0
    if args.smoke:
        args.cases, args.forms, args.batches, args.steps = ["car2"], ["raw"], [4], 3
        args.returns = ["trajectory", "final", "step"]

    os.environ["JAX_ENABLE_X64"] = "1"   # load() imports the module here too: no float32 warning
    from bench_jax import case_system, load, render_baseline

    print(f"# jit(grad(loss of propagate)) over {args.steps} steps, B trajectories as the module's own batch axis, "
          f"float64, CPU; XLA's memory_analysis and the child's peak RSS (MB); load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| case | form | moments | tree | returns | B | XLA temp MB | arguments MB | outputs MB | temp / B (KB) "
          "| RSS compiled MB | RSS after run MB | run added MB |")
    print("|---|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for case, form in itertools.product(args.cases, args.forms):
            path, _, system = case_system(case, form, directory)
            trees = {"this": Path(load(system, "jax", "auto", directory).__file__)}
            if args.baseline is not None:
                trees["baseline"] = render_baseline(args.baseline, path, system.central, "auto", directory)
            rows = [(batch, label, module_path, returns) for batch in args.batches
                    for label, module_path in trees.items() for returns in args.returns]
            for batch, label, module_path, returns in rows:
                runs = args.run_batches is None or batch in args.run_batches
                figures = measure(module_path, batch, args.steps, args.run_below if runs else 0.0, returns)
                if "error" in figures:
                    print(f"| {case} | {form} | {system.n_moments} | {label} | {returns} | {batch} | {figures['error']} "
                          "| | | | | | |")
                    continue
                run = figures["rss_run"]
                print(f"| {case} | {form} | {system.n_moments} | {label} | {returns} | {batch} | {figures['temp']:.1f} | "
                      f"{figures['arguments']:.1f} | {figures['outputs']:.1f} | "
                      f"{figures['temp'] * 1024 / batch:.1f} | {figures['rss_compiled']:.0f} | "
                      + ("- | - |" if run is None else f"{run:.0f} | {run - figures['rss_compiled']:.0f} |"))
                sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
