"""The table step's step_batch and one-trajectory propagate of this tree against another checkout's, C and C++
(issue 29: step_batch reading the step's own tables must not be slower than with its own copies).

    PYTHONPATH=$PWD python bench/bench_batch_baseline.py --baseline /work/main [--orders 4 6] \
        [--system car8central.pkl] [--lang c cpp] [--smoke]

Each case (the paper's car, specs/dubins.yaml, with every moment of x, y up to each order, raw; or a pickled
MomentSystem, bench/pickle_system.py, in its own coordinates) is rendered with the table step by a fresh
interpreter of each tree, compiled at `-O3 -march=native` into a program that times `step_batch` over BATCH
trajectories (structure of arrays; 256: a power-of-two stride between the columns) and `propagate` of one
trajectory, one step each from the same moments, per trajectory-step, the best of TRIALS; the two trees'
programs run ROUNDS times alternately (a busy machine slows both alike). Prints the load average, the medians,
baseline / this tree (> 1: this tree faster), propagate / step_batch, and whether the two trees' step_batch
and propagate outputs are equal bit for bit.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from c_clock import clock_head  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FLAGS = {"c": ["-std=c99", "-O3", "-march=native"], "cpp": ["-std=c++17", "-O3", "-march=native"]}
BATCH = 256

# The same program in both languages: `api` spells the system's functions.
DRIVER = clock_head(for_format=True) + r"""#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "{header}"
#define N {batch}
#define TRIALS {trials}

int main(void)
{{
    const size_t nm = {n_moments}, ni = {n_inputs};
    double *a = (double *)malloc(nm * N * sizeof(double)), *b = (double *)malloc(nm * N * sizeof(double));
    double *u = (double *)calloc(ni * N + 1, sizeof(double)), *m0 = (double *)malloc(nm * sizeof(double));
    double *traj = (double *)malloc(2 * nm * sizeof(double));
    double batch = 1e30, single = 1e30, t0;
    size_t j, k, trial;
    FILE *out;
    for (k = 0; k < nm; ++k) {{
        for (j = 0; j < N; ++j) a[k * N + j] = 0.05 + 0.01 * (double)((k * 7 + j * 3) % 13);
    }}
    for (k = 0; k < ni * N; ++k) u[k] = 0.01 * (double)(k % 5);
    for (trial = 0; trial < TRIALS; ++trial) {{
        t0 = now();
        (void){step_batch}(N, a, u, b);
        if (now() - t0 < batch) batch = now() - t0;
        t0 = now();
        for (j = 0; j < N; ++j) {{
            for (k = 0; k < nm; ++k) m0[k] = a[k * N + j];
            (void){propagate}(m0, 1, u, traj);
        }}
        if (now() - t0 < single) single = now() - t0;
    }}
    out = fopen("out.bin", "wb");
    fwrite(b, sizeof(double), nm * N, out);
    fwrite(traj, sizeof(double), 2 * nm, out);
    fclose(out);
    printf("batch %.6g\npropagate %.6g\n", batch * 1e9 / N, single * 1e9 / N);
    return 0;
}}
"""

# Written by a fresh interpreter of the tree being measured (its treeringc first on the path).
RENDER = """import pickle, re, sys
sys.setrecursionlimit(100000)
from treeringc import build_system, load_spec_text, render
from treeringc.options import Budget, Options
case, language, out, specs = sys.argv[1:5]
if case.endswith(".pkl"):
    system = pickle.load(open(case, "rb"))
    options = Options(central=system.central, step_style="table")
else:
    text = open(specs + "/dubins.yaml").read()
    text = re.sub(r"^moments:.*$", "moments: [{order: %s, of: [x, y]}]" % case, text, flags=re.M)
    text = re.sub(r"^name: .*$", "name: car_o" + case, text, flags=re.M)
    options = Options(central=False, step_style="table", budget=Budget(max_seconds=900))
    system = build_system(load_spec_text(text.encode(), "car.yaml"), options)
for generated in render(system, language, options=options):
    open(out + "/" + generated.name, "w").write(generated.content)
