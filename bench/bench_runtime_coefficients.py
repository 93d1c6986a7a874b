"""Run-time coefficients (issue 24): exactness against Monte Carlo and against the constant-folded spec, and the cost.

    PYTHONPATH=$PWD nice python bench/bench_runtime_coefficients.py [--samples 100000] [--steps 50] [--cc gcc]

In one run it prints, for specs/bicycle.yaml, specs/unicycle_curvature.yaml (driven by the input sequences of
examples/runtime_inputs/) and one small system per disturbance family with a run-time frequency
(`theta: theta + u*w`, `x: x + w*cos(theta + u*w)`, so E[cos(c w)], E[sin(c w)], E[w cos(c w)], ... at c = u,
u varying across zero):
(a) Monte Carlo through `treeringc verify`'s own run (tools/verify.py over tools/simulate.py's paths of the
    un-lifted spec): the worst |z| over every moment of the basis and every derived covariance at every step,
    against the Bonferroni bound for that number of comparisons (family-wise false-alarm rate 1e-3);
(b) the run-time-coefficient system under constant inputs against the same spec with those inputs written in
    as constants (`inputs:` removed, the values under `constants:`), both compiled, in raw and central
    coordinates: the worst difference over every entry and step, relative to that moment's largest |value|
    over the trajectory (as tests/test_runtime_coefficients.py measures it), in Python (numpy), C, C++ and JAX;
(c) the bicycle's C `propagate` per step against the same system compiled frozen (that constant spec), with
    the same compiler and flags: the ratio (goal <= 1.5x) under the constant inputs of (b) (held: propagate
    reuses a step's coefficients when its inputs are bitwise the step before's) and under (a)'s inputs, which
    change every step. Medians over interleaved rounds, and the median of each round's ratio.
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from treeringc import build_system, load_spec_text, render  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from treeringc.tools import verify  # noqa: E402
from treeringc.tools.simulate import Scenario  # noqa: E402
from treeringc.tools.verify_stats import bonferroni_threshold  # noqa: E402

FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CXX_FLAGS = ["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
FORMS = {"central": Options(central=True), "raw": Options(central=False)}
# a difference is relative to the largest |value| of that moment over the trajectory (as in
# tests/test_runtime_coefficients.py): a central moment that passes through 0, or starts at 1e-12 and grows,
# differs in its last digits of the moment's size, not of each entry's

FAMILIES = {
    "normal": "{dist: normal, mean: 0.1, std: 0.3}",
    "laplace": "{dist: laplace, loc: 0.1, scale: 0.2}",
    "uniform": "{dist: uniform, low: -0.2, high: 0.5}",
    "gamma": "{dist: gamma, shape: 2, scale: 0.3}",
    "exponential": "{dist: exponential, rate: 3}",
    "discrete": "{dist: discrete, values: [-0.5, 0.2, 1], probs: [0.3, 0.5, 0.2]}",
}

FAMILY_SPEC = """treeringc: 1
name: freq_{family}
description: A heading whose increment u*w is a {family} disturbance at the run-time frequency u.
inputs: [u]
states:
  theta: theta + u*w
  x: x + w*cos(theta + u*w)
disturbances:
  w: {law}
