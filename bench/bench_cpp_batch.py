"""C++ table step_batch against one-trajectory propagate, and against another checkout's C++ (issue 29).

    PYTHONPATH=$PWD python bench/bench_cpp_batch.py [--orders 2 4 6] [--batch 256 1000] [--baseline /work/main]
        [--language c] [--flags=-O2] [--smoke]

For the paper's car (specs/dubins.yaml) with every moment of x, y up to each order (raw coordinates, the
table step forced), the header-only C++ (`double`; or with --language c the C source) is compiled at
-O3 -march=native (--flags) into a program that times `step_batch` over BATCH trajectories (structure of arrays, 256: a power-of-two stride between the
columns, the hard case for the cache) and `propagate` of one trajectory, per trajectory-step, minimum over
its trials; each program runs ROUNDS times, this tree's and the baseline's alternately (a busy machine slows
both alike). Prints the medians over the rounds of ns per trajectory-step, propagate / step_batch (the median
of each round's ratio, and their range; >= 1.0: the goal of bench_batch.py's C table, now the C++ one's) and, with --baseline, baseline / this tree per figure. The first trajectory of a
batch is checked against propagate's step (relative difference printed: 0 when bit for bit).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from c_clock import clock_head  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FLAGS = "-O3 -march=native"
BATCH = 256

DRIVER = r"""#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>
#include "{name}.hpp"

namespace P = {name};
constexpr std::size_t NM = P::kNumMoments, N = {batch}, STEPS = {steps}, TRIALS = {trials};

static double now()
{{
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}}

static void start(std::vector<double> &soa)
{{
    double x0[P::kNumStates], m[NM];
    for (std::size_t j = 0; j < N; ++j) {{
        for (std::size_t i = 0; i < P::kNumStates; ++i) x0[i] = 0.1 + 0.01 * double((j * 7 + i) % 13);
        P::initial_moments(x0, m);
        for (std::size_t k = 0; k < NM; ++k) soa[k * N + j] = m[k];
    }}
}}

int main()
{{
    std::vector<double> a(NM * N), b(NM * N), traj(NM * (STEPS + 1)), m0(NM);
    double batch = 1e30, single = 1e30, worst = 0.0;
    start(a);
    P::step_batch(N, a.data(), nullptr, b.data());
    for (std::size_t k = 0; k < NM; ++k) m0[k] = a[k * N];
    P::propagate(m0.data(), 1, nullptr, traj.data());
    for (std::size_t k = 0; k < NM; ++k) {{
        const double x = b[k * N], y = traj[NM + k];
        worst = std::fmax(worst, std::fabs(x - y) / std::fmax(std::fabs(y), 1.0));
    }}
    for (std::size_t trial = 0; trial < TRIALS; ++trial) {{
        start(a);
        double t0 = now();
        for (std::size_t s = 0; s < STEPS; s += 2) {{
            P::step_batch(N, a.data(), nullptr, b.data());
            P::step_batch(N, b.data(), nullptr, a.data());
        }}
        batch = std::fmin(batch, (now() - t0) / double(STEPS * N));
        start(a);
        t0 = now();
        for (std::size_t j = 0; j < N; ++j) {{
            for (std::size_t k = 0; k < NM; ++k) m0[k] = a[k * N + j];
            P::propagate(m0.data(), STEPS, nullptr, traj.data());
            a[j] = traj[STEPS * NM];
        }}
        single = std::fmin(single, (now() - t0) / double(STEPS * N));
    }}
    std::printf("batch %.6g\npropagate %.6g\ndifference %.3g\nsink %g\n", batch * 1e9, single * 1e9, worst, a[0]);
    return 0;
}}
"""

# The same program in C (`--language c`): the arrays from malloc in the order of the C++ vectors.
C_DRIVER = clock_head(for_format=True) + r"""#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NM {P}_N_MOMENTS
#define N {batch}
#define STEPS {steps}
#define TRIALS {trials}

