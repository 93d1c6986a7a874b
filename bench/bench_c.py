"""Speed of the generated C against a naive transcription of the same moment system (issue 3).

    PYTHONPATH=$PWD python bench/bench_c.py [--spec specs/dubins.yaml] [--cc gcc]

In one run, with the same compiler and flags for both codes, it measures
- single trajectory: `propagate` over 100-step horizons from a point start at -O2, against the naive step
  called once per step (what earlier tools offered), in ns per step;
- batch: `step_batch` over 1000 trajectories (structure of arrays) at -O3 -march=native -fopenmp-simd,
  against naive single steps of the same 1000 trajectories, in ns per trajectory-step;
and prints the ratios, the arithmetic per step after folding (the floor at the machine's peak), whether
gcc vectorised the batch loop (-fopt-info-vec), and how long gcc takes to compile the generated file of a
large basis (the car with all moments of x, y up to order 4). Times are the minimum over repeated trials.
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
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from naive_c import naive_c  # noqa: E402
from treeringc import build_system, load_spec
from treeringc.options import Options
from treeringc import render  # noqa: E402
from treeringc.backends.c.printer import CPrinter  # noqa: E402
from treeringc.backends.shared.c_family import StepLayout  # noqa: E402
from c_clock import clock_head  # noqa: E402

RAW = Options(central=False)     # the README's figures of this script are of raw moments

SINGLE_FLAGS = ["-std=c99", "-O2"]
BATCH_FLAGS = ["-std=c99", "-O3", "-march=native", "-fopenmp-simd"]
STRICT = ["-Wall", "-Wextra", "-Werror", "-pedantic"]

TIME2 = r"""/* Minimum over TRIALS of the time per call of `reps` calls; the two codes compared alternate trial by
   trial, so that a busy machine slows both alike. */
#define TIME2(result_a, call_a, result_b, call_b, reps) do {{ \
        int trial_; long rep_; double t0_, t_; \
        (result_a) = (result_b) = 1e30; \
        for (trial_ = 0; trial_ < TRIALS; ++trial_) {{ \
            t0_ = now(); \
            for (rep_ = 0; rep_ < (reps); ++rep_) {{ call_a; }} \
            t_ = (now() - t0_) / (double)(reps); \
            if (t_ < (result_a)) (result_a) = t_; \
            t0_ = now(); \
            for (rep_ = 0; rep_ < (reps); ++rep_) {{ call_b; }} \
            t_ = (now() - t0_) / (double)(reps); \
            if (t_ < (result_b)) (result_b) = t_; \
        }} \
    }} while (0)
"""
MAIN = clock_head(for_format=True) + r"""#include <stdio.h>
#include <string.h>
#include <math.h>
#include "{name}.h"
#include "naive.h"

#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#define NIB (NI > 0 ? NI : 1)
#define STEPS {steps}
#define BATCH {batch}
#define TRIALS {trials}

static double traj[(STEPS + 1) * NM], traj_naive[(STEPS + 1) * NM], u[STEPS * NIB];
static double soa_start[NM * BATCH], soa[NM * BATCH], soa_u[NIB * BATCH];
static double aos_start[NM * BATCH], aos[NM * BATCH], aos_next[NM * BATCH], aos_u[NIB * BATCH];
static naive_disturbance_moments d;
volatile double sink;

/* A dependent chain of shift, xor, add: 3 cycles per iteration on any current x86-64 or AArch64 core. */
static double measure_ghz(void)
{{
    unsigned long x = 1;
    long i, n = 1000000;
    double best = 1e30;
    int trial;
    for (trial = 0; trial < 300; ++trial) {{  /* short trials: on a shared machine some run undisturbed */
        double t0 = now(), t;
        for (i = 0; i < n; ++i) x = (x ^ (x >> 7)) + 0x9E3779B97F4A7C15UL;
        t = now() - t0;
        if (t < best) best = t;
    }}
    sink = (double)x;
    return 3.0 * (double)n / best * 1e-9;
}}

static void single_generated(const double *m0) {{ {name}_propagate(m0, STEPS, NI ? u : NULL, traj); sink = traj[STEPS * NM]; }}

