"""The RK4 step of an approximate closure in continuous time (issue 25): its accuracy against its substeps, the
closure's error against a Monte Carlo of the SDE, and the closure of the Euler-Maruyama step beside it.

For specs/approximate/logistic_sde.yaml (dx = (x - x^2) dt + 0.3 x dW, normal closure at order 4), one run:

  - the closed moment ODE integrated by RK4 with N = 1, 2, 4, ..., 64 substeps per dt = 0.1, over STEPS steps: the
    worst relative error of every moment against N = 1024 (the integration error alone) and its ratio to the next
    N (16 for a fourth-order method);
  - a Monte Carlo of the SDE (Euler-Maruyama with dt / MC_SUBSTEPS, the drift and diffusion written out here):
    the worst relative error of the mean and the variance over t = 1..STEPS of the default-N closure, and of the
    same closure of the spec's Euler-Maruyama step (`discretise: euler-maruyama`), with the Monte Carlo's own
    relative standard error of the variance (about sqrt(2 / samples));
  - the step's cost per N (numpy, one trajectory), against the Euler-Maruyama closure's step in the same run.

The default substep count (closure_sde.DEFAULT_SUBSTEPS) is the smallest N whose integration error is below
1e-4 of the closure's own error against Monte Carlo (the smaller of its mean and variance errors).

    PYTHONPATH=. python bench/bench_closure_sde.py                  # 2e5 paths, 50 steps
    PYTHONPATH=. python bench/bench_closure_sde.py --samples 2000 --steps 5
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import load_spec_text, render  # noqa: E402
from treeringc.algebra.closure_sde import DEFAULT_SUBSTEPS  # noqa: E402
from treeringc.options import Options  # noqa: E402
from treeringc.pipeline import build_system  # noqa: E402

EXAMPLE = ROOT / "specs" / "approximate" / "logistic_sde.yaml"


def module_of(text: str, directory: Path, name: str):
    system = build_system(load_spec_text(text.encode(), "logistic_sde.yaml"), Options(central=True))
    (generated,) = render(system, "python")
    path = directory / f"{name}.py"
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def with_substeps(n: int) -> str:
    return EXAMPLE.read_text().replace("closure: {", f"closure: {{substeps: {n}, ")


def monte_carlo(steps: int, samples: int, substeps: int):
    rng = np.random.default_rng(11)
    x = rng.gamma(100, 0.005, samples)
    h = 0.1 / substeps
    means, variances = [x.mean()], [x.var(ddof=1)]
    for _ in range(steps):
        for _ in range(substeps):
            x = x + (x - x * x) * h + 0.3 * x * np.sqrt(h) * rng.standard_normal(samples)
        means.append(x.mean())
        variances.append(x.var(ddof=1))
    return np.array(means), np.array(variances)


def step_seconds(module, rounds: int = 200) -> float:
    m = module.initial_moments()
    started = time.perf_counter()
    for _ in range(rounds):
        module.step(m)
    return (time.perf_counter() - started) / rounds


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200000)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--mc-substeps", type=int, default=100)
    parser.add_argument("--max-substeps", type=int, default=64)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        directory = Path(scratch)
        reference_module = module_of(with_substeps(1024), directory, "rk1024")
        reference = reference_module.propagate(reference_module.initial_moments(), steps=args.steps)
        euler = module_of(EXAMPLE.read_text().replace("discretise: exact", "discretise: euler-maruyama"),
                          directory, "euler")
        print(f"RK4 integration error over {args.steps} steps of dt = 0.1 (worst relative error of any moment "
              "against 1024 substeps)")
        print(f"{'N':>5} {'error':>10} {'ratio':>7} {'step (us)':>10}")
        errors, previous, n = {}, None, 1
        modules = {}
        while n <= args.max_substeps:
            module = modules[n] = module_of(with_substeps(n), directory, f"rk{n}")
            trajectory = module.propagate(module.initial_moments(), steps=args.steps)
            error = float(np.max(np.abs(trajectory[1:] - reference[1:]) / np.abs(reference[1:])))
            errors[n] = error
            ratio = f"{previous / error:7.1f}" if previous else " " * 7
            print(f"{n:>5} {error:10.2e} {ratio} {step_seconds(module) * 1e6:10.1f}")
            previous, n = error, 2 * n
        print(f"Euler-Maruyama closure step: {step_seconds(euler) * 1e6:.1f} us")
        mc_mean, mc_variance = monte_carlo(args.steps, args.samples, args.mc_substeps)
        print(f"\nMonte Carlo: {args.samples} paths, Euler-Maruyama with dt/{args.mc_substeps}; variance relative "
              f"standard error ~{np.sqrt(2 / args.samples):.2%}")
        rows = [(f"RK4 closure, N = {DEFAULT_SUBSTEPS} (default)", modules.get(DEFAULT_SUBSTEPS)
                 or module_of(with_substeps(DEFAULT_SUBSTEPS), directory, "default")),
                ("closure of the Euler-Maruyama step (dt = 0.1)", euler)]
        closure_error = None
        for label, module in rows:
            trajectory = module.propagate(module.initial_moments(), steps=args.steps)
            mean = trajectory[:, module.MOMENTS.index("mean(x)")]
            variance = trajectory[:, module.MOMENTS.index("C[x^2]")]
            worst_mean = float(np.max(np.abs(mean[1:] / mc_mean[1:] - 1)))
            worst_variance = float(np.max(np.abs(variance[1:] / mc_variance[1:] - 1)))
            closure_error = closure_error if closure_error is not None else min(worst_mean, worst_variance)
            print(f"  {label:48s} worst relative error: mean {worst_mean:.3%}, variance {worst_variance:.3%}")
        enough = min((n for n, e in errors.items() if e < 1e-4 * closure_error), default=None)
        print(f"\nsmallest N with integration error < 1e-4 of the closure's ({closure_error:.3%}): {enough}; "
              f"default {DEFAULT_SUBSTEPS}")


if __name__ == "__main__":
    main()
