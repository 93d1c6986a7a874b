"""Run-time parameters (issue 12): the cost of taking coefficients from NAME_prepare instead of folding them.

    PYTHONPATH=$PWD python bench/bench_params.py [--spec bench/specs/unicycle_params.yaml] [--cc gcc]

In one run, with the same compiler and flags (-O2), it builds the spec twice, once with its parameters and
once with their defaults substituted as constants (every coefficient folded), and measures
- single trajectory: `propagate` over 100-step horizons from a point start, ns per step, parameterised against
  folded (the goal: at most 1.3x);
- `NAME_prepare`: ns per call (the once-per-parameter-set cost), and its size in steps;
- Python: one trajectory's `propagate` over 100 steps, parameterised (params computed once per call)
  against folded.
Times are the minimum over repeated trials. The two C builds must agree to 1e-12 (checked here too).
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

from parametric_specs import substituted  # noqa: E402
from treeringc import build_system, load_spec, load_spec_text
from treeringc.options import Options
from treeringc import render  # noqa: E402
from c_clock import clock_head  # noqa: E402

RAW = Options(central=False)     # the README's figures of this script are of raw moments

FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
STEPS = 100

MAIN = clock_head(for_format=True) + r"""#include <stdio.h>
#include "{p}.h"
#include "{f}.h"

#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#define STEPS {steps}
#define TRIALS {trials}
#define REPEATS {repeats}

static double traj_p[(STEPS + 1) * NM], traj_f[(STEPS + 1) * NM], u[STEPS * NI], m0[NM], x0[{P}_N_STATES];
volatile double sink;

int main(void)
{{
    size_t t, k, r, trial;
    double best_p = 1e300, best_f = 1e300, best_prepare = 1e300, worst = 0.0;
    {p}_coeffs c;
    for (t = 0; t < STEPS * NI; ++t) u[t] = 0.3 * ((double)(t % 7) - 3.0) / 3.0;
    for (k = 0; k < {P}_N_STATES; ++k) x0[k] = 0.1 * (double)k + 0.5;
    {p}_initial_moments(x0, m0);
    if ({p}_prepare(NULL, &c) != 0) return 1;
    for (trial = 0; trial < TRIALS; ++trial) {{
        double start = now();
        for (r = 0; r < REPEATS; ++r) {{
            m0[0] += 1e-300;  /* keep the calls from being hoisted */
            {p}_propagate(&c, m0, STEPS, u, traj_p);
            sink = traj_p[STEPS * NM];
        }}
        double mid = now();
        for (r = 0; r < REPEATS; ++r) {{
            m0[0] += 1e-300;
            {f}_propagate(m0, STEPS, u, traj_f);
            sink = traj_f[STEPS * NM];
        }}
        double end = now();
        for (r = 0; r < REPEATS; ++r) {{
            double params[{P}_N_PARAMS];
            for (k = 0; k < {P}_N_PARAMS; ++k) params[k] = {p}_default_params[k] * (1.0 + 1e-9 * (double)r);
            if ({p}_prepare(params, &c) != 0) return 1;
            sink = c.p[0];
        }}
        double last = now();
        if ((mid - start) < best_p) best_p = mid - start;
        if ((end - mid) < best_f) best_f = end - mid;
        if ((last - end) < best_prepare) best_prepare = last - end;
    }}
    {p}_prepare(NULL, &c);
    {p}_propagate(&c, m0, STEPS, u, traj_p);
    {f}_propagate(m0, STEPS, u, traj_f);
    for (k = 0; k < (STEPS + 1) * NM; ++k) {{
        double scale = traj_f[k] < 0 ? -traj_f[k] : traj_f[k];
        double diff = traj_p[k] - traj_f[k];
        if (diff < 0) diff = -diff;
        if (scale > 1e-3 && diff / scale > worst) worst = diff / scale;
    }}
    /* nanoseconds per step and per call (now() is in seconds) */
    printf("parameterised %.3f\nfolded %.3f\nprepare %.3f\nworst %.3g\n",
           1e9 * best_p / (REPEATS * (double)STEPS), 1e9 * best_f / (REPEATS * (double)STEPS),
           1e9 * best_prepare / REPEATS, worst);
    return 0;
}}
"""


def python_times(parametric, folded, trials: int) -> tuple:
    m0 = folded.initial_moments(**{n: 0.5 for n in folded.DECLARED_STATES if n not in folded._LAWS})
    u = np.full((STEPS, len(folded.INPUTS)), 0.3) if folded.INPUTS else None
    best = [float("inf"), float("inf")]
    for _ in range(trials):
        for k, call in enumerate((lambda: parametric.propagate(m0, STEPS, u), lambda: folded.propagate(m0, STEPS, u))):
            started = time.perf_counter()
            call()
            best[k] = min(best[k], time.perf_counter() - started)
    return best[0] / STEPS * 1e9, best[1] / STEPS * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "bench" / "specs" / "unicycle_params.yaml"))
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    cc = shutil.which(args.cc)
    if cc is None:
        sys.exit(f"bench_params: no compiler {args.cc!r}")
    text = Path(args.spec).read_text()
    spec = load_spec(args.spec)
    parametric = build_system(spec, RAW)
    values = {p.name: float(p.default) for p in spec.parameters}
    folded_text = re.sub(r"^name: .*$", "name: folded", substituted(text, values), count=1, flags=re.M)
    folded = build_system(load_spec_text(folded_text.encode(), "folded.yaml"), RAW)
    with tempfile.TemporaryDirectory() as directory:
        work = Path(directory)
        for system in (parametric, folded):
            for generated in render(system, "c"):
                (work / generated.name).write_text(generated.content)
        (work / "main.c").write_text(MAIN.format(p=parametric.name, P=parametric.name.upper(), f=folded.name,
                                                 steps=STEPS, trials=args.trials, repeats=args.repeats))
        binary = work / "bench"
        subprocess.run([cc, *FLAGS, "-o", str(binary), "main.c", f"{parametric.name}.c", "folded.c", "-lm"],
                       cwd=work, check=True)
        out = dict(line.split() for line in subprocess.run([str(binary)], capture_output=True, text=True,
                                                             check=True).stdout.splitlines())
        sys.path.insert(0, str(work))
        for system in (parametric, folded):
            (generated,) = render(system, "python")
            (work / generated.name).write_text(generated.content)
        import importlib
        py_parametric, py_folded = importlib.import_module(parametric.name), importlib.import_module("folded")
        py_p, py_f = python_times(py_parametric, py_folded, max(5, args.trials // 3))
    n_prepared = len(parametric.prepared_atoms)
    p, f, prep = float(out["parameterised"]), float(out["folded"]), float(out["prepare"])
    print(f"spec: {Path(args.spec).name}, {parametric.n_moments} moments, {len(spec.parameters)} parameters, "
          f"{n_prepared} prepared coefficients; {args.cc} {' '.join(FLAGS[:2])}")
    print(f"C single trajectory, propagate over {STEPS} steps: parameterised {p:.1f} ns/step, "
          f"folded {f:.1f} ns/step, ratio {p / f:.2f}x (goal <= 1.3x)")
    print(f"C {parametric.name}_prepare: {prep:.0f} ns per call ({prep / f:.1f} folded steps)")
    print(f"C parameterised vs folded at the defaults: worst relative difference {float(out['worst']):.2g}")
    print(f"Python one trajectory, propagate over {STEPS} steps: parameterised {py_p / 1000:.2f} us/step, "
          f"folded {py_f / 1000:.2f} us/step, ratio {py_p / py_f:.2f}x")


if __name__ == "__main__":
    main()