initial: {{theta: {{dist: normal, mean: 0.2, std: 0.1}}, x: {{dist: normal, mean: 0, std: 0.05}}}}
moments: [cos(theta), sin(theta), x, x^2, x*cos(theta)]
outputs: {{mean: [x], covariance: [x]}}
"""

MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{p}.h"
#include "{f}.h"

#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#define STEPS {steps}
#define TRIALS {trials}

static double traj_p[(STEPS + 1) * NM], traj_f[(STEPS + 1) * NM], u[STEPS * NI + 1], m0[NM];
static const double row[NI] = {{{row}}};
/* inputs that change every step (the unfavourable case: no coefficient can be held) */
static const double u_changing[STEPS * NI] = {{{changing}}};
static double time_p[TRIALS], time_v[TRIALS], time_f[TRIALS], ratio_p[TRIALS], ratio_v[TRIALS];
volatile double sink;

static int by_value(const void *a, const void *b)
{{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}

static double median(double *v)
{{
    qsort(v, TRIALS, sizeof v[0], by_value);
    return TRIALS % 2 ? v[TRIALS / 2] : 0.5 * (v[TRIALS / 2 - 1] + v[TRIALS / 2]);
}}

static double now(void)
{{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);   /* CPU time: a loaded machine preempts the longest section most often */
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}}

int main(void)
{{
    size_t t, k, r, trial;
    double worst = 0.0;
    for (t = 0; t < STEPS; ++t)
        for (k = 0; k < NI; ++k) u[t * NI + k] = row[k];
    {p}_initial_moments_default(m0);
    if ({p}_propagate(m0, STEPS, u, traj_p) != 0) return 1;  /* 1 + a coefficient that is not finite */
    {frozen_call}
    for (k = 0; k < NM; ++k) {{
        double scale = 1e-300, diff;
        for (t = 0; t <= STEPS; ++t) {{
            double size = traj_f[t * NM + k] < 0 ? -traj_f[t * NM + k] : traj_f[t * NM + k];
            if (size > scale) scale = size;
        }}
        for (t = 0; t <= STEPS; ++t) {{
            diff = traj_p[t * NM + k] - traj_f[t * NM + k];
            if (diff < 0) diff = -diff;
            if (diff / scale > worst) worst = diff / scale;
        }}
    }}
    for (trial = 0; trial < TRIALS; ++trial) {{   /* interleaved rounds: held, changing, frozen */
        double start = now(), held, changing;
        for (r = 0; r < {repeats}; ++r) {{
            m0[0] += 1e-300;  /* keep the calls from being hoisted */
            {p}_propagate(m0, STEPS, u, traj_p);
            sink = traj_p[STEPS * NM];
        }}
        held = now();
        for (r = 0; r < {repeats}; ++r) {{
            m0[0] += 1e-300;
            if ({p}_propagate(m0, STEPS, u_changing, traj_p) != 0) return 1;
            sink = traj_p[STEPS * NM];
        }}
        changing = now();
        for (r = 0; r < {repeats}; ++r) {{
            m0[0] += 1e-300;
            {f}_propagate(m0, STEPS, {frozen_u}, traj_f);
            sink = traj_f[STEPS * NM];
        }}
        double end = now();
        time_p[trial] = held - start;
        time_v[trial] = changing - held;
        time_f[trial] = end - changing;
        ratio_p[trial] = time_p[trial] / time_f[trial];
        ratio_v[trial] = time_v[trial] / time_f[trial];
    }}
#ifdef {P}_N_COEFFICIENTS
    printf("coefficients %d\n", (int){P}_N_COEFFICIENTS);
#endif
    printf("moments %d\nfrozen_moments %d\n", (int)NM, (int)FROZEN_N_MOMENTS);
    printf("worst %.3g\nruntime %.3f\nchanging %.3f\nfrozen %.3f\nratio %.4f\nratio_changing %.4f\n", worst,
           median(time_p) / ({repeats} * (double)STEPS), median(time_v) / ({repeats} * (double)STEPS),
           median(time_f) / ({repeats} * (double)STEPS), median(ratio_p), median(ratio_v));
    return 0;
}}
"""


# (b) in C++: both headers in one program (namespaces NAME and frozen), the worst relative difference as in C
CXX_MAIN = r"""
#include <cstdio>
#include "{p}.hpp"
#include "frozen.hpp"

int main()
{{
    constexpr std::size_t NM = {p}::kNumMoments, NI = {p}::kNumInputs, STEPS = {steps};
    static double m0[NM], u[STEPS * (NI ? NI : 1)], traj_p[(STEPS + 1) * NM], traj_f[(STEPS + 1) * NM];
    const double row[] = {{{row}}};
    double worst = 0.0;
    for (std::size_t t = 0; t < STEPS; ++t)
        for (std::size_t k = 0; k < NI; ++k) u[t * NI + k] = row[k];
    {p}::initial_moments_default(m0);
    {runtime_call}
    {frozen_call}
    for (std::size_t k = 0; k < NM; ++k) {{
        double scale = 1e-300;
        for (std::size_t t = 0; t <= STEPS; ++t) {{
            const double size = traj_f[t * NM + k] < 0 ? -traj_f[t * NM + k] : traj_f[t * NM + k];
            if (size > scale) scale = size;
        }}
        for (std::size_t t = 0; t <= STEPS; ++t) {{
            double diff = traj_p[t * NM + k] - traj_f[t * NM + k];
            if (diff < 0) diff = -diff;
            if (diff / scale > worst) worst = diff / scale;
        }}
    }}
    std::printf("worst %.3g\n", worst);
    return 0;
}}
"""


