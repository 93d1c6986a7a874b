"""The closed step's cost (issue 25): an approximate system's C propagate against an exact system of the same
basis size, in one run.

For each example of specs/approximate/ (at its own closure order, or --order), the exact baseline is a linear
system of d coupled states x_i' = 0.9 x_i + 0.05 x_(i+1) + w_i (normal noise, normal starts) requesting every
moment up to order K' in central coordinates: C(d + K', K') - 1 moments, with (d, K') chosen so that the count
is the nearest to the approximate system's (the first such pair, fewest states). Both C files are compiled
into one driver (-std=c99 -O2), each `propagate` runs STEPS steps from its default start, the two alternating
trial by trial (so that a loaded machine slows both alike), and the minimum over trials of the time per step is
printed with the ratio (goal: within 2x); inputs are held at 0.5. The approximate propagate includes its per-row closure check (and, for
a log-normal closure, the derived moments computed before each step); the figures also give the terms per step
of each, the cost's main driver.

`--baseline TREE` also renders each example's C in another checkout (e.g. /work/main) and builds a second
driver with it against the same exact system; the two drivers run alternately for `--rounds` rounds, and the
medians of each one's ratio to the exact system (timed in the same executable, so the machine's load divides
out) give the speed-up baseline / this tree.

    PYTHONPATH=. python bench/bench_closure_step.py                     # every example
    PYTHONPATH=. python bench/bench_closure_step.py --systems logistic_lognormal duffing --trials 5
    PYTHONPATH=. python bench/bench_closure_step.py --systems duffing --baseline /work/main --rounds 5
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec, load_spec_text, render  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from c_clock import clock_head  # noqa: E402

STEPS = 200
EXAMPLES = sorted(p.stem for p in (ROOT / "specs" / "approximate").glob("*.yaml"))
FLAGS = ["-std=c99", "-O2"]

DRIVER = clock_head(for_format=True) + r"""#include <math.h>
#include <stdio.h>
#include "{a}.h"
#include "{b}.h"
static double traj_a[({steps} + 1) * {A}_N_MOMENTS], traj_b[({steps} + 1) * {B}_N_MOMENTS];
static double u_a[{steps} * {A}_N_INPUTS + 1];
int main(void)
{{
    double m_a[{A}_N_MOMENTS], m_b[{B}_N_MOMENTS], best_a = 1e30, best_b = 1e30, sink = 0.0;
    int trial, rep;
    long code = 0;
    for (rep = 0; rep < {steps} * {A}_N_INPUTS; ++rep) u_a[rep] = 0.5;   /* every input held at 0.5 */
    {a}_initial_moments_default(m_a);
    {b}_initial_moments_default(m_b);
    for (trial = 0; trial < {trials}; ++trial) {{
        double t0 = now(), t;
        for (rep = 0; rep < {reps}; ++rep) {{ code |= (long){a}_propagate(m_a, {steps}, u_a, traj_a); sink += traj_a[{steps} * {A}_N_MOMENTS]; }}
        t = (now() - t0) / ({reps} * {steps}.0);
        if (t < best_a) best_a = t;
        t0 = now();
        for (rep = 0; rep < {reps}; ++rep) {{ {b}_propagate(m_b, {steps}, NULL, traj_b); sink += traj_b[{steps} * {B}_N_MOMENTS]; }}
        t = (now() - t0) / ({reps} * {steps}.0);
        if (t < best_b) best_b = t;
    }}
    printf("%.6g %.6g %ld %d\n", best_a * 1e9, best_b * 1e9, code, sink != sink);
    return 0;
}}
"""


def exact_spec(size: int) -> tuple:
    """(spec text, d, K') of the linear exact baseline whose basis is nearest `size` moments."""
    best = None
    for d in range(1, 7):
        for k in range(1, 12):
            count = math.comb(d + k, k) - 1
            if best is None or abs(count - size) < abs(best[0] - size):
                best = (count, d, k)
    _, d, k = best
    names = [f"x{i}" for i in range(d)]
    states = "".join(f"  {n}: 0.9*{n}" + (f" + 0.05*{names[i + 1]}" if i + 1 < d else "") + f" + w{i}\n"
                     for i, n in enumerate(names))
    text = ("treeringc: 1\nname: exact_baseline\ncentral: true\nstates:\n" + states + "disturbances:\n"
            + "".join(f"  w{i}: {{dist: normal, std: 0.1}}\n" for i in range(d)) + "initial:\n"
            + "".join(f"  {n}: {{dist: normal, mean: 1, std: 0.2}}\n" for n in names)
            + f"moments: [{{order: {k}, of: [{', '.join(names)}]}}]\n")
    return text, d, k


def terms(system) -> int:
    return sum(len(update) for update in system.updates)


# the baseline checkout's approximate C, rendered by a fresh interpreter with that tree first on the path
BASELINE_CHILD = r"""
import sys
from dataclasses import replace
from pathlib import Path
from treeringc import build_system, load_spec, render
from treeringc.options import Budget, Options
spec = load_spec(sys.argv[1])
if sys.argv[2] != "-":
    spec = replace(spec, closure=replace(spec.closure, order=int(sys.argv[2])))
system = build_system(spec, Options(budget=Budget(max_seconds=300, max_moments=20000)))
for generated in render(system, "c"):
    (Path(sys.argv[3]) / generated.name).write_text(generated.content)
print(sum(len(update) for update in system.updates))
"""


def measure(name: str, order, trials: int, directory: Path, baseline=None, rounds: int = 1) -> dict:
    spec = load_spec(str(ROOT / "specs" / "approximate" / f"{name}.yaml"))
    if order is not None:
        spec = replace(spec, closure=replace(spec.closure, order=order))
    options = Options(budget=Budget(max_seconds=300, max_moments=20000))
    approximate = build_system(spec, options)
    text, d, k = exact_spec(approximate.n_moments)
    exact = build_system(load_spec_text(text.encode(), "exact_baseline.yaml"), options)
    for system in (approximate, exact):
        for generated in render(system, "c"):
            (directory / generated.name).write_text(generated.content)
    reps = max(1, 20000 // (STEPS * max(1, terms(approximate) // 50)))
    driver = DRIVER.format(a=approximate.name, b=exact.name, A=approximate.name.upper(), B=exact.name.upper(),
                           steps=STEPS, trials=trials, reps=reps)
    executables = [_driver(directory, directory, approximate.name, exact.name, driver, f"driver_{name}")]
    baseline_terms = None
    if baseline is not None:
        other = directory / "baseline"
        other.mkdir(exist_ok=True)
        done = subprocess.run([sys.executable, "-c", BASELINE_CHILD, str(ROOT / "specs" / "approximate" / f"{name}.yaml"),
                               "-" if order is None else str(order), str(other)], cwd=baseline, capture_output=True,
                              text=True, env=dict(os.environ, PYTHONPATH=str(baseline)), check=True)
        baseline_terms = int(done.stdout.split()[-1])
        executables.append(_driver(other, directory, approximate.name, exact.name, driver, f"driver_{name}_baseline"))
    runs = [[] for _ in executables]
    for _ in range(rounds):              # alternately, so that a loaded machine slows both alike
        for executable, found in zip(executables, runs):
            closed_ns, exact_ns, code, nan = subprocess.run([str(executable)], capture_output=True, text=True,
                                                             check=True).stdout.split()
            found.append((float(closed_ns), float(exact_ns), int(code), nan == "1"))
    closed_ns = statistics.median(r[0] for r in runs[0])
    exact_ns = statistics.median(r[1] for r in runs[0])
    row = {"name": name, "method": approximate.closure.method, "order": approximate.closure.order,
           "moments": approximate.n_moments, "terms": terms(approximate), "exact_moments": exact.n_moments,
           "exact_terms": terms(exact), "baseline": f"d = {d}, K' = {k}", "closed_ns": closed_ns,
           "exact_ns": exact_ns, "code": runs[0][0][2], "nan": runs[0][0][3],
           "ratio": statistics.median(r[0] / r[1] for r in runs[0])}
    if baseline is not None:
        row.update(baseline_terms=baseline_terms, baseline_ratio=statistics.median(r[0] / r[1] for r in runs[1]))
    return row


def _driver(closed_directory: Path, directory: Path, closed: str, exact: str, text: str, executable: str) -> Path:
    """The driver of `closed` (its C in closed_directory) against `exact` (in directory), compiled."""
    (closed_directory / "driver.c").write_text(text)
    path = directory / executable
    subprocess.run(["cc", *FLAGS, "-I", str(closed_directory), "-I", str(directory), str(closed_directory / "driver.c"),
                    str(closed_directory / f"{closed}.c"), str(directory / f"{exact}.c"), "-o", str(path), "-lm"],
                   check=True)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", nargs="+", default=EXAMPLES, choices=EXAMPLES)
    parser.add_argument("--order", type=int, default=None, help="replace each example's closure order")
    parser.add_argument("--trials", type=int, default=7)
    parser.add_argument("--baseline", type=Path, help="another checkout, its closed step timed alternately with this one")
    parser.add_argument("--rounds", type=int, default=1, help="alternating runs of each driver (medians)")
    args = parser.parse_args(argv)
    print(f"bench_closure_step: C propagate, {STEPS} steps, minimum over {args.trials} trials ({' '.join(FLAGS)})"
          + (f", median of {args.rounds} rounds" if args.rounds > 1 else ""))
    print(f"  {'system':<22} {'closure':<12} {'moments':>7} {'terms':>6} | {'exact baseline':<16} {'moments':>7} "
          f"{'terms':>6} | {'ns/step':>9} {'exact':>9} {'ratio':>6} | {'ns/term':>7} {'exact':>7} {'ratio':>6}"
          + (" | baseline terms  ratio  speed-up" if args.baseline else ""))
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.systems:
            row = measure(name, args.order, args.trials, Path(tmp), args.baseline, args.rounds)
            if "skipped" in row:
                print(f"  {name:<22} skipped: {row['skipped']}")
                continue
            ratio = row["ratio"]
            per_term, exact_per_term = row["closed_ns"] / row["terms"], row["exact_ns"] / row["exact_terms"]
            note = "" if row["code"] == 0 and not row["nan"] else "  (the closure broke down in the run)"
            line = (f"  {name:<22} {row['method'] + ' K=' + str(row['order']):<12} {row['moments']:>7} {row['terms']:>6} | "
                    f"{row['baseline']:<16} {row['exact_moments']:>7} {row['exact_terms']:>6} | "
                    f"{row['closed_ns']:>9.1f} {row['exact_ns']:>9.1f} {ratio:>6.2f} | "
                    f"{per_term:>7.3f} {exact_per_term:>7.3f} {per_term / exact_per_term:>6.2f}")
            if args.baseline:
                line += (f" | {row['baseline_terms']:>14} {row['baseline_ratio']:>6.2f} "
                         f"{row['baseline_ratio'] / ratio:>9.2f}")
            print(line + note, flush=True)
    print("  goal: ratio <= 2 (the step's cost within 2x of an exact system of the same basis size); the closed "
          "updates are denser (a closed moment is a product of kept ones), hence the cost per term beside it")


if __name__ == "__main__":
    main()
