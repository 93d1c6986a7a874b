"""Compile time of the generated C for large bases, split into chunk functions or not (issue 7), and what the
split costs at run time.

    PYTHONPATH=$PWD python bench/bench_c_compile.py [--orders 4 6] [--chunk-sizes 0 32 64] [--cc gcc]
                                                    [--runtime-orders 2 4]

The spec is the paper's car (specs/dubins.yaml) with every moment of x, y up to the given order. Chunk size 0
means one step function (what the C backend emits up to c_family.SPLIT_ABOVE moments, and for every size
before splitting existed); a positive chunk size forces the split into chunks of that many updates, whatever
the size of the basis. For each order and chunk size it prints the compiler's wall and CPU time and peak memory for
`-std=c99 -O2 -Wall -Wextra -Werror -pedantic -c` (one run: `/usr/bin/time -v` when present, else the
children's rusage), then, for the runtime orders, ns per step of `propagate` (100 steps, -O2) and ns per
trajectory-step of `step_batch` (1000 trajectories, -O3 -march=native -fopenmp-simd), minimum over trials,
and the largest difference between the split and unsplit results (0 expected: the same arithmetic).
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec
from treeringc.options import Options

from treeringc import render  # noqa: E402
from treeringc.backends.shared import c_family  # noqa: E402
from c_clock import clock_head  # noqa: E402

RAW = Options(central=False)     # the README's figures of this script are of raw moments

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
SINGLE_FLAGS = ["-O2"]
BATCH_FLAGS = ["-O3", "-march=native", "-fopenmp-simd"]

MAIN = clock_head(for_format=True) + r"""#include <stdio.h>
#include <string.h>
#include "{name}.h"

#define NM {P}_N_MOMENTS
#define STEPS 100
#define BATCH 1000
#define TRIALS 15

static double traj[(STEPS + 1) * NM], start[NM * BATCH], soa[NM * BATCH];
volatile double sink;

