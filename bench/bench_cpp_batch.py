"""C++ table step_batch against one-trajectory propagate, and against another checkout's C++ (issue 29).

    PYTHONPATH=$PWD python bench/bench_cpp_batch.py [--orders 2 4 6] [--baseline /work/main] [--smoke]

For the paper's car (specs/dubins.yaml) with every moment of x, y up to each order (raw coordinates, the
table step forced), the header-only C++ (`double`) is compiled at -O3 -march=native into a program that
times `step_batch` over BATCH trajectories (structure of arrays, 256: a power-of-two stride between the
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

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FLAGS = ["-std=c++17", "-O3", "-march=native"]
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

# Written by a fresh interpreter of the tree being measured (its treeringc first on the path).
RENDER = """import sys
from treeringc import build_system, load_spec_text, render
from treeringc.options import Budget, Options
options = Options(central=False, step_style="table", budget=Budget(max_seconds=900))
path, out = sys.argv[1], sys.argv[2]
system = build_system(load_spec_text(open(path, "rb").read(), path), options)
for generated in render(system, "cpp", options=options):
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
    # cwd: `python -c` puts the working directory first on the path, which from a checkout's root is that checkout
    run([sys.executable, "-c", RENDER, str(spec), str(directory)], env=environment, cwd=directory)
    (directory / "driver.cpp").write_text(DRIVER.format(name=f"car_o{order}", batch=args.batch, steps=args.steps,
                                                        trials=args.trials))
    run([args.cxx, *FLAGS, "-I", str(directory), str(directory / "driver.cpp"), "-o", str(directory / "bench")])
    return directory / "bench"


def figures(executable: Path) -> dict:
    return {key: float(value) for key, value in (line.split() for line in run([str(executable)]).splitlines())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orders", type=int, nargs="+", default=[2, 4, 6])
    parser.add_argument("--batch", type=int, default=BATCH)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=5, help="runs of each program, alternating; medians kept")
    parser.add_argument("--baseline", type=Path, help="another checkout (e.g. /work/main), measured alternately")
    parser.add_argument("--cxx", default=shutil.which("g++") or "g++")
    parser.add_argument("--smoke", action="store_true", help="order 2, 16 trajectories, 2 steps, 1 trial")
    args = parser.parse_args()
    if args.smoke:
        args.orders, args.batch, args.steps, args.trials, args.rounds = [2], 16, 2, 1, 1
    trees = {"this tree": ROOT} if args.baseline is None else {"baseline": args.baseline.resolve(), "this tree": ROOT}
    print(f"C++ table step, {' '.join(FLAGS)}, {args.batch} trajectories, ns per trajectory-step "
          f"(median over {args.rounds} alternating rounds of the best of {args.trials} trials; ratio: median of the rounds' ratios, range)\n")
    print("| car order | tree | table `step_batch` | one-trajectory `propagate` | propagate / step_batch (range) | "
          "batch vs propagate's step |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as scratch:
        for order in args.orders:
            programs = {name: build(tree, order, Path(scratch) / f"{order}_{i}", args)
                        for i, (name, tree) in enumerate(trees.items())}
            runs = {name: [] for name in trees}
            for _ in range(args.rounds):
                for name, program in programs.items():
                    runs[name].append(figures(program))
            medians = {}
            for name, rounds in runs.items():
                ratios = [f["propagate"] / f["batch"] for f in rounds]
                f = medians[name] = {key: statistics.median(r[key] for r in rounds) for key in ("batch", "propagate")}
                print(f"| {order} | {name} | {f['batch']:.1f} | {f['propagate']:.1f} | "
                      f"{statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f}) | "
                      f"{max(r['difference'] for r in rounds):.2g} |", flush=True)
            if args.baseline is not None:
                base, this = medians["baseline"], medians["this tree"]
                print(f"| {order} | baseline / this tree | {base['batch'] / this['batch']:.2f}x | "
                      f"{base['propagate'] / this['propagate']:.2f}x | | |")

if __name__ == "__main__":
    main()
