"""The table step against the straight-line step (issue 17): gcc -O2 time and run time for bases of 20 to
2000 moments, in one run.

    python bench/bench_c_table.py [--cc gcc] [--timeout 120] [--quick]

Specs: the paper's car with every moment of x, y up to order k (20, 145, 607 moments at k = 2, 4, 6), and a
car whose heading input sits inside cos/sin (`angles`: x' = x + v cos(th + 0.2 u), two inputs, a cross
term), the case that costs gcc most per moment. For each: the basis size, c_table.size (terms weighted by
their input-atom factors, what the threshold compares), gcc -O2 CPU time of NAME.c (`-std=c99 -Wall -Wextra
-Werror -pedantic -c`, straight-line above 256 moments means the chunked step; "timeout" past --timeout),
ns per step of propagate (100 steps, -O2, from m0[k] = 1/(1+k)), and the difference between the results of the
two steps after 100 steps: largest elementwise relative, and normwise (max |diff| / max |value|).
Goals: gcc -O2 on the order-6 car <= 5 s; no file of <= 2000 moments over 10 s; table within 2x at run time.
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

from treeringc import build_system, load_spec, render  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from treeringc.printing import c_table  # noqa: E402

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
MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "{name}.h"
#define NM {P}_N_MOMENTS
#define NI ({P}_N_INPUTS > 0 ? {P}_N_INPUTS : 1)
#define STEPS 100
static double traj[(STEPS + 1) * NM], u[STEPS * NI], m0[NM];
static double now(void)
{{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}}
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


def build(cc, system, style, directory: Path, timeout):
    directory.mkdir(parents=True)
    for generated in render(system, "c", options=Options(step_style=style)):
        (directory / generated.name).write_text(generated.content)
    source = directory / f"{system.name}.c"
    seconds = cpu_of([cc, *STRICT, "-O2", "-c", str(source), "-o", str(directory / "step.o")], timeout)
    if seconds is None:
        return None, None, None, source.stat().st_size
    (directory / "main.c").write_text(MAIN.format(name=system.name, P=system.name.upper()))
    subprocess.run([cc, "-std=c99", "-O2", "-I", str(directory), str(directory / "main.c"), str(directory / "step.o"),
                    "-o", str(directory / "run"), "-lm"], check=True, capture_output=True)
    lines = subprocess.run([str(directory / "run")], check=True, capture_output=True, text=True).stdout.split()
    return seconds, float(lines[0]), np.array([float(v) for v in lines[1:]]), source.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("--quick", action="store_true", help="only the small and the order-6 cases")
    args = parser.parse_args()
    cases = [("car", 2), ("car", 4), ("car", 6), ("angles", 2), ("angles", 3), ("angles", 4), ("car", 8)]
    if args.quick:
        cases = [("car", 2), ("angles", 2), ("car", 6)]
    print(f"threshold: table step above c_table.TABLE_ABOVE = {c_table.TABLE_ABOVE} weighted terms")
    print(f"{'spec':10s} {'moments':>7s} {'size':>7s} {'gcc straight':>12s} {'gcc table':>10s} "
          f"{'ns/step straight':>16s} {'ns/step table':>13s} {'table/straight':>14s} {'rel diff':>8s} {'normwise':>8s}  auto")
    with tempfile.TemporaryDirectory() as scratch:
        for kind, order in cases:
            directory = Path(scratch) / f"{kind}{order}"
            directory.mkdir()
            if kind == "car":
                text = (ROOT / "specs" / "dubins.yaml").read_text()
                text = re.sub(r"^name: dubins$", f"name: car{order}", text, flags=re.M)
                text = re.sub(r"^moments: .*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)
            else:
                text = ANGLES.format(order=order)
            spec = directory / "spec.yaml"
            spec.write_text(text)
            system = build_system(load_spec(str(spec)), Options(budget=Budget(max_seconds=600)))
            straight = build(args.cc, system, "straight", directory / "straight", args.timeout)
            table = build(args.cc, system, "table", directory / "table", args.timeout)
            fmt = lambda v, spec: "timeout" if v is None else format(v, spec)  # noqa: E731
            ratio = diff = normwise = "-"
            if straight[1] is not None and table[1] is not None:
                ratio = f"{table[1] / straight[1]:.2f}x"
                scale = np.maximum(np.abs(straight[2]), 1e-300)
                diff = f"{np.max(np.abs(table[2] - straight[2]) / scale):.1e}"
                normwise = f"{np.max(np.abs(table[2] - straight[2])) / np.max(np.abs(straight[2])):.1e}"
            chosen = "table" if c_table.chosen(system, "auto") else "straight"
            seconds = lambda v, width: f"{'timeout' if v is None else format(v, '.2f') + 's':>{width}s}"  # noqa: E731
            print(f"{system.name:10s} {system.n_moments:7d} {c_table.size(system):7d} {seconds(straight[0], 12)} "
                  f"{seconds(table[0], 10)} {fmt(straight[1], '16.1f'):>16s} {fmt(table[1], '13.1f'):>13s} {ratio:>14s} "
                  f"{diff:>8s} {normwise:>8s}  {chosen}", flush=True)


if __name__ == "__main__":
    main()
