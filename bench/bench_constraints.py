"""Risk of a polynomial chance constraint for many obstacles along a trajectory (issue 14).

    PYTHONPATH=$PWD python bench/bench_constraints.py [--obstacles 500] [--steps 100] [--cc gcc]

The paper's car (specs/dubins.yaml) with the disc constraint r^2 - (x - ox)^2 - (y - oy)^2 > 0: Cantelli
bounds for every obstacle at every step of a propagated trajectory, measured in one run as
- Python, one `risk(trajectory[:, None], "disc", ox=..., oy=..., r=...)` call over all steps and obstacles;
- Python, the baseline: one `risk` call per obstacle (each still batched over the steps);
- C at -O2: `NAME_risk_disc` called for every (step, obstacle) pair;
in microseconds per whole evaluation and nanoseconds per (step, obstacle) bound; times are the minimum of
repeated trials.
"""
from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec_text
from treeringc.options import Options

from treeringc import render  # noqa: E402
from c_clock import clock_head  # noqa: E402

RAW = Options(central=False)     # the README's figures of this script are of raw moments

CONSTRAINT = """constraints:
  disc: {violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r]}
"""

DRIVER = clock_head(for_format=True) + r"""#include <stdio.h>
#include "dubins.h"

#define NM DUBINS_N_MOMENTS
static double traj[({steps} + 1) * NM], args[{obstacles} * 3], risk[({steps} + 1) * {obstacles}];

int main(void)
{{
    size_t t, j, k;
    double best = 1e30, total = 0;
    const double x0[DUBINS_N_STATES] = {{0, 0, 1, 0}};
    dubins_initial_moments(x0, traj);
    dubins_propagate(traj, {steps}, NULL, traj);
    for (j = 0; j < {obstacles}; ++j) {{
        args[3 * j] = 20.0 * (double)j / {obstacles};
        args[3 * j + 1] = 3.0 - 6.0 * (double)(j % 7) / 7;
        args[3 * j + 2] = 0.5 + (double)(j % 5) / 4;
    }}
    for (k = 0; k < {trials}; ++k) {{
        const double start = now();
        double elapsed;
        for (t = 0; t <= {steps}; ++t)
            for (j = 0; j < {obstacles}; ++j)
                risk[t * {obstacles} + j] = dubins_risk_disc(traj + t * NM, args + 3 * j, DUBINS_RISK_CANTELLI);
        elapsed = now() - start;
        if (elapsed < best) best = elapsed;
    }}
    for (t = 0; t < ({steps} + 1) * {obstacles}; ++t) total += risk[t];
    printf("%.9f %.17g\n", best, total);
    return 0;
}}
"""


def minimum_time(function, trials: int) -> float:
    best = float("inf")
    for _ in range(trials):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--obstacles", type=int, default=500)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--cc", default="gcc")
    args = parser.parse_args()

    text = (ROOT / "specs" / "dubins.yaml").read_text() + CONSTRAINT
    system = build_system(load_spec_text(text.encode(), "dubins.yaml"), RAW)
    with tempfile.TemporaryDirectory() as directory:
        work = Path(directory)
        for generated in render(system, "python") + render(system, "c"):
            (work / generated.name).write_text(generated.content)
        spec = importlib.util.spec_from_file_location("bench_dubins", work / "dubins.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)

        trajectory = module.propagate(module.initial_moments(x=0, y=0, v=1, theta=0), args.steps)
        j = np.arange(args.obstacles)
        ox, oy, r = 20.0 * j / args.obstacles, 3.0 - 6.0 * (j % 7) / 7, 0.5 + (j % 5) / 4
        batched = minimum_time(lambda: module.risk(trajectory[:, None], "disc", ox=ox, oy=oy, r=r), args.trials)
        per_obstacle = minimum_time(lambda: [module.risk(trajectory, "disc", ox=ox[i], oy=oy[i], r=r[i])
                                             for i in range(args.obstacles)], max(3, args.trials // 5))
        python_total = float(module.risk(trajectory[:, None], "disc", ox=ox, oy=oy, r=r).sum())

        c_line = None
        if shutil.which(args.cc):
            (work / "main.c").write_text(DRIVER.format(steps=args.steps, obstacles=args.obstacles,
                                                      trials=args.trials))
            subprocess.run([args.cc, "-std=c99", "-O2", "-o", str(work / "bench"), str(work / "main.c"),
                            str(work / "dubins.c"), "-lm"], check=True)
            seconds, c_total = subprocess.run([str(work / "bench")], check=True, capture_output=True,
                                              text=True).stdout.split()
            c_line = (float(seconds), float(c_total))

    pairs = (args.steps + 1) * args.obstacles
    print(f"disc constraint of the paper's car ({system.n_moments} moments), {args.obstacles} obstacles x "
          f"{args.steps + 1} steps = {pairs} bounds (Cantelli)")
    print(f"  {'method':44s} {'per evaluation':>15s} {'per bound':>11s} {'ratio':>7s}")
    rows = [("Python, one risk call per obstacle (baseline)", per_obstacle),
            ("Python, one batched risk call", batched)]
    if c_line is not None:
        rows.append((f"C ({args.cc} -O2), NAME_risk_disc per bound", c_line[0]))
        assert abs(c_line[1] - python_total) <= 1e-9 * max(1.0, abs(python_total)), (c_line[1], python_total)
    for label, seconds in rows:
        print(f"  {label:44s} {seconds * 1e6:12.0f} us {seconds / pairs * 1e9:8.1f} ns {per_obstacle / seconds:6.1f}x")


if __name__ == "__main__":
    main()
