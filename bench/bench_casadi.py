"""The CasADi target (issue 27), in one run: build time, IPOPT against the JAX example, C step speed.

    PYTHONPATH=$PWD python bench/bench_casadi.py [--trials 5] [--steps 200000] [--repeats 5]
        [--hessian-cache DIR | --fresh-hessian] [--jit] [--smoke]

- Build: the CasADi Functions of the order-2 car (examples/jax_trajopt/car.yaml, 20 moments): step_function()
  and propagate_function(20), from a freshly imported module (goal: under 1 s), and the wall NLP of
  examples/casadi_trajopt (IPOPT with the expanded exact Hessian).
- Solve: IPOPT on the wall problem against the JAX example's penalty-Adam optimise() on the same car, goal,
  wall, epsilon and horizon, in this process, four ways: with the exact Hessian of the Lagrangian evaluated in
  CasADi's SX virtual machine (the example's default) or compiled to C (`--compiled-hessian` in the example:
  gcc -O1 once, 80 s of CPU, then loaded from a cache on disk keyed by the NLP; the row says whether this run
  compiled it and what that cost), each with IPOPT's default barrier_tol_factor and with the example's
  `--fast-barrier` (60). JAX's first call (which compiles) and then `--repeats` rounds of one
  compiled JAX call and one solve of each IPOPT variant, interleaved so that each round meets the same load:
  medians of wall time and of the process's CPU time (a machine shared with other jobs inflates wall times,
  unevenly: XLA runs on both cores, IPOPT on one), the objective |E[p_T] - goal|^2 + 0.02 mean(u^2) and the
  Boole-Cantelli bound of each plan (goals: the bound within 1e-8 of epsilon or below, the objective no worse
  than JAX's, at most 1/5 of its time).
- Step: the C that Function.generate writes for the step, against treeringc's own C step (`--lang c`), both
  gcc -O2, chained over `--steps` steps with varying inputs, trials alternating (minimum per step; goal:
  CasADi's within 3x).
"""
from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import Options, build_system, load_spec, render  # noqa: E402
from c_clock import clock_head  # noqa: E402

CAR = ROOT / "examples" / "jax_trajopt" / "car.yaml"
EPSILON = 0.05

DRIVER = clock_head() + r"""#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include "car.h"
#include "casadi_step.h"

int main(int argc, char **argv) {
    long steps = argc > 1 ? atol(argv[1]) : 1000, t;
    int trials = argc > 2 ? atoi(argv[2]) : 3, trial, k;
    double start[CAR_N_MOMENTS], a[CAR_N_MOMENTS], b[CAR_N_MOMENTS], next[CAR_N_MOMENTS], u[2];
    double best_treeringc = 1e30, best_casadi = 1e30, t0, spent, worst = 0.0;
    casadi_int n_arg, n_res, n_iw, n_w;
    const double **arg;
    double **res, *w;
    casadi_int *iw;
    casadi_step_work(&n_arg, &n_res, &n_iw, &n_w);
    arg = malloc(sizeof(*arg) * (size_t)n_arg);
    res = malloc(sizeof(*res) * (size_t)n_res);
    iw = malloc(sizeof(*iw) * (size_t)(n_iw + 1));
    w = malloc(sizeof(*w) * (size_t)(n_w + 1));
    for (k = 0; k < CAR_N_MOMENTS; ++k) {
        if (scanf("%lf", &start[k]) != 1) return 1;
    }
    for (k = 1; k < n_arg; ++k) arg[k] = 0;
    for (k = 1; k < n_res; ++k) res[k] = 0;
    for (trial = 0; trial < trials; ++trial) {
        for (k = 0; k < CAR_N_MOMENTS; ++k) a[k] = b[k] = start[k];
        t0 = now();
        for (t = 0; t < steps; ++t) {
            u[0] = 0.1 * (double)(t % 7) - 0.3;
            u[1] = 0.05 * (double)(t % 11) - 0.25;
            car_step(a, u, next);
            for (k = 0; k < CAR_N_MOMENTS; ++k) a[k] = (t % 20 == 19) ? start[k] : next[k];
        }
        spent = (now() - t0) / (double)steps;
        if (spent < best_treeringc) best_treeringc = spent;
        t0 = now();
        for (t = 0; t < steps; ++t) {
            u[0] = 0.1 * (double)(t % 7) - 0.3;
            u[1] = 0.05 * (double)(t % 11) - 0.25;
            arg[0] = b;
            arg[1] = u;
            res[0] = next;
            casadi_step(arg, res, iw, w, 0);
            for (k = 0; k < CAR_N_MOMENTS; ++k) b[k] = (t % 20 == 19) ? start[k] : next[k];
        }
        spent = (now() - t0) / (double)steps;
        if (spent < best_casadi) best_casadi = spent;
        for (k = 0; k < CAR_N_MOMENTS; ++k) {
            double d = fabs(a[k] - b[k]) / (fabs(a[k]) + 1e-300);
            if (d > worst) worst = d;
        }
    }
    printf("%.3f %.3f %.3e\n", 1e9 * best_treeringc, 1e9 * best_casadi, worst);
    free(arg);
    free(res);
    free(iw);
    free(w);
    return 0;
}
"""


