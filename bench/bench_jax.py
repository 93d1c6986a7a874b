"""The JAX module's compile and run times, straight-line against the step as data (issue 28), in one run, on the
CPU, against the numpy module and the C step_batch of the same system.

    PYTHONPATH=$PWD python bench/bench_jax.py [--cases car2 bicycle car4 car6] [--spec PATH ...] [--forms raw central]
        [--batch 1000] [--steps 100] [--batch-steps 10] [--straight-max 2500] [--trials 3] [--smoke]
        [--baseline TREE [--rounds 3]]

Cases: `car2` the paper's car (specs/dubins.yaml, 20 moments raw), `bicycle` specs/bicycle.yaml (67), `car4`
and `car6` the car with every moment of x, y up to order 4 and 6 (145 and 607 moments raw), each in raw and
central coordinates (`--spec PATH` adds a spec file; without --cases it replaces the default cases). For
each, the JAX module is rendered with `--step-style straight` (only while the step
has at most STRAIGHT_MAX terms: XLA needs minutes beyond) and `--step-style table`, and measured:
- trace + XLA compile (CPU seconds of this process, all threads) of jit(propagate) over STEPS steps, and of
  jit(grad(loss)), loss the final covariance trace (or the sum of the final moments) as a function of every
  input (or of the start without inputs);
- run time per step of the compiled propagate on one trajectory, and per trajectory-step of
  jit(vmap(propagate)) over BATCH trajectories (each its own start and inputs) for BATCH_STEPS steps, in wall
  time and in CPU time (this process, all threads: the like-for-like ratio to numpy's single-threaded batch
  under load), and the CPU seconds of that program's compile (`vmap jit s`);
- the float64 result against the numpy module (max difference relative to each moment's scale).
- the same module on float32 arrays (--no-float32 skips): its vmap run time and its difference from the numpy
  module's float64 result over STEPS steps, and the digits that keeps (-log10 of that difference).
With `--baseline TREE` each JAX module is also rendered by TREE's treeringc (its CLI in a child interpreter,
the same style and coordinates) and both are measured in this process in `--rounds` rounds (default 3), the
order alternating and each module imported afresh every round (so every round traces and compiles anew); a
row per tree gives the medians over rounds (numpy's too), and a ratio row this tree / baseline.
Beside them: treeringc's own compile of the spec (CPU seconds, the ratio the issue's goal names), the numpy
module (`--step-style auto`) batched over the same BATCH trajectories, and the C step_batch (gcc -O2
-march=native, `--step-style auto`) over them, per trajectory-step. Run times are the best of TRIALS.
"""
from __future__ import annotations

import argparse
import ctypes
import importlib.util
import itertools
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import Options, build_system, load_spec, render  # noqa: E402
from treeringc.options import Budget  # noqa: E402

CASES = ("car2", "bicycle", "car4", "car6")
STRAIGHT_MAX = 2500
_names = itertools.count()