def cxx_difference(runtime, frozen, row, directory: Path, cxx: str, steps: int) -> float:
    """(b) in C++: the run-time system's propagate against the frozen one's, compiled together."""
    work = directory / f"cpp_{runtime.name}_{'central' if runtime.central else 'raw'}"
    work.mkdir()
    for system in (runtime, frozen):
        for generated in render(system, "cpp", options=Options(central=system.central)):
            (work / generated.name).write_text(generated.content)

    def call(name, inputs, header):
        # a propagate with run-time coefficients returns a code (non-zero: one was not finite)
        text = f"{name}::propagate(m0, STEPS, {inputs}, traj_{'f' if name == 'frozen' else 'p'})"
        checked = "\nint propagate(" in (work / header).read_text()
        return f"if ({text} != 0) return 1;" if checked else f"{text};"

    (work / "main.cpp").write_text(CXX_MAIN.format(
        p=runtime.name, steps=steps, row=", ".join(repr(float(v)) for v in row),
        runtime_call=call(runtime.name, "u", f"{runtime.name}.hpp"), frozen_call=call("frozen", "nullptr", "frozen.hpp")))
    binary = work / "bench"
    subprocess.run([cxx, *CXX_FLAGS, "-o", str(binary), "main.cpp"], cwd=work, check=True)
    out = subprocess.run([str(binary)], capture_output=True, text=True, check=True).stdout
    return float(out.split()[1])


def read_csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def cases(steps: int):
    """(name, spec text, input rows for the Monte Carlo, one constant input row) per system."""
    out = []
    for name, csv in (("bicycle", "bicycle_inputs.csv"), ("unicycle_curvature", "unicycle_inputs.csv")):
        rows = read_csv(ROOT / "examples" / "runtime_inputs" / csv)
        rows = np.resize(rows, (steps, rows.shape[1]))       # the file's rows, repeated past its end
        out.append((name, (ROOT / "specs" / f"{name}.yaml").read_text(), rows, rows[0]))
    t = np.arange(steps)
    frequencies = (0.2 + 1.5 * np.sin(0.4 * t))[:, None]    # through 0 and negative: the series and closed forms
    for family, law in FAMILIES.items():
        out.append((f"freq_{family}", FAMILY_SPEC.format(family=family, law=law), frequencies, np.array([0.7])))
    return out


def frozen_text(text: str, row: np.ndarray) -> str:
    """The spec with its inputs written in as constants of the values `row` (and named `frozen`)."""
    document = yaml.safe_load(text)
    constants = dict(document.get("constants") or {})
    constants.update({name: float(value) for name, value in zip(document.pop("inputs"), row)})
    document["constants"] = constants
    document["name"] = "frozen"
    return yaml.safe_dump(document, sort_keys=False)