def _import(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def build_times(directory: Path) -> dict:
    """Seconds to import the generated module and build its Functions (first calls, nothing cached)."""
    system = build_system(load_spec(str(CAR)), Options(central=False))
    (generated,) = render(system, "casadi", options=Options(central=False))
    path = directory / generated.name
    path.write_text(generated.content)
    started = time.perf_counter()
    car = _import(path, "bench_car_casadi")
    imported = time.perf_counter()
    car.step_function()
    stepped = time.perf_counter()
    car.propagate_function(20)
    done = time.perf_counter()
    return {"import": imported - started, "step": stepped - imported, "propagate": done - stepped,
            "total": done - started, "module": car}


class CasadiRun:
    """The wall problem under IPOPT: NLP built once (with IPOPT's Hessian compiled to C when `hessian_cache` is
    given: compiled there on the first run, loaded later), then solved from the same cold start as often as
    asked (IPOPT is deterministic: the same iterations each time)."""

    def __init__(self, trajopt, car, jit: bool = False, hessian_cache=None, steps: int = 20, ipopt=()):
        self.trajopt, self.car, self.jit, self.cache, self.steps = trajopt, car, jit, hessian_cache, steps
        self.ipopt = ipopt
        started = time.perf_counter()
        self.problem = trajopt.wall_problem(car, jit, hessian_cache, steps, ipopt)
        self.plans = [self.once()]
        self.first = time.perf_counter() - started

    def once(self):
        plan = self.trajopt.optimise_wall(self.car, EPSILON, self.jit, self.cache, self.steps, self.ipopt)
        self.plans = getattr(self, "plans", []) + [plan]
        return plan

    def summary(self) -> dict:
        plans = self.plans[1:] or self.plans       # the first solve is part of `first`
        plan = plans[-1]
        return {"build": self.problem.seconds_to_build, "solve": float(np.median([p.seconds for p in plans])),
                "cpu": float(np.median([p.cpu_seconds for p in plans])), "total": self.first,
                "bound": plan.risk_bound, "objective": plan.objective, "iterations": plan.iterations,
                "status": plan.status, "hessian": self.problem.hessian, "solves": len(plans),
                "ipopt": ", ".join(f"{k} {v:g}" for k, v in self.ipopt) or "IPOPT's defaults"}


class JaxRun:
    """The JAX example's optimise(): the first call traces and compiles, the later ones run compiled."""

    def __init__(self, smoke: bool):
        import jax

        jax.config.update("jax_enable_x64", True)
        self.trajopt = _import(ROOT / "examples" / "jax_trajopt" / "trajopt.py", "jax_trajopt_bench")
        # the compiled call at XLA's defaults: the example's own options trade a faster compile for a 1.15-1.2x
        # slower run, which would flatter CasADi in a ratio whose denominator is the compiled call alone
        self.trajopt._COMPILER_OPTIONS = {}
        if smoke:
            self.trajopt.ITERATIONS, self.trajopt.PENALTIES = 2, (10.0,)
        with tempfile.TemporaryDirectory() as directory:
            self.car = self.trajopt.load_car(Path(directory))
        self.times, self.cpu = [], []
        self.once()

    def once(self):
        started, cpu_started = time.perf_counter(), time.process_time()
        self.plan = self.trajopt.optimise(self.car, EPSILON)
        self.times.append(time.perf_counter() - started)
        self.cpu.append(time.process_time() - cpu_started)

    def summary(self) -> dict:
        plan = self.plan
        objective = plan.miss ** 2 + self.trajopt.EFFORT * float(np.mean(plan.inputs ** 2))
        return {"first": self.times[0], "compiled": float(np.median(self.times[1:])),
                "compiled_cpu": float(np.median(self.cpu[1:])), "bound": plan.risk_bound, "objective": objective,
                "iterations": plan.iterations, "solves": len(self.times) - 1}


def step_speed(car_casadi, directory: Path, steps: int, trials: int) -> tuple:
    """(treeringc's C ns/step, CasADi's generated C ns/step, their largest relative difference)."""
    import casadi as ca

    system = build_system(load_spec(str(CAR)), Options(central=False))
    for generated in render(system, "c", options=Options(central=False)):
        (directory / generated.name).write_text(generated.content)
    m, u, p = ca.SX.sym("m", car_casadi.N_MOMENTS), ca.SX.sym("u", 2), ca.SX.sym("p", 0)
    renamed = ca.Function("casadi_step", [m, u, p], [car_casadi.step_function()(m, u, p)])
    generator = ca.CodeGenerator("casadi_step.c", {"with_header": True})
    generator.add(renamed)
    generator.generate(str(directory) + "/")
    (directory / "driver.c").write_text(DRIVER)
    program = directory / "bench_step"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-I", str(directory), str(directory / "driver.c"),
                    str(directory / "car.c"), str(directory / "casadi_step.c"), "-o", str(program), "-lm"],
                   check=True)
    start = " ".join(repr(float(v)) for v in np.asarray(car_casadi.initial_moments()).ravel())
    result = subprocess.run([str(program), str(steps), str(trials)], input=start, capture_output=True, text=True,
                            check=True)
    ours, theirs, difference = (float(v) for v in result.stdout.split())
    return ours, theirs, difference


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=5, help="C timing trials (minimum reported)")
    parser.add_argument("--steps", type=int, default=200_000, help="steps per C timing trial")
    parser.add_argument("--repeats", type=int, default=5, help="rounds of (JAX compiled, IPOPT, IPOPT with the "
                        "compiled Hessian), interleaved so that each round meets the same load; medians reported")
    parser.add_argument("--hessian-cache", type=Path, default=None, help="where the compiled Hessian is kept "
                        "(default: the example's cache; it compiles there on the first run)")
    parser.add_argument("--fresh-hessian", action="store_true", help="compile the Hessian anew in a temporary "
                        "directory (the first-run cost)")
    parser.add_argument("--jit", action="store_true", help="also solve with the NLP compiled to C by CasADi's jit "
                        "(minutes of gcc)")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: check that the script runs (the "
                        "compiled-Hessian row then solves a 4-step wall problem, compiled in a temporary directory)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.trials, args.steps, args.repeats, args.fresh_hessian = 1, 1000, 1, True

    with tempfile.TemporaryDirectory() as name:
        directory = Path(name)
        built = build_times(directory)
        print(f"build (order-2 car, {built['module'].N_MOMENTS} moments): import {built['import']:.3f} s, "
              f"step_function {built['step']:.3f} s, propagate_function(20) {built['propagate']:.3f} s, "
              f"total {built['total']:.3f} s (goal < 1 s)")
        ours, theirs, difference = step_speed(built["module"], directory, args.steps, args.trials)
        trajopt = _import(ROOT / "examples" / "casadi_trajopt" / "trajopt.py", "casadi_trajopt_bench")
        car = trajopt.load_model(trajopt.CAR_SPEC, directory)
        cache = directory / "hessian" if args.fresh_hessian else (args.hessian_cache or trajopt.HESSIAN_CACHE)
        steps = 4 if args.smoke else 20
        runs = [CasadiRun(trajopt, car), CasadiRun(trajopt, car, ipopt=trajopt.FAST_BARRIER),
                CasadiRun(trajopt, car, hessian_cache=cache, steps=steps),
                CasadiRun(trajopt, car, hessian_cache=cache, steps=steps, ipopt=trajopt.FAST_BARRIER)]
        jax_run = JaxRun(args.smoke)
        for _ in range(args.repeats):
            jax_run.once()
            for run in runs:
                run.once()
    jax = jax_run.summary()
    print(f"JAX example (penalty + Adam, {jax['iterations']} iterations): first call {jax['first']:.2f} s "
          f"(compiles), compiled {jax['compiled']:.3f} s wall, {jax['compiled_cpu']:.3f} s CPU "
          f"(median of {jax['solves']}); objective {jax['objective']:.6f}, bound {jax['bound']:.12f}")
    for run in runs:
        ipopt = run.summary()
        hessian = ipopt["hessian"]
        if hessian is None:
            how = "exact Hessian in CasADi's SX virtual machine"
        else:
            when = "loaded from the cache, compiled earlier" if hessian.cached else "compiled now"
            how = (f"exact Hessian compiled to C ({when} in {hessian.compile_seconds:.1f} s wall, "
                   f"{' '.join(hessian.compiler)} {hessian.compiler_cpu_seconds:.1f} s CPU)")
        print(f"IPOPT, {ipopt['ipopt']}, {how}: {ipopt['status']} in {ipopt['iterations']} iterations; NLP built in "
              f"{ipopt['build']:.2f} s, solved in {ipopt['solve']:.3f} s wall, {ipopt['cpu']:.3f} s CPU (median of "
              f"{ipopt['solves']}; build + first solve {ipopt['total']:.2f} s)")
        print(f"  objective {ipopt['objective']:.10f} (/ JAX {ipopt['objective'] / jax['objective']:.3f}; goal <= 1), "
              f"bound {ipopt['bound']:.12f} (excess over epsilon {max(ipopt['bound'] - EPSILON, 0.0):.1e}; "
              f"goal <= 1e-8)")
        print(f"  time / JAX compiled: {ipopt['solve'] / jax['compiled']:.3f} wall (goal <= 0.2), "
              f"{ipopt['cpu'] / jax['compiled_cpu']:.3f} CPU; build + first solve / JAX first call "
              f"{ipopt['total'] / jax['first']:.3f}")
    if args.jit:
        compiled = CasadiRun(trajopt, car, jit=True)
        for _ in range(2):
            compiled.once()
        compiled = compiled.summary()
        print(f"IPOPT with jit-compiled NLP functions: built (gcc) in {compiled['build']:.1f} s, solved in "
              f"{compiled['solve']:.3f} s wall, {compiled['cpu']:.3f} s CPU ({compiled['iterations']} iterations); "
              f"solve / JAX compiled = {compiled['solve'] / jax['compiled']:.3f} wall, "
              f"{compiled['cpu'] / jax['compiled_cpu']:.3f} CPU")
    print(f"step in C (gcc -O2, {args.steps} chained steps, min of {args.trials}): treeringc {ours:.1f} ns, "
          f"CasADi Function.generate {theirs:.1f} ns, ratio {theirs / ours:.2f} (goal <= 3); "
          f"largest relative difference {difference:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
