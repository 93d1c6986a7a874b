"""The table step against the straight-line step (issue 17): gcc -O2 time and run time for bases of 20 to
2000 moments, in one run.

    python bench/bench_c_table.py [--cc gcc] [--timeout 120] [--rounds 3] [--quick] [--cases car6 stress1 ...]

Specs: the paper's car with every moment of x, y up to order k (`car2`..`car8`: 20, 145, 607, 1846 moments),
a car whose heading input sits inside cos/sin (`angles2`..`angles4`: x' = x + v cos(th + 0.2 u), two inputs,
a cross term), a linear Gaussian chain with an additive input (`linear3`..`linear10`: p, q, a, every moment up
to the order), and issue 17's stress cases, fixed files in bench/specs/ (`stress1`: 5 states, one input inside
cos, 82 moments; `stress2`: two inputs, 196 moments; `stress3`: two angles and two inputs, 228 moments).
For each: the basis size, c_table.size (terms weighted by their input-atom factors, what the threshold
compares), gcc -O2 CPU time of NAME.c (`-std=c99 -Wall -Wextra -Werror -pedantic -c`; straight-line above 256
moments means the chunked step; "timeout" past --timeout), ns per step of propagate (one trajectory, 100
steps, -O2, from m0[k] = 1/(1+k), best of 20 in each of --rounds runs, the two steps' runs in turn), ns per
trajectory-step of step_batch (256 trajectories, -O2, likewise), table/straight ratios of both, the difference between the two steps' results after 100 steps
(largest elementwise relative, and normwise: max |diff| / max |value|), and what `--step-style auto` picks
with its gcc time. Goals: gcc -O2 on the order-6 car <= 5 s; no file of <= 2000 moments over 10 s; table
within 2x of straight at run time.

`--blob-baseline` compares the table step's two data layouts instead (c_blob): every table as numeric
initialisers ("straight" columns: c_blob.BLOB_ABOVE infinite) against the byte tables read by loaders ("table"
columns: tables past `--blob-above`, default 0, i.e. all of them, as bytes), the same alternation and ratios;
the results must agree bit for bit (rel diff 0).
"""
from __future__ import annotations

import argparse
import re
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec

from treeringc import render  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from treeringc.backends.shared import c_blob, c_table  # noqa: E402
from c_clock import clock_head  # noqa: E402

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
ANGLES = """\
treeringc: 1
name: angles{order}
inputs: [u, r]
states:
  x: x + 0.1*v*cos(th + 0.2*u)
  y: y + 0.1*v*sin(th + 0.2*u)
  v: 0.9*v + r + w
  th: th + 0.1*r + e
disturbances:
  w: {{dist: normal, mean: 0.0, var: 0.01}}
  e: {{dist: normal, mean: 0.0, var: 0.001}}
initial:
  x: {{dist: normal, mean: 1.0, var: 0.1}}
  y: {{dist: normal, mean: 0.0, var: 0.1}}
  v: {{dist: normal, mean: 0.5, var: 0.01}}
  th: {{dist: normal, mean: 0.3, var: 0.01}}
moments: [{{order: {order}, of: [x, y]}}]
"""
LINEAR = """\
treeringc: 1
name: linear{order}
inputs: [f]
states:
  p: p + 0.1*q + 0.005*f + w1
  q: 0.98*q + 0.1*a + w2
  a: 0.9*a + 0.1*f + w3
disturbances:
  w1: {{dist: normal, mean: 0, var: 0.0001}}
  w2: {{dist: normal, mean: 0.01, var: 0.0025}}
  w3: {{dist: normal, mean: 0, var: 0.01}}
initial:
  p: {{dist: normal, mean: 0, std: 1}}
  q: {{dist: normal, mean: 2, std: 0.5}}
  a: {{dist: normal, mean: 0, std: 0.1}}
moments: [{{order: {order}, of: [p, q, a]}}]
"""
STRESS = {"stress1": "stress_one_input.yaml", "stress2": "stress_two_inputs.yaml", "stress3": "stress_two_angles.yaml"}
# the head of a timing program for system {name}: its header, NM and NI, and now() in seconds
TIMING_HEAD = clock_head(for_format=True) + r"""#include <stdio.h>
#include "{name}.h"
#define NM {P}_N_MOMENTS
#define NI ({P}_N_INPUTS > 0 ? {P}_N_INPUTS : 1)
"""
MAIN = TIMING_HEAD + r"""#define STEPS 100
#define BATCH 256
static double traj[(STEPS + 1) * NM], u[STEPS * NI], m0[NM], mb[NM * BATCH], ub[NI * BATCH];
int main(void)
{{
    double best = 1e30;
    int trial, k;
    for (k = 0; k < NM; ++k) m0[k] = 1.0 / (1.0 + k);
    for (k = 0; k < STEPS * NI; ++k) u[k] = 0.01 * (k % 7);
    for (trial = 0; trial < 20; ++trial) {{
        double t0 = now();
        {name}_propagate(m0, STEPS, u, traj);
        if (now() - t0 < best) best = now() - t0;
    }}
    printf("%.3f\n", 1e9 * best / STEPS);
    for (k = 0; k < NM * BATCH; ++k) mb[k] = 1.0 / (1.0 + k / BATCH) + 1e-3 * (k % BATCH);
    for (k = 0; k < NI * BATCH; ++k) ub[k] = 0.01 * (k % 7);
    best = 1e30;
    for (trial = 0; trial < 20; ++trial) {{
        double t0 = now();
        {name}_step_batch(BATCH, mb, {P}_N_INPUTS > 0 ? ub : NULL, mb);
        if (now() - t0 < best) best = now() - t0;
    }}
    printf("%.3f\n", 1e9 * best / BATCH);
    for (k = 0; k < NM; ++k) printf("%.17g\n", traj[STEPS * NM + k]);
    return 0;
}}
"""