def load_python(system, language: str, directory: Path, tag: str):
    (generated,) = render(system, language, options=Options(central=system.central))
    path = directory / f"{tag}_{generated.name}"
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def relative(a, b) -> float:
    """max |a - b| / (the largest |b| of its column): rows are steps, columns moments."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b).max(axis=0), 1e-300)))


def monte_carlo(name: str, text: str, rows: np.ndarray, samples: int, seed: int) -> str:
    spec = load_spec_text(text.encode(), f"{name}.yaml")
    system = build_system(spec, FORMS["central"])
    report = verify.run(spec, system, Scenario(steps=rows.shape[0], inputs=rows), samples, seed)
    zs = [np.abs(report.z).ravel()] + ([np.abs(report.derived.z).ravel()] if report.derived is not None else [])
    every = np.concatenate(zs)
    bound = bonferroni_threshold(every.size)
    worst = float(every.max())
    verdict = "ok" if worst <= bound else "FAIL"
    return (f"{name:20s} {system.n_moments:3d} moments x {rows.shape[0] + 1} steps: {every.size:5d} comparisons, "
            f"worst |z| {worst:5.2f}, Bonferroni bound {bound:.2f}: {verdict}")


def c_figures(runtime, frozen, row, changing: np.ndarray, directory: Path, cc: str, steps: int, trials: int,
              repeats: int) -> dict:
    """(b)'s C difference and (c)'s times: medians over interleaved rounds of the run-time system under the
    constant inputs `row` (held: propagate computes the coefficients once), under `changing` (a new row every
    step: computed every step) and of the frozen system, and the medians of each round's two ratios."""
    assert np.all(np.any(changing[1:] != changing[:-1], axis=1)), "the changing inputs must change every step"
    work = directory / f"c_{runtime.name}_{'central' if runtime.central else 'raw'}"
    work.mkdir()
    for system in (runtime, frozen):
        for generated in render(system, "c", options=Options(central=system.central)):
            (work / generated.name).write_text(generated.content)
    # the frozen system has no run-time coefficient that can fail, so its propagate may return void
    checked = "int frozen_propagate" in (work / "frozen.h").read_text()
    frozen_call = ("if (frozen_propagate(m0, STEPS, NULL, traj_f) != 0) return 1;" if checked
                   else "frozen_propagate(m0, STEPS, NULL, traj_f);")
    (work / "main.c").write_text(MAIN.format(
        p=runtime.name, P=runtime.name.upper(), f=frozen.name, steps=steps, trials=trials, repeats=repeats,
        row=", ".join(repr(float(v)) for v in row), frozen_u="NULL", frozen_call=frozen_call,
        changing=", ".join(repr(float(v)) for v in changing[:steps].ravel())))
    binary = work / "bench"
    subprocess.run([cc, *FLAGS, "-o", str(binary), "main.c", f"{runtime.name}.c", "frozen.c", "-lm"],
                   cwd=work, check=True)
    out = subprocess.run([str(binary)], capture_output=True, text=True, check=True).stdout
    return {key: float(value) for key, value in (line.split() for line in out.splitlines())}