static void single_naive(const double *m0)
{{
    size_t t;
    memcpy(traj_naive, m0, sizeof(double) * NM);
    for (t = 0; t < STEPS; ++t)
        naive_step(traj_naive + t * NM, NI ? u + t * NI : NULL, &d, traj_naive + (t + 1) * NM);
    sink = traj_naive[STEPS * NM];
}}

static void batch_generated(void)
{{
    size_t t;
    memcpy(soa, soa_start, sizeof soa);
    for (t = 0; t < STEPS; ++t) {name}_step_batch(BATCH, soa, NI ? soa_u : NULL, soa);
    sink = soa[0];
}}

static void batch_generated_single_steps(void)
{{
    size_t t, j;
    memcpy(aos, aos_start, sizeof aos);
    for (t = 0; t < STEPS; ++t)
        for (j = 0; j < BATCH; ++j) {name}_step(aos + j * NM, NI ? aos_u + j * NI : NULL, aos + j * NM);
    sink = aos[0];
}}

static void batch_naive(void)
{{
    size_t t, j;
    double *from = aos, *to = aos_next, *swap;
    memcpy(aos, aos_start, sizeof aos);
    for (t = 0; t < STEPS; ++t) {{
        for (j = 0; j < BATCH; ++j) naive_step(from + j * NM, NI ? aos_u + j * NI : NULL, &d, to + j * NM);
        swap = from; from = to; to = swap;
    }}
    sink = from[0];
}}

""" + TIME2 + r"""
/* Largest |a - b| relative to the largest |b| of the same moment, over `rows` moment vectors. */
static double max_relative(const double *a, const double *b, size_t rows)
{{
    size_t i, k;
    double worst = 0.0;
    for (k = 0; k < NM; ++k) {{
        double scale = 0.0, error = 0.0;
        for (i = 0; i < rows; ++i) {{
            if (fabs(b[i * NM + k]) > scale) scale = fabs(b[i * NM + k]);
            if (fabs(a[i * NM + k] - b[i * NM + k]) > error) error = fabs(a[i * NM + k] - b[i * NM + k]);
        }}
        if (scale > 0.0 && error / scale > worst) worst = error / scale;
        if (scale == 0.0 && error > worst) worst = error;
    }}
    return worst;
}}