static void start(double *soa)
{{
    double x0[{P}_N_STATES], m[NM];
    size_t i, j, k;
    for (j = 0; j < N; ++j) {{
        for (i = 0; i < {P}_N_STATES; ++i) x0[i] = 0.1 + 0.01 * (double)((j * 7 + i) % 13);
        {name}_initial_moments(x0, m);
        for (k = 0; k < NM; ++k) soa[k * N + j] = m[k];
    }}
}}

int main(void)
{{
    double *a = malloc(sizeof(double) * NM * N), *b = malloc(sizeof(double) * NM * N);
    double *traj = malloc(sizeof(double) * NM * (STEPS + 1)), *m0 = malloc(sizeof(double) * NM);
    double batch = 1e30, single = 1e30, worst = 0.0, t0;
    size_t trial, s, j, k;
    if (!a || !b || !traj || !m0) return 2;
    start(a);
    {name}_step_batch(N, a, NULL, b);
    for (k = 0; k < NM; ++k) m0[k] = a[k * N];
    {name}_propagate(m0, 1, NULL, traj);
    for (k = 0; k < NM; ++k) worst = fmax(worst, fabs(b[k * N] - traj[NM + k]) / fmax(fabs(traj[NM + k]), 1.0));
    for (trial = 0; trial < TRIALS; ++trial) {{
        start(a);
        t0 = now();
        for (s = 0; s < STEPS; s += 2) {{
            {name}_step_batch(N, a, NULL, b);
            {name}_step_batch(N, b, NULL, a);
        }}
        batch = fmin(batch, (now() - t0) / (double)(STEPS * N));
        start(a);
        t0 = now();
        for (j = 0; j < N; ++j) {{
            for (k = 0; k < NM; ++k) m0[k] = a[k * N + j];
            {name}_propagate(m0, STEPS, NULL, traj);
            a[j] = traj[STEPS * NM];
        }}
        single = fmin(single, (now() - t0) / (double)(STEPS * N));
    }}
    printf("batch %.6g\npropagate %.6g\ndifference %.3g\nsink %g\n", batch * 1e9, single * 1e9, worst, a[0]);
    free(a); free(b); free(traj); free(m0);
    return 0;
}}
"""

# Written by a fresh interpreter of the tree being measured (its treeringc first on the path).
RENDER = """import sys
import treeringc
from treeringc import build_system, load_spec_text, render
print(treeringc.__file__)
from treeringc.options import Budget, Options
options = Options(central=False, step_style="table", budget=Budget(max_seconds=900))
path, out, language = sys.argv[1], sys.argv[2], sys.argv[3]
system = build_system(load_spec_text(open(path, "rb").read(), path), options)
for generated in render(system, language, options=options):
    open(out + "/" + generated.name, "w").write(generated.content)