def cpu_of(command, timeout):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        subprocess.run(command, check=True, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def build(cc, system, style, directory: Path, timeout, blob_above=None):
    """(gcc -O2 CPU seconds of NAME.c, the timing executable), or (None, None) past the timeout; `blob_above`
    sets c_blob.BLOB_ABOVE for this file."""
    directory.mkdir(parents=True)
    kept = c_blob.BLOB_ABOVE
    c_blob.BLOB_ABOVE = kept if blob_above is None else blob_above
    try:
        files = render(system, "c", options=Options(step_style=style))
    finally:
        c_blob.BLOB_ABOVE = kept
    for generated in files:
        (directory / generated.name).write_text(generated.content)
    source = directory / f"{system.name}.c"
    seconds = cpu_of([cc, *STRICT, "-O2", "-c", str(source), "-o", str(directory / "step.o")], timeout)
    if seconds is None:
        return None, None
    (directory / "main.c").write_text(MAIN.format(name=system.name, P=system.name.upper()))
    subprocess.run([cc, "-std=c99", "-O2", "-I", str(directory), str(directory / "main.c"), str(directory / "step.o"),
                    "-o", str(directory / "run"), "-lm"], check=True, capture_output=True)
    return seconds, directory / "run"


def timings(executables, rounds: int):
    """Per executable (None for a timeout): best ns per step, best ns per trajectory-step of step_batch, and
    the moments after 100 steps; the executables run in turn, `rounds` times, so that both steps see the
    same drift of the shared machine's load."""
    best = [None if e is None else [float("inf"), float("inf"), None] for e in executables]
    for _ in range(rounds):
        for executable, figures in zip(executables, best):
            if executable is None:
                continue
            lines = subprocess.run([str(executable)], check=True, capture_output=True, text=True).stdout.split()
            figures[0], figures[1] = min(figures[0], float(lines[0])), min(figures[1], float(lines[1]))
            figures[2] = np.array([float(v) for v in lines[2:]])
    return [(None, None, None) if figures is None else tuple(figures) for figures in best]


def spec_text(case: str) -> str:
    if case in STRESS:
        return (ROOT / "bench" / "specs" / STRESS[case]).read_text()
    kind, order = re.fullmatch(r"([a-z]+)(\d+)", case).groups()
    if kind == "car":
        text = (ROOT / "specs" / "dubins.yaml").read_text()
        text = re.sub(r"^name: dubins$", f"name: car{order}", text, flags=re.M)
        return re.sub(r"^moments: .*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)
    return {"angles": ANGLES, "linear": LINEAR}[kind].format(order=order)


FULL = ["car2", "car3", "car4", "car6", "car8", "angles2", "angles3", "angles4", "linear3", "linear6", "linear8",
        "linear10", "stress1", "stress2", "stress3"]
QUICK = ["car2", "car4", "angles3", "stress1"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("--rounds", type=int, default=3, help="runs of each timing executable, in turn (best kept)")
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    parser.add_argument("--cases", nargs="+", help=f"any of {', '.join(FULL)} (default: all)")
    parser.add_argument("--blob-baseline", action="store_true",
                        help="numeric tables (straight columns) against byte tables (table columns)")
    parser.add_argument("--blob-above", type=float, default=0, help="--blob-baseline: c_blob.BLOB_ABOVE of the bytes")
    args = parser.parse_args()
    cases = args.cases or (QUICK if args.quick else FULL)
    forms = ([("table", float("inf"), "numbers"), ("table", args.blob_above, "bytes")] if args.blob_baseline
             else [("straight", None, "straight"), ("table", None, "table")])
    if args.blob_baseline:
        print(f"--blob-baseline: the table step with numeric tables in the straight columns, byte tables (past "
              f"{args.blob_above:g} elements) in the table columns")
    print(f"threshold: table step above c_table.TABLE_ABOVE = {c_table.TABLE_ABOVE} weighted terms; gcc -O2 CPU "
          f"seconds; run time ns per step (propagate, one trajectory) and per trajectory-step (step_batch, 256)")
    print(f"{'spec':9s} {'moments':>7s} {'size':>7s} {'gcc straight':>12s} {'gcc table':>9s} {'ns straight':>11s} "
          f"{'ns table':>9s} {'ratio':>6s} {'batch straight':>14s} {'batch table':>11s} {'ratio':>6s} "
          f"{'rel diff':>8s} {'normwise':>8s}  auto (gcc)")
    fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    seconds = lambda v: "timeout" if v is None else f"{v:.2f}s"  # noqa: E731
    with tempfile.TemporaryDirectory() as scratch:
        for case in cases:
            directory = Path(scratch) / case
            directory.mkdir()
            spec = directory / "spec.yaml"
            spec.write_text(spec_text(case))
            system = build_system(load_spec(str(spec)), Options(budget=Budget(max_seconds=600)))
            built = [build(args.cc, system, style, directory / label, args.timeout, blob_above)
                     for style, blob_above, label in forms]
            straight, table = [(seconds,) + figures for (seconds, _), figures in
                               zip(built, timings([executable for _, executable in built], args.rounds))]
            ratio = batch_ratio = diff = normwise = "-"
            if straight[1] is not None and table[1] is not None:
                ratio = f"{table[1] / straight[1]:.2f}x"
                batch_ratio = f"{table[2] / straight[2]:.2f}x"
                scale = np.maximum(np.abs(straight[3]), 1e-300)
                diff = f"{np.max(np.abs(table[3] - straight[3]) / scale):.1e}"
                normwise = f"{np.max(np.abs(table[3] - straight[3])) / np.max(np.abs(straight[3])):.1e}"
            auto = c_table.chosen(system, "auto")
            print(f"{case:9s} {system.n_moments:7d} {c_table.size(system):7d} {seconds(straight[0]):>12s} "
                  f"{seconds(table[0]):>9s} {fmt(straight[1], '.1f'):>11s} {fmt(table[1], '.1f'):>9s} {ratio:>6s} "
                  f"{fmt(straight[2], '.1f'):>14s} {fmt(table[2], '.1f'):>11s} {batch_ratio:>6s} {diff:>8s} "
                  f"{normwise:>8s}  {'table' if auto else 'straight'} ({seconds((table if auto else straight)[0])})",
                  flush=True)


if __name__ == "__main__":
    main()