int main(void)
{{
    double x0[{P}_N_STATES] = {{ {x0} }}, m0[NM], best_single = 1e30, best_batch = 1e30, t0, t;
    size_t j, k;
    long rep, reps = {reps};
    int trial;
    {name}_initial_moments(x0, m0);
    for (j = 0; j < BATCH; ++j) {{
        double shifted[{P}_N_STATES], m[NM];
        for (k = 0; k < {P}_N_STATES; ++k) shifted[k] = x0[k] + 1e-3 * (double)j;
        {name}_initial_moments(shifted, m);
        for (k = 0; k < NM; ++k) start[k * BATCH + j] = m[k];
    }}
    for (trial = 0; trial < TRIALS; ++trial) {{
        t0 = now();
        for (rep = 0; rep < reps; ++rep) {{ {name}_propagate(m0, STEPS, NULL, traj); sink = traj[STEPS * NM]; }}
        t = (now() - t0) / (double)(reps * STEPS);
        if (t < best_single) best_single = t;
        memcpy(soa, start, sizeof soa);
        t0 = now();
        for (rep = 0; rep < 10; ++rep) {name}_step_batch(BATCH, soa, NULL, soa);
        t = (now() - t0) / (10.0 * BATCH);
        if (t < best_batch) best_batch = t;
    }}
    printf("single_ns %.4g\nbatch_ns %.4g\n", best_single * 1e9, best_batch * 1e9);
    for (k = 0; k < NM; ++k) printf("final %.17g\n", traj[STEPS * NM + k]);
    for (k = 0; k < NM; ++k) printf("batch %.17g\n", soa[k * BATCH + BATCH - 1]);
    return 0;
}}
"""


def car_spec(order: int, directory: Path) -> Path:
    text = (ROOT / "specs" / "dubins.yaml").read_text()
    text = re.sub(r"^name: dubins$", f"name: dubins{order}", text, flags=re.M)
    text = re.sub(r"^moments: .*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)
    path = directory / f"dubins{order}.yaml"
    path.write_text(text)
    return path


def generate(spec_path: Path, chunk_size: int, directory: Path):
    directory.mkdir(parents=True, exist_ok=True)
    saved = c_family.SPLIT_ABOVE, c_family.CHUNK_SIZE
    if chunk_size > 0:
        c_family.SPLIT_ABOVE, c_family.CHUNK_SIZE = 0, chunk_size   # split whatever the size
    else:
        c_family.SPLIT_ABOVE = 1 << 30                               # never split
    try:
        system = build_system(load_spec(str(spec_path)), RAW)
        for generated in render(system, "c"):
            (directory / generated.name).write_text(generated.content)
    finally:
        c_family.SPLIT_ABOVE, c_family.CHUNK_SIZE = saved
    return system


def run(command):
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(map(str, command))}\n{result.stdout}{result.stderr}")
    return result


def compile_cost(cc: str, source: Path) -> dict:
    """Wall and CPU seconds and peak resident memory (MiB) of one compilation to an object file."""
    command = [cc, *STRICT, *SINGLE_FLAGS, "-c", str(source), "-o", os.devnull]
    timer = Path("/usr/bin/time").exists()
    before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    result = run(["/usr/bin/time", "-v", *command] if timer else command)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    if timer:
        peak_kib = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", result.stderr).group(1))
    else:   # the largest child so far: right when the compilations run from small to large
        peak_kib = after.ru_maxrss
    return {"wall": wall, "cpu": cpu, "peak_mib": peak_kib / 1024}


def build_runtime(cc: str, system, directory: Path) -> dict:
    x0 = ", ".join("0.1" for _ in system.declared_states)
    reps = max(1, 200000 // (100 * system.n_moments))
    (directory / "main.c").write_text(MAIN.format(name=system.name, P=system.name.upper(), x0=x0, reps=reps))
    executables = {}
    for tag, flags in (("single", SINGLE_FLAGS), ("batch", BATCH_FLAGS)):
        executables[tag] = directory / f"main_{tag}"
        run([cc, *STRICT, *flags, "-I", str(directory), str(directory / f"{system.name}.c"),
             str(directory / "main.c"), "-o", str(executables[tag]), "-lm"])
    return executables


def runtime(executables: dict) -> dict:
    out = {}
    for tag, executable in executables.items():
        values = {"final": [], "batch": []}
        for line in run([str(executable)]).stdout.splitlines():
            key, value = line.split()
            if key in values:
                values[key].append(float(value))
            elif key == f"{tag}_ns":
                out[key] = float(value)
        out[f"{tag}_values"] = values["final"] if tag == "single" else values["batch"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--orders", type=int, nargs="*", default=[4, 6])
    parser.add_argument("--chunk-sizes", type=int, nargs="+", default=[0, c_family.CHUNK_SIZE])
    parser.add_argument("--runtime-orders", type=int, nargs="*", default=[2, 4])
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--rounds", type=int, default=5, help="runs of each timing executable, round robin")
    args = parser.parse_args()
    cc = shutil.which(args.cc) or sys.exit(f"{args.cc} not found")
    print(f"compiler: {run([cc, '--version']).stdout.splitlines()[0]}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for order in args.orders:
            spec = car_spec(order, work)
            for size in args.chunk_sizes:
                system = generate(spec, size, work / f"c{order}_{size}")
                cost = compile_cost(cc, work / f"c{order}_{size}" / f"{system.name}.c")
                print(f"order {order} ({system.n_moments} moments), chunk size {size or 'none'}: gcc -O2 "
                      f"{cost['wall']:.1f} s wall, {cost['cpu']:.1f} s CPU, {cost['peak_mib']:.0f} MiB peak",
                      flush=True)
        for order in args.runtime_orders:
            spec = car_spec(order, work)
            builds = []
            for size in args.chunk_sizes:
                system = generate(spec, size, work / f"r{order}_{size}")
                builds.append((size, system, build_runtime(cc, system, work / f"r{order}_{size}")))
            best = {}
            for _ in range(args.rounds):   # round robin, so that a busy machine slows every variant alike
                for size, _, executables in builds:
                    result = runtime(executables)
                    previous = best.setdefault(size, result)
                    for key in ("single_ns", "batch_ns"):
                        previous[key] = min(previous[key], result[key])
            reference = best[args.chunk_sizes[0]]["single_values"] + best[args.chunk_sizes[0]]["batch_values"]
            for size, system, _ in builds:
                result = best[size]
                values = result["single_values"] + result["batch_values"]
                difference = max(abs(a - b) / max(abs(b), 1e-300) for a, b in zip(values, reference))
                print(f"order {order} ({system.n_moments} moments), chunk size {size or 'none'}"
                      f": propagate {result['single_ns']:.4g} ns/step, "
                      f"step_batch {result['batch_ns']:.4g} ns/trajectory-step; "
                      f"largest relative difference from the first {difference:.2g}", flush=True)

if __name__ == "__main__":
    main()