"""


def car(order: int) -> str:
    text = (ROOT / "specs" / "dubins.yaml").read_text()
    text = re.sub(r"^moments:.*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)
    return re.sub(r"^name: .*$", f"name: car_o{order}", text, flags=re.M)


def run(command, **kwargs) -> str:
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(map(str, command))}\n{result.stdout}{result.stderr}")
    return result.stdout


def build(tree: Path, order: int, directory: Path, args) -> Path:
    """The timing program of the car at `order` with `tree`'s C++."""
    directory.mkdir(parents=True, exist_ok=True)
    spec = directory / f"car_o{order}.yaml"
    spec.write_text(car(order))
    environment = dict(os.environ, PYTHONPATH=str(tree) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    # run in the program's directory: `python -c` puts the working directory first on sys.path, so from a tree's
    # root the baseline would be rendered by that tree's treeringc instead of its own
    rendered_by = Path(run([sys.executable, "-c", RENDER, str(spec), str(directory), args.language],
                           env=environment, cwd=directory).strip()).resolve()
    if not rendered_by.is_relative_to(tree.resolve()):
        raise SystemExit(f"{tree}'s program would be rendered by {rendered_by}")
    name, sizes = f"car_o{order}", dict(batch=args.batch, steps=args.steps, trials=args.trials)
    if args.language == "c":
        (directory / "driver.c").write_text(C_DRIVER.format(name=name, P=name.upper(), **sizes))
        sources, compiler = [directory / "driver.c", directory / f"{name}.c"], [args.cc, "-std=c99"]
    else:
        (directory / "driver.cpp").write_text(DRIVER.format(name=name, **sizes))
        sources, compiler = [directory / "driver.cpp"], [args.cxx, "-std=c++17"]
    run([*compiler, *args.flags.split(), "-I", str(directory), *map(str, sources), "-o", str(directory / "bench"),
         "-lm"])
    return directory / "bench"


def figures(executable: Path) -> dict:
    return {key: float(value) for key, value in (line.split() for line in run([str(executable)]).splitlines())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orders", type=int, nargs="+", default=[2, 4, 6])
    parser.add_argument("--batch", type=int, nargs="+", default=[BATCH], help="trajectory counts, each its own row")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=5, help="runs of each program, alternating; medians kept")
    parser.add_argument("--baseline", type=Path, help="another checkout (e.g. /work/main), measured alternately")
    parser.add_argument("--cxx", default=shutil.which("g++") or "g++")
    parser.add_argument("--cc", default=shutil.which("gcc") or "gcc")
    parser.add_argument("--language", choices=("cpp", "c"), default="cpp",
                        help="the header-only C++ (default) or the C source (-std=c99)")
    parser.add_argument("--flags", default=FLAGS, help=f"optimisation flags (default: {FLAGS}; write --flags=-O2)")
    parser.add_argument("--smoke", action="store_true", help="order 2, 16 trajectories, 2 steps, 1 trial")
    args = parser.parse_args()
    if args.smoke:
        args.orders, args.batch, args.steps, args.trials, args.rounds = [2], [16], 2, 1, 1
    trees = {"this tree": ROOT} if args.baseline is None else {"baseline": args.baseline.resolve(), "this tree": ROOT}
    language = "C -std=c99" if args.language == "c" else "C++ -std=c++17"
    print(f"{language} table step, {args.flags}, ns per trajectory-step (median over {args.rounds} alternating "
          f"rounds of the best of {args.trials} trials; ratio: median of the rounds' ratios, range)\n")
    print("| car order | trajectories | tree | table `step_batch` | one-trajectory `propagate` | "
          "propagate / step_batch (range) | batch vs propagate's step |")
    print("|---|---|---|---|---|---|---|")
    batches = args.batch
    with tempfile.TemporaryDirectory() as scratch:
        for order in args.orders:
            for batch in batches:
                args.batch = batch
                programs = {name: build(tree, order, Path(scratch) / f"{order}_{batch}_{i}", args)
                            for i, (name, tree) in enumerate(trees.items())}
                runs = {name: [] for name in trees}
                for _ in range(args.rounds):
                    for name, program in programs.items():
                        runs[name].append(figures(program))
                medians = {}
                for name, rounds in runs.items():
                    ratios = [f["propagate"] / f["batch"] for f in rounds]
                    f = medians[name] = {key: statistics.median(r[key] for r in rounds)
                                         for key in ("batch", "propagate")}
                    print(f"| {order} | {batch} | {name} | {f['batch']:.1f} | {f['propagate']:.1f} | "
                          f"{statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f}) | "
                          f"{max(r['difference'] for r in rounds):.2g} |", flush=True)
                if args.baseline is not None:
                    base, this = medians["baseline"], medians["this tree"]
                    print(f"| {order} | {batch} | baseline / this tree | {base['batch'] / this['batch']:.2f}x | "
                          f"{base['propagate'] / this['propagate']:.2f}x | | |")


if __name__ == "__main__":
    main()