def spec_text(case: str) -> str:
    if case.endswith(".yaml"):   # a spec given with --spec
        return Path(case).read_text()
    if case == "bicycle":
        return (ROOT / "specs" / "bicycle.yaml").read_text()
    order = int(case[3:])
    text = (ROOT / "specs" / "dubins.yaml").read_text()
    if order == 2:
        return text
    text = re.sub(r"^name: dubins$", f"name: car{order}", text, flags=re.M)
    return re.sub(r"^moments: .*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)


def case_system(case: str, form: str, directory: Path):
    """The spec of `case` written into `directory`: its path, the options of `form` and its system."""
    path = directory / f"{Path(case).stem}.yaml"
    path.write_text(spec_text(case))
    options = Options(central=form == "central", budget=Budget(max_seconds=1200.0))
    return path, options, build_system(load_spec(str(path)), options)


def load(system, language: str, style: str, directory: Path):
    """The module of `system` rendered in a folder of its own: a module with more than 1 MiB of tables (the
    central order-6 car's numpy module) comes with its tables file, which it reads beside it by name."""
    folder = directory / f"{style}_{next(_names)}"
    folder.mkdir()
    files = render(system, language, options=Options(central=system.central, step_style=style))
    for generated in files:
        if isinstance(generated.content, bytes):
            (folder / generated.name).write_bytes(generated.content)
        else:
            (folder / generated.name).write_text(generated.content)
    (module,) = [generated.name for generated in files if generated.name.endswith(".py")]
    return import_file(folder / module)


def render_baseline(tree: Path, spec: Path, central: bool, style: str, directory: Path) -> Path:
    """The JAX module of `spec` as `tree`'s treeringc renders it (its CLI in a child interpreter)."""
    out = directory / f"baseline_{next(_names)}"
    command = [sys.executable, "-c", "from treeringc.cli import main; main()", "compile", str(spec), "--lang", "jax",
               "--step-style", style, "--central" if central else "--raw", "--max-seconds", "1200", "--force", "-q",
               "-o", str(out)]
    # run from the output directory: `python -c` puts the working directory first on sys.path, which would
    # import this tree's treeringc when the bench runs from its checkout
    out.mkdir()
    subprocess.run(command, check=True, capture_output=True, cwd=str(out), env=dict(os.environ, PYTHONPATH=str(tree)))
    (path,) = out.glob("*_jax.py")
    return path


def import_file(path: Path):
    """A fresh import of the module at `path` (its own jitted functions: nothing traced is shared)."""
    spec = importlib.util.spec_from_file_location(f"{path.stem}_{next(_names)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def best(function, trials: int) -> float:
    return best_wall_and_cpu(function, trials)[0]


def best_wall_and_cpu(function, trials: int):
    """The least wall time and the least CPU time (this process, all threads) of `trials` calls: under load
    the wall time includes waiting for a core, and XLA's dot uses threads where numpy uses one, so the CPU
    time gives the like-for-like ratio of the work."""
    walls, cpus = [], []
    for _ in range(trials):
        started, started_cpu = time.perf_counter(), time.process_time()
        function()
        walls.append(time.perf_counter() - started)
        cpus.append(time.process_time() - started_cpu)
    return min(walls), min(cpus)


def cpu(function):
    started = time.process_time()
    value = function()
    return value, time.process_time() - started


def problem(numpy_module, system, batch: int, steps: int, rng):
    """Starts (one point per trajectory, shape (batch, n)) and inputs (steps, batch, inputs) or None."""
    point = {}
    for name in numpy_module.DECLARED_STATES:
        try:
            numpy_module.initial_moments(**point)
            break
        except ValueError:
            point[name] = rng.uniform(-0.5, 0.5, batch)
    m0 = np.asarray(numpy_module.initial_moments(**point))
    m0 = np.ascontiguousarray(np.broadcast_to(m0, (batch, system.n_moments)))
    u = rng.uniform(-0.5, 0.5, (steps, batch, len(system.inputs))) if system.inputs else None
    return m0, u


def jax_figures(jax, module, m0, u, steps: int, batch_steps: int, trials: int):
    jnp = jax.numpy
    single, inputs = jnp.asarray(m0[0]), None if u is None else jnp.asarray(u[:, 0])
    propagate = jax.jit(lambda m, v: module.propagate(m, steps, v))
    compiled, compile_cpu = cpu(lambda: propagate.lower(single, inputs).compile())
    result = np.asarray(compiled(single, inputs))
    run = best(lambda: jax.block_until_ready(compiled(single, inputs)), trials) / steps

    def loss(m, v):
        final = module.propagate(m, steps, v)[-1]
        if hasattr(module, "covariance"):
            return jnp.trace(module.covariance(final))
        return jnp.sum(final)

    wrt = 1 if u is not None else 0
    gradient = jax.jit(jax.grad(loss, argnums=wrt))
    grad_compiled, grad_cpu = cpu(lambda: gradient.lower(single, inputs).compile())
    grad_run = best(lambda: jax.block_until_ready(grad_compiled(single, inputs)), trials)
    mapped = jax.jit(jax.vmap(lambda m, v: module.propagate(m, batch_steps, v), in_axes=(0, None if u is None else 1)))
    starts, batch_inputs = jnp.asarray(m0), None if u is None else jnp.asarray(u[:batch_steps])
    vmapped, vmap_compile_cpu = cpu(lambda: mapped.lower(starts, batch_inputs).compile())
    wall, cpu_time = best_wall_and_cpu(lambda: jax.block_until_ready(vmapped(starts, batch_inputs)), trials)
    return {"compile": compile_cpu, "grad_compile": grad_cpu, "step_us": run * 1e6, "grad_run": grad_run,
            "vmap_compile": vmap_compile_cpu, "vmap_us": wall / (len(m0) * batch_steps) * 1e6,
            "vmap_cpu_us": cpu_time / (len(m0) * batch_steps) * 1e6, "result": result}


def float32_figures(jax, module, m0, u, steps: int, batch_steps: int, trials: int, expected, scale):
    """The same module on float32 arrays (floating arrays keep their dtype, x64 or not): the max difference
    from the numpy module's float64 result relative to each moment's scale over STEPS steps (its digits kept:
    -log10), the same for the covariance outputs (relative to their largest entry; the smallest moments'
    scales make the first a pessimistic figure), and us per trajectory-step of jit(vmap(propagate)) as in
    jax_figures."""
    jnp = jax.numpy
    f32 = jnp.float32
    single, inputs = jnp.asarray(m0[0], f32), None if u is None else jnp.asarray(u[:, 0], f32)
    result = np.asarray(jax.jit(lambda m, v: module.propagate(m, steps, v))(single, inputs), np.float64)
    mapped = jax.jit(jax.vmap(lambda m, v: module.propagate(m, batch_steps, v), in_axes=(0, None if u is None else 1)))
    starts, batch_inputs = jnp.asarray(m0, f32), None if u is None else jnp.asarray(u[:batch_steps], f32)
    vmapped = mapped.lower(starts, batch_inputs).compile()
    per_trajectory_step = best(lambda: jax.block_until_ready(vmapped(starts, batch_inputs)), trials)
    figures = {"vmap32_us": per_trajectory_step / (len(m0) * batch_steps) * 1e6,
               "error32": float(np.max(np.abs(result - expected) / scale)), "cov32": float("nan")}
    if hasattr(module, "covariance"):   # what a planner reads: relative to the covariance's largest entry
        want = np.asarray(module.covariance(jnp.asarray(expected)))
        got = np.asarray(module.covariance(jnp.asarray(result, f32)), np.float64)
        figures["cov32"] = float(np.max(np.abs(got - want)) / np.max(np.abs(want)))
    return figures


def c_batch_runner(system, directory: Path, m0, u, batch_steps: int):
    """A function running the C step_batch (gcc -O2 -march=native, --step-style auto) `batch_steps` steps over
    the trajectories of m0 (structure of arrays)."""
    files = render(system, "c", options=Options(central=system.central))
    for generated in files:
        (directory / generated.name).write_text(generated.content)
    source = directory / f"{system.name}.c"
    library = directory / f"lib{system.name}_{next(_names)}.so"
    subprocess.run(["gcc", "-O2", "-march=native", "-shared", "-fPIC", str(source), "-o", str(library), "-lm"],
                   check=True, capture_output=True)
    step_batch = getattr(ctypes.CDLL(str(library)), f"{system.name}_step_batch")
    n = len(m0)
    soa = np.ascontiguousarray(m0.T)
    inputs = None if u is None else [np.ascontiguousarray(u[t].T) for t in range(batch_steps)]
    pointer = ctypes.POINTER(ctypes.c_double)

    def run():
        m = soa.copy()
        for t in range(batch_steps):
            step_batch(ctypes.c_size_t(n), m.ctypes.data_as(pointer),
                       None if inputs is None else inputs[t].ctypes.data_as(pointer), m.ctypes.data_as(pointer))

    return run


def c_batch(system, directory: Path, m0, u, batch_steps: int, trials: int):
    """us per trajectory-step of the C step_batch (gcc -O2 -march=native, --step-style auto)."""
    return best(c_batch_runner(system, directory, m0, u, batch_steps), trials) / (len(m0) * batch_steps) * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument("--spec", action="append", default=[], help="a spec file to measure as a case (repeatable)")
    parser.add_argument("--forms", nargs="+", choices=("raw", "central"), default=["raw", "central"])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--batch-steps", type=int, default=10)
    parser.add_argument("--straight-max", type=int, default=STRAIGHT_MAX,
                        help="straight-line JAX modules only up to this many step terms")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--no-c", action="store_true", help="skip the C step_batch")
    parser.add_argument("--no-float32", action="store_true", help="skip the float32 figures")
    parser.add_argument("--smoke", action="store_true", help="car2 raw, tiny sizes: only checks that the script runs")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="another checkout: its JAX modules measured alternately with this tree's")
    parser.add_argument("--rounds", type=int, default=None, help="rounds with --baseline (default 3; else 1)")
    args = parser.parse_args(argv)
    if args.spec:
        args.cases = [case for case in args.cases if case not in CASES or "--cases" in (argv or sys.argv)]
        args.cases += [str(Path(path).resolve()) for path in args.spec]
    if args.smoke:
        args.cases, args.forms, args.batch, args.steps, args.batch_steps, args.trials = ["car2"], ["raw"], 4, 3, 2, 1
    rounds = args.rounds or (3 if args.baseline is not None else 1)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax

    jax.config.update("jax_enable_x64", True)
    print(f"# JAX {jax.__version__} on {jax.devices()[0].platform} ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores), numpy {np.__version__}; propagate over {args.steps} steps; batches of "
          f"{args.batch} trajectories over {args.batch_steps} steps; best of {args.trials}; float64, and float32 in the "
          "f32 columns (digits kept: -log10 of the max rel diff)"
          + (f"; against {args.baseline.resolve()}, medians of {rounds} alternating rounds" if args.baseline else "")
          + f"; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| case | form | moments | terms | style | treeringc s | jit s | grad jit s | grad / treeringc "
          "| step us | grad run s | vmap jit s | vmap us/traj-step | numpy us/traj-step | C us/traj-step | jax / numpy "
          "| vmap CPU us | numpy CPU us | jax / numpy, CPU | max rel diff | f32 vmap us/traj-step | f32 / numpy | f32 max rel diff | f32 digits | f32 cov digits |")
    print("|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
          "---:|---:|---:|")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for case, form in itertools.product(args.cases, args.forms):
            path = directory / f"{Path(case).stem}.yaml"
            path.write_text(spec_text(case))
            options = Options(central=form == "central", budget=Budget(max_seconds=1200.0))

            def compile_spec():
                system = build_system(load_spec(str(path)), options)
                render(system, "jax", options=options)
                return system

            system, treeringc_cpu = cpu(compile_spec)
            terms = sum(map(len, system.updates))
            numpy_module = load(system, "python", "auto", directory)
            m0, u = problem(numpy_module, system, args.batch, args.steps, rng)
            expected = numpy_module.propagate(m0[0], args.steps, None if u is None else u[:, 0])
            scale = np.max(np.abs(expected), axis=0)
            scale[scale == 0] = 1.0
            batch_inputs = None if u is None else u[:args.batch_steps]

            def numpy_batched():
                """us per trajectory-step of numpy's batch: (wall, CPU)."""
                times = best_wall_and_cpu(lambda: numpy_module.propagate(m0, args.batch_steps, batch_inputs),
                                          args.trials)
                return tuple(t / (args.batch * args.batch_steps) * 1e6 for t in times)

            c_us = float("nan") if args.no_c else c_batch(system, directory, m0, u, args.batch_steps, args.trials)
            for style in ("straight", "table"):
                if style == "straight" and terms > args.straight_max:
                    continue
                trees = {"": lambda: load(system, "jax", style, directory)}
                if args.baseline is not None:
                    baseline_path = render_baseline(args.baseline, path, system.central, style, directory)
                    trees[" (baseline)"] = lambda: import_file(baseline_path)
                runs = {label: [] for label in trees}
                for round_number in range(rounds):
                    for label in (list(trees) if round_number % 2 == 0 else list(trees)[::-1]):
                        module = trees[label]()
                        figures = jax_figures(jax, module, m0, u, args.steps, args.batch_steps, args.trials)
                        figures["numpy_us"], figures["numpy_cpu_us"] = numpy_batched()
                        figures["difference"] = float(np.max(np.abs(figures.pop("result") - expected) / scale))
                        figures.update({"vmap32_us": float("nan"), "error32": float("nan"), "cov32": float("nan")}
                                       if args.no_float32 else
                                       float32_figures(jax, module, m0, u, args.steps, args.batch_steps, args.trials,
                                                       expected, scale))
                        runs[label].append(figures)
                medians = {label: {key: float(np.median([run[key] for run in values])) for key in values[0]}
                           for label, values in runs.items()}
                for label, figures in medians.items():
                    print(f"| {Path(case).stem} | {form} | {system.n_moments} | {terms} | {style}{label} | "
                          f"{treeringc_cpu:.2f} | {figures['compile']:.2f} | {figures['grad_compile']:.2f} | "
                          f"{figures['grad_compile'] / treeringc_cpu:.1f}x | {figures['step_us']:.1f} | "
                          f"{figures['grad_run']:.3f} | {figures['vmap_compile']:.2f} | {figures['vmap_us']:.2f} | "
                          f"{figures['numpy_us']:.2f} | {c_us:.2f} | {figures['vmap_us'] / figures['numpy_us']:.2f}x | "
                          f"{figures['vmap_cpu_us']:.2f} | {figures['numpy_cpu_us']:.2f} | "
                          f"{figures['vmap_cpu_us'] / figures['numpy_cpu_us']:.2f}x | {figures['difference']:.1e} | {figures['vmap32_us']:.2f} | "
                          f"{figures['vmap32_us'] / figures['numpy_us']:.2f}x | {figures['error32']:.1e} | "
                          f"{-np.log10(max(figures['error32'], 1e-300)):.1f} | "
                          f"{-np.log10(max(figures['cov32'], 1e-300)):.1f} |")
                if args.baseline is not None:
                    this, base = medians[""], medians[" (baseline)"]
                    print(f"| {Path(case).stem} | {form} | | | {style}: this / baseline | | "
                          f"{this['compile'] / base['compile']:.2f}x | "
                          f"{this['grad_compile'] / base['grad_compile']:.2f}x | | "
                          f"{this['step_us'] / base['step_us']:.2f}x | {this['grad_run'] / base['grad_run']:.2f}x | "
                          f"{this['vmap_compile'] / base['vmap_compile']:.2f}x | {this['vmap_us'] / base['vmap_us']:.2f}x "
                          f"| | | | {this['vmap_cpu_us'] / base['vmap_cpu_us']:.2f}x | | | | | | | | | | |")
                sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
