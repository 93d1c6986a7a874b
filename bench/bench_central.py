"""Cost of the central step against the raw step, in one run (issue 11): the generated C, -O2, the paper's car.

    PYTHONPATH=$PWD python bench/bench_central.py [--spec specs/dubins.yaml] [--cc gcc] [--trials 200]

Both forms of the same spec are compiled into one program with the same compiler and flags (-std=c99 -O2)
and timed alternately trial by trial (the minimum over trials), so a busy machine slows both alike:
- single: `propagate` over 100-step horizons from a point start, in ns per step;
- batch: `step_batch` over 1000 trajectories (structure of arrays), in ns per trajectory-step.
It prints the arithmetic per step after folding (multiplications and additions, from the printed code) of
both forms and the ratios central / raw; the goal of the issue is central <= 2x raw.
"""
from __future__ import annotations

import argparse
import dataclasses
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_c import TIME2  # noqa: E402
from treeringc import build_system, load_spec
from treeringc import render  # noqa: E402
from treeringc.pipeline import Options  # noqa: E402
from treeringc.backends.c.printer import CPrinter  # noqa: E402
from treeringc.backends.shared.c_family import StepLayout  # noqa: E402
from c_clock import clock_head  # noqa: E402

FLAGS = ["-std=c99", "-O2"]
STEPS = 100
BATCH = 1000

MAIN = clock_head(for_format=True) + r"""#include <stdio.h>
#include <string.h>
#include "{raw}.h"
#include "{central}.h"

#define STEPS {steps}
#define BATCH {batch}
#define TRIALS {trials}
#define NR {RAW}_N_MOMENTS
#define NC {CENTRAL}_N_MOMENTS

static double traj_raw[(STEPS + 1) * NR], traj_central[(STEPS + 1) * NC];
static double soa_raw[NR * BATCH], soa_raw_start[NR * BATCH];
static double soa_central[NC * BATCH], soa_central_start[NC * BATCH];
volatile double sink;

static void single_raw(const double *m0) {{ {raw}_propagate(m0, STEPS, NULL, traj_raw); sink = traj_raw[STEPS * NR]; }}
static void single_central(const double *m0) {{ {central}_propagate(m0, STEPS, NULL, traj_central); sink = traj_central[STEPS * NC]; }}

static void batch_raw(void)
{{
    size_t t;
    memcpy(soa_raw, soa_raw_start, sizeof soa_raw);
    for (t = 0; t < STEPS; ++t) {raw}_step_batch(BATCH, soa_raw, NULL, soa_raw);
    sink = soa_raw[0];
}}

static void batch_central(void)
{{
    size_t t;
    memcpy(soa_central, soa_central_start, sizeof soa_central);
    for (t = 0; t < STEPS; ++t) {central}_step_batch(BATCH, soa_central, NULL, soa_central);
    sink = soa_central[0];
}}

""" + TIME2 + r"""
int main(void)
{{
    double x0[{RAW}_N_STATES] = {{ {x0} }}, m_raw[NR], m_central[NC], a, b;
    size_t j, k;
    {raw}_initial_moments(x0, m_raw);
    {central}_initial_moments(x0, m_central);
    for (j = 0; j < BATCH; ++j) {{
        double shifted[{RAW}_N_STATES], mr[NR], mc[NC];
        for (k = 0; k < {RAW}_N_STATES; ++k) shifted[k] = x0[k] + 1e-3 * (double)j;
        {raw}_initial_moments(shifted, mr);
        {central}_initial_moments(shifted, mc);
        for (k = 0; k < NR; ++k) soa_raw_start[k * BATCH + j] = mr[k];
        for (k = 0; k < NC; ++k) soa_central_start[k * BATCH + j] = mc[k];
    }}
    TIME2(a, single_raw(m_raw), b, single_central(m_central), {single_reps});
    printf("single_raw_ns %.4g\nsingle_central_ns %.4g\n", a * 1e9 / STEPS, b * 1e9 / STEPS);
    TIME2(a, batch_raw(), b, batch_central(), {batch_reps});
    printf("batch_raw_ns %.4g\nbatch_central_ns %.4g\n", a * 1e9 / (STEPS * BATCH), b * 1e9 / (STEPS * BATCH));
    return 0;
}}
"""


def run(command, **kwargs):
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(map(str, command))}\n{result.stdout}{result.stderr}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "specs" / "dubins.yaml"))
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--trials", type=int, default=200)
    args = parser.parse_args()
    if shutil.which(args.cc) is None:
        raise SystemExit(f"{args.cc} is not installed")
    spec = load_spec(args.spec)
    raw = build_system(spec, Options(central=False))
    central = dataclasses.replace(build_system(spec, Options(central=True)), name=f"{spec.name}_central")
    flops = {}
    for label, system in (("raw", raw), ("central", central)):
        flops[label] = StepLayout(system, CPrinter()).operations()["arithmetic"]
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for system in (raw, central):
            for generated in render(system, "c"):
                (directory / generated.name).write_text(generated.content)
        x0 = ", ".join("0.0" if s.is_angle else "1.0" for s in raw.initial_states)
        (directory / "main.c").write_text(MAIN.format(
            raw=raw.name, RAW=raw.name.upper(), central=central.name, CENTRAL=central.name.upper(), steps=STEPS,
            batch=BATCH, trials=args.trials, single_reps=20, batch_reps=1, x0=x0))
        executable = directory / "bench"
        run([args.cc, *FLAGS, "-I", str(directory), str(directory / "main.c"), str(directory / f"{raw.name}.c"),
             str(directory / f"{central.name}.c"), "-o", str(executable), "-lm"])
        figures = {}
        for line in run([str(executable)]).stdout.splitlines():
            key, value = line.split()
            figures[key] = float(value)
    version = run([args.cc, "--version"]).stdout.splitlines()[0]
    print(f"{spec.name}: raw {raw.n_moments} moments, central {central.n_moments} entries; {version}, "
          f"{' '.join(FLAGS)}")
    print(f"{'':24}{'raw':>10}{'central':>10}{'central/raw':>13}")
    rows = (("arithmetic per step", flops["raw"], flops["central"], ""),
            ("single, ns per step", figures["single_raw_ns"], figures["single_central_ns"], ""),
            ("batch, ns per traj-step", figures["batch_raw_ns"], figures["batch_central_ns"], ""))
    for label, a, b, _ in rows:
        print(f"{label:24}{a:>10.4g}{b:>10.4g}{b / a:>13.2f}")
    worst = max(figures["single_central_ns"] / figures["single_raw_ns"],
                figures["batch_central_ns"] / figures["batch_raw_ns"])
    print(f"goal central <= 2x raw: {'met' if worst <= 2.0 else 'NOT met'} (worst ratio {worst:.2f})")


if __name__ == "__main__":
    main()