print(system.name, system.n_moments, len(system.inputs))
"""


def run(command, **kwargs) -> str:
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(map(str, command))}\n{result.stdout}{result.stderr}")
    return result.stdout


def build(tree: Path, case: str, language: str, directory: Path, args) -> tuple:
    """The timing program of `case` with `tree`'s `language`, and the case's number of moments."""
    directory.mkdir(parents=True, exist_ok=True)
    environment = dict(os.environ, PYTHONPATH=str(tree) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    name, n_moments, n_inputs = run([sys.executable, "-c", RENDER, case, language, str(directory),
                                     str(ROOT / "specs")], env=environment, cwd=directory).split()
    if language == "c":
        header, api, compiler, source = f"{name}.h", f"{name}_", args.cc, [directory / "driver.c", directory / f"{name}.c"]
    else:
        header, api, compiler, source = f"{name}.hpp", f"{name}::", args.cxx, [directory / "driver.cpp"]
    source[0].write_text(DRIVER.format(header=header, batch=args.batch, trials=args.trials, n_moments=n_moments,
                                       n_inputs=n_inputs, step_batch=api + "step_batch",
                                       propagate=api + "propagate"))
    run([compiler, *FLAGS[language], "-I", str(directory), *map(str, source), "-o", str(directory / "bench"), "-lm"])
    return directory / "bench", int(n_moments)


def figures(executable: Path) -> dict:
    text = run([str(executable)], cwd=executable.parent)
    return {key: float(value) for key, value in (line.split() for line in text.splitlines())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="another checkout (e.g. /work/main)")
    parser.add_argument("--orders", type=int, nargs="*", default=[4, 6], help="raw cars of these orders")
    parser.add_argument("--system", nargs="*", default=[], metavar="PICKLE", help="pickled MomentSystems")
    parser.add_argument("--lang", nargs="+", default=["c", "cpp"], choices=["c", "cpp"])
    parser.add_argument("--batch", type=int, default=BATCH)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=5, help="runs of each program, alternating; medians kept")
    parser.add_argument("--cc", default=shutil.which("gcc") or "gcc")
    parser.add_argument("--cxx", default=shutil.which("g++") or "g++")
    parser.add_argument("--smoke", action="store_true", help="order 2, 16 trajectories, 1 trial, 1 round")
    args = parser.parse_args()
    if args.smoke:
        args.orders, args.system, args.batch, args.trials, args.rounds = [2], [], 16, 1, 1
    trees = {"baseline": args.baseline.resolve(), "this tree": ROOT}
    print(f"table step, {args.batch} trajectories, -O3 -march=native, ns per trajectory-step (median over "
          f"{args.rounds} alternating rounds of the best of {args.trials} trials); load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| case | moments | language | baseline step_batch | this tree | baseline / this tree | "
          "propagate / step_batch (this tree) | outputs bit for bit |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as scratch:
        for case in [str(order) for order in args.orders] + [str(Path(p).resolve()) for p in args.system]:
            for language in args.lang:
                built = {name: build(tree, case, language, Path(scratch) / f"{Path(case).stem}_{language}_{i}", args)
                         for i, (name, tree) in enumerate(trees.items())}
                runs = {name: [] for name in trees}
                for _ in range(args.rounds):
                    for name, (program, _) in built.items():
                        runs[name].append(figures(program))
                median = {name: {key: statistics.median(r[key] for r in rounds) for key in ("batch", "propagate")}
                          for name, rounds in runs.items()}
                same = len({(program.parent / "out.bin").read_bytes() for program, _ in built.values()}) == 1
                base, this = median["baseline"], median["this tree"]
                label = f"car order {case}" if case.isdigit() else Path(case).stem
                print(f"| {label} | {built['this tree'][1]} | {language} | {base['batch']:.1f} | {this['batch']:.1f} | "
                      f"{base['batch'] / this['batch']:.2f}x | {this['propagate'] / this['batch']:.2f}x | "
                      f"{'yes' if same else 'NO'} |", flush=True)
    print(f"\nload average at the end {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