int main(void)
{{
    double x0[{P}_N_STATES] = {{ {x0} }}, m0[NM], a, b;
    size_t i, j, k;
    naive_init(&d);
    for (i = 0; i < STEPS * NI; ++i) u[i] = 0.3 * sin(0.1 * (double)i);
    {name}_initial_moments(x0, m0);
    for (j = 0; j < BATCH; ++j) {{
        double shifted[{P}_N_STATES], m[NM];
        for (k = 0; k < {P}_N_STATES; ++k) shifted[k] = x0[k] + 1e-3 * (double)j;
        {name}_initial_moments(shifted, m);
        for (k = 0; k < NM; ++k) soa_start[k * BATCH + j] = aos_start[j * NM + k] = m[k];
        for (k = 0; k < NI; ++k) soa_u[k * BATCH + j] = aos_u[j * NI + k] = 0.2 * (double)k - 0.1;
    }}
    single_generated(m0);
    single_naive(m0);
    printf("agreement %.3g\n", max_relative(traj, traj_naive, STEPS + 1));
    batch_generated();
    batch_naive();
    for (j = 0; j < BATCH; ++j) {{
        for (k = 0; k < NM; ++k) aos_next[j * NM + k] = soa[k * BATCH + j];
    }}
    printf("batch_agreement %.3g\n", max_relative(aos_next, {naive_final}, BATCH));
    TIME2(a, single_generated(m0), b, single_naive(m0), {single_reps});
    printf("single_generated_ns %.4g\nsingle_naive_ns %.4g\n", a * 1e9 / STEPS, b * 1e9 / STEPS);
    TIME2(a, batch_generated(), b, batch_naive(), {batch_reps});
    printf("batch_generated_ns %.4g\nbatch_naive_ns %.4g\n", a * 1e9 / (STEPS * BATCH), b * 1e9 / (STEPS * BATCH));
    TIME2(a, batch_generated_single_steps(), b, batch_naive(), {batch_reps});
    printf("batch_generated_single_ns %.4g\n", a * 1e9 / (STEPS * BATCH));
    printf("ghz %.4g\n", measure_ghz());
    return 0;
}}
"""


def run(command, **kwargs):
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(map(str, command))}\n{result.stdout}{result.stderr}")
    return result


def write_sources(spec_path: Path, directory: Path, steps: int, batch: int, trials: int):
    spec = load_spec(str(spec_path))
    system = build_system(spec, RAW)
    for generated in render(system, "c"):
        (directory / generated.name).write_text(generated.content)
    header, source, _ = naive_c(str(spec_path))
    (directory / "naive.h").write_text(header)
    (directory / "naive.c").write_text(source)
    x0 = ", ".join("0.1" for _ in system.declared_states)
    # the naive batch ends in `aos` after an even number of steps, in `aos_next` otherwise
    naive_final = "aos" if steps % 2 == 0 else "aos_next"
    # about a millisecond per trial at ~1 ns per moment-update
    single_reps = max(1, 1000000 // (steps * system.n_moments))
    batch_reps = max(1, 1000000 // (steps * batch * system.n_moments))
    (directory / "main.c").write_text(MAIN.format(
        name=system.name, P=system.name.upper(), steps=steps, batch=batch, trials=trials, x0=x0,
        naive_final=naive_final, single_reps=single_reps, batch_reps=batch_reps))
    return system


def build(cc: str, flags, directory: Path, name: str, tag: str) -> Path:
    objects = []
    for source, strict in ((f"{name}.c", True), ("naive.c", False), ("main.c", False)):
        obj = directory / f"{tag}_{Path(source).stem}.o"
        run([cc, *flags, *(STRICT if strict else []), "-c", str(directory / source), "-o", str(obj)])
        objects.append(str(obj))
    executable = directory / f"bench_{tag}"
    run([cc, *flags, *objects, "-o", str(executable), "-lm"])
    return executable


def measure(executable: Path) -> dict:
    out = {}
    for line in run([str(executable)]).stdout.splitlines():
        key, value = line.split()
        out[key] = float(value)
    return out


def vectorised(cc: str, directory: Path, name: str) -> str:
    """What -fopt-info-vec says about the loop of step_batch (gcc names a line inside the loop)."""
    source = (directory / f"{name}.c").read_text().splitlines()
    start = next(i for i, line in enumerate(source) if line.startswith(f"void {name}_step_batch")) + 1
    end = next(i for i in range(start, len(source)) if source[i] == "}") + 1
    clang = "clang" in run([cc, "--version"]).stdout
    report = run([cc, *BATCH_FLAGS, "-Rpass=loop-vectorize" if clang else "-fopt-info-vec", "-c",
                  str(directory / f"{name}.c"), "-o", os.devnull])
    pattern = (r":(\d+):\d+: remark: vectorized loop \(vectorization width: (\d+)" if clang
               else r":(\d+):\d+: optimized: loop vectorized using (\d+) byte")
    widths = set()
    for line in report.stderr.splitlines():
        found = re.search(rf"{re.escape(name)}\.c" + pattern, line)
        if found and start - 2 <= int(found.group(1)) <= end:
            widths.add(int(found.group(2)))
    unit = "doubles" if clang else "bytes"
    return f"yes ({'/'.join(map(str, sorted(widths)))} {unit} per vector)" if widths else "NO"


def compile_time(cc: str, spec_path: Path, directory: Path, flags) -> tuple:
    system = build_system(load_spec(str(spec_path)), RAW)
    for generated in render(system, "c"):
        (directory / generated.name).write_text(generated.content)
    source = directory / f"{system.name}.c"
    best = 1e30
    for _ in range(2):   # CPU time of the compiler (user + system), robust to a busy machine
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        run([cc, *flags, *STRICT, "-c", str(source), "-o", os.devnull])
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        best = min(best, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return system, best, len(source.read_text().splitlines())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", type=Path, default=ROOT / "specs" / "dubins.yaml")
    parser.add_argument("--large-spec", type=Path, default=ROOT / "bench" / "specs" / "dubins_order4.yaml")
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--trials", type=int, default=41)
    parser.add_argument("--single-flags", default=" ".join(SINGLE_FLAGS),
                        help="flags of the single-trajectory build (default: %(default)s)")
    parser.add_argument("--no-inline", action="store_true",
                        help="experiment: drop the forced inlining of the step into propagate")
    parser.add_argument("--flops-per-cycle", type=float, default=4.0,
                        help="scalar floating-point operations per cycle at peak (2 add + 2 mul pipes)")
    parser.add_argument("--lanes", type=int, default=4, help="doubles per vector operation at peak (256-bit)")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args()
    if args.smoke:
        args.steps, args.batch, args.trials, args.large_spec = 4, 8, 1, args.spec
    cc = shutil.which(args.cc) or sys.exit(f"{args.cc} not found")
    version = run([cc, "--version"]).stdout.splitlines()[0]
    with tempfile.TemporaryDirectory(prefix="bench_c_") as tmp:
        directory = Path(tmp)
        system = write_sources(args.spec, directory, args.steps, args.batch, args.trials)
        directory_text = {"naive": (directory / "naive.c").read_text()}
        if args.no_inline:
            source = directory / f"{system.name}.c"
            source.write_text(source.read_text().replace("static inline __attribute__((always_inline))",
                                                         "static inline"))
        single_flags = args.single_flags.split()
        single = measure(build(cc, single_flags, directory, system.name, "single"))
        batch = measure(build(cc, BATCH_FLAGS, directory, system.name, "batch"))
        vector = vectorised(cc, directory, system.name)
        large_dir = directory / "large"
        large_dir.mkdir()
        large, seconds_o2, lines = compile_time(cc, args.large_spec, large_dir, SINGLE_FLAGS)
        _, seconds_o3, _ = compile_time(cc, args.large_spec, large_dir, BATCH_FLAGS)
    ops = StepLayout(system, CPrinter()).operations()
    ghz = single["ghz"]
    scalar_floor = ops["arithmetic"] / args.flops_per_cycle          # cycles per step
    vector_floor = scalar_floor / args.lanes                          # cycles per trajectory-step

    def timing(ns: float) -> str:
        return f"{ns:7.2f} ns ({ns * ghz:6.1f} cycles)"

    print(f"spec {args.spec.name}: {system.n_moments} moments; {version}; {ghz:.2f} GHz (measured)")
    print(f"agreement with the naive code: {single['agreement']:.2g} (propagate), "
          f"{batch['batch_agreement']:.2g} (batch), max relative")
    calls = f", {ops['transcendental']} cos/sin" if ops["transcendental"] else ""
    print(f"arithmetic per step after folding: {ops['arithmetic']} operations{calls} "
          f"(naive code as written: {naive_operations(directory_text['naive'])})")
    print(f"single trajectory, {args.steps}-step horizons, {' '.join(single_flags)}:")
    print(f"  naive step             {timing(single['single_naive_ns'])} per step")
    print(f"  generated propagate    {timing(single['single_generated_ns'])} per step   "
          f"{single['single_naive_ns'] / single['single_generated_ns']:.2f}x faster")
    print(f"  floor at {args.flops_per_cycle:g} flop/cycle  {timing(scalar_floor / ghz)}")
    print(f"batch of {args.batch} trajectories, {' '.join(BATCH_FLAGS)}:")
    print(f"  naive single steps     {timing(batch['batch_naive_ns'])} per trajectory-step")
    print(f"  generated single steps {timing(batch['batch_generated_single_ns'])} per trajectory-step   "
          f"{batch['batch_naive_ns'] / batch['batch_generated_single_ns']:.2f}x")
    print(f"  generated step_batch   {timing(batch['batch_generated_ns'])} per trajectory-step   "
          f"{batch['batch_naive_ns'] / batch['batch_generated_ns']:.2f}x faster; vectorised: {vector}")
    print(f"  floor at {args.flops_per_cycle:g} flop/cycle x {args.lanes} lanes {timing(vector_floor / ghz)}")
    print(f"compile time of the generated C for {args.large_spec.name} ({large.n_moments} moments, {lines} lines): "
          f"{seconds_o2:.2f} s at {' '.join(SINGLE_FLAGS)}, {seconds_o3:.2f} s at {' '.join(BATCH_FLAGS)} (CPU time)")


def naive_operations(source: str) -> int:
    """Binary operators and pow calls in the naive step as printed (before the compiler's own CSE)."""
    body = source[source.index("_step("):]
    body = re.sub(r"\d+\.\d+/\d+\.\d+", "c", body)   # rational literals such as (1.0/10.0) are constants
    return body.count("*") + body.count(" + ") + body.count(" - ") + body.count("pow(")

if __name__ == "__main__":
    main()