def jax_difference(jax, runtime, frozen, row, directory: Path, steps: int) -> float:
    modules = [load_python(system, "jax", directory, f"jax_{'c' if system.central else 'r'}")
               for system in (runtime, frozen)]
    m0 = modules[0].initial_moments()
    u = jax.numpy.asarray(np.tile(row, (steps, 1)))
    return relative(modules[0].propagate(m0, steps, u), modules[1].propagate(m0, steps, None))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000, help="Monte Carlo paths per system")
    parser.add_argument("--steps", type=int, default=50, help="horizon of every check")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--cxx", default="g++", help="the C++ compiler of (b) (skipped when it is missing)")
    parser.add_argument("--trials", type=int, default=201,
                        help="interleaved timing rounds (their medians are printed)")
    parser.add_argument("--repeats", type=int, default=20, help="propagate calls per timing trial")
    parser.add_argument("--systems", nargs="+", help="only these (bicycle, unicycle_curvature, freq_FAMILY)")
    parser.add_argument("--no-jax", action="store_true", help="skip the JAX equality")
    parser.add_argument("--no-monte-carlo", action="store_true", help="skip (a)")
    parser.add_argument("--forms", nargs="+", choices=sorted(FORMS), default=list(FORMS), help="coordinates")
    parser.add_argument("--max-seconds", type=float, default=600.0,
                        help="compile budget per system (the central bicycle takes over a minute on a loaded machine)")
    parser.add_argument("--smoke", action="store_true", help="two systems, tiny sizes: only checks that it runs")
    args = parser.parse_args(argv)
    if args.smoke:
        args.samples, args.steps, args.trials, args.repeats = 500, 3, 1, 2
        args.systems = ["unicycle_curvature", "freq_uniform"]
    for form, options in FORMS.items():
        FORMS[form] = replace(options, budget=Budget(max_seconds=args.max_seconds))
    cc = shutil.which(args.cc)
    if cc is None:
        sys.exit(f"bench_runtime_coefficients: no compiler {args.cc!r}")
    cxx = shutil.which(args.cxx)
    jax = None
    if not args.no_jax and importlib.util.find_spec("jax") is not None:
        os.environ.setdefault("JAX_PLATFORMS", "cpu")
        import jax
        jax.config.update("jax_enable_x64", True)
    chosen = [case for case in cases(args.steps) if not args.systems or case[0] in args.systems]

    print("(a) skipped (--no-monte-carlo)" if args.no_monte_carlo else
          f"(a) Monte Carlo, {args.samples} paths, seed {args.seed}, central coordinates, every basis moment and "
          f"derived covariance at every step t = 0..{args.steps}:")
    started = time.perf_counter()
    failures = 0
    for name, text, rows, _ in ([] if args.no_monte_carlo else chosen):
        line = monte_carlo(name, text, rows, args.samples, args.seed)
        failures += line.endswith("FAIL")
        print("  " + line, flush=True)
    print(f"  ({time.perf_counter() - started:.0f} s)")

    print(f"(b) run-time coefficients under constant inputs against the inputs written in as constants, "
          f"{args.steps} steps, worst |a - b| / max over the steps of |b| over every moment and step "
          f"(goal <= 1e-12):")
    print(f"  {'system':20s} {'form':8s} {'python':>9s} {'C':>9s} {'C++':>9s} {'JAX':>9s}")
    timing = {}
    worst_difference = 0.0
    with tempfile.TemporaryDirectory() as directory:
        work = Path(directory)
        for name, text, rows, row in chosen:
            frozen_spec = load_spec_text(frozen_text(text, row).encode(), "frozen.yaml")
            spec = load_spec_text(text.encode(), f"{name}.yaml")
            for form in args.forms:
                options = FORMS[form]
                runtime, frozen = build_system(spec, options), build_system(frozen_spec, options)
                py = [load_python(system, "python", work, f"py_{form}") for system in (runtime, frozen)]
                m0 = py[0].initial_moments()
                python = relative(py[0].propagate(m0, args.steps, np.tile(row, (args.steps, 1))),
                                  py[1].propagate(m0, args.steps))
                figures = c_figures(runtime, frozen, row, rows, work, cc, args.steps, args.trials, args.repeats)
                timing[(name, form)] = figures
                jx = jax_difference(jax, runtime, frozen, row, work, args.steps) if jax is not None else math.nan
                cpp = cxx_difference(runtime, frozen, row, work, cxx, args.steps) if cxx is not None else math.nan
                worst_difference = max(worst_difference, python, figures["worst"], 0.0 if jax is None else jx,
                                       0.0 if cxx is None else cpp)
                print(f"  {name:20s} {form:8s} {python:9.2g} {figures['worst']:9.2g} "
                      f"{'skipped' if cxx is None else format(cpp, '.2g'):>9s} "
                      f"{'skipped' if jax is None else format(jx, '.2g'):>9s}", flush=True)
    print(f"  worst over all: {worst_difference:.2g} ({'ok' if worst_difference <= 1e-12 else 'FAIL'})")

    load = " ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"(c) C propagate per step, {args.cc} {' '.join(FLAGS[:2])}, run-time coefficients against frozen, "
          f"medians over {args.trials} interleaved rounds (load average {load}: absolute times are noisy, the "
          f"ratios less so); held = the constant inputs of (b) (the issue's like-for-like case: propagate "
          f"computes the coefficients once and holds them), changing = (a)'s inputs, a new row every step:")
    for (name, form), figures in timing.items():
        goal = " (goal <= 1.5x)" if name == "bicycle" else ""
        print(f"  {name:20s} {form:8s} frozen {figures['frozen']:8.1f} ns/step; held {figures['runtime']:8.1f} "
              f"ns/step, ratio {figures['ratio']:5.2f}x{goal}; changing {figures['changing']:8.1f} ns/step, "
              f"ratio {figures['ratio_changing']:5.2f}x; {figures['moments']:.0f} moments against "
              f"{figures['frozen_moments']:.0f} frozen, {figures.get('coefficients', 0):.0f} run-time coefficients")
    return 1 if failures or worst_difference > 1e-12 else 0


if __name__ == "__main__":
    sys.exit(main())
