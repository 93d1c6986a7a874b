"""Compile time of the approximate-closure examples (issue 25's goal: each example under 5 s).

For each example of specs/approximate/ at each order K (the spec's own by default), a fresh interpreter runs
build_system, then renders C and Python, and reports the CPU seconds of each stage (process time: on a
machine shared with other work, wall times are several times these and vary run to run) and the basis
size. `--baseline TREE` times the same in another checkout (e.g. /work/main), alternately system by system,
and prints the ratio baseline / this tree, so that a speed-up is measured in one run.

    PYTHONPATH=. python bench/bench_closure_compile.py                       # every example at its own K
    PYTHONPATH=. python bench/bench_closure_compile.py --orders 2 4 6 --systems duffing planar_quadrotor
    PYTHONPATH=. python bench/bench_closure_compile.py --baseline /work/main
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted(p.stem for p in (ROOT / "specs" / "approximate").glob("*.yaml"))
GOAL_SECONDS = 5.0

# run in a fresh interpreter with the tree under test first on the path: (moments, build, render C, render Python)
CHILD = r"""
import json, sys, time
from dataclasses import replace
from treeringc import build_system, load_spec, render
from treeringc.options import Budget, Options
spec = load_spec(sys.argv[1])
if int(sys.argv[2]):
    spec = replace(spec, closure=replace(spec.closure, order=int(sys.argv[2])))
started = time.process_time()
system = build_system(spec, Options(budget=Budget(max_seconds=float(sys.argv[3]), max_moments=20000)))
seconds = [time.process_time() - started]
for language in ("c", "python"):
    started = time.process_time()
    render(system, language)
    seconds.append(time.process_time() - started)
print(json.dumps([system.n_moments] + seconds))
"""


def measure(tree: Path, name: str, order: int, budget: float):
    """(moments, build, render C, render Python) CPU seconds in `tree`, or the error's last line."""
    environment = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "specs" / "approximate" / f"{name}.yaml"),
                           str(order), str(budget)], cwd=tree, env=environment, capture_output=True, text=True)
    if done.returncode:
        return (done.stderr.strip().splitlines() or ["failed"])[-1][:100]
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", nargs="+", default=EXAMPLES, choices=EXAMPLES)
    parser.add_argument("--orders", nargs="+", type=int, default=[0], help="closure orders K (0: the spec's own)")
    parser.add_argument("--baseline", type=Path, help="another checkout, timed alternately with this one")
    parser.add_argument("--budget", type=float, default=1800.0, help="the compile's time budget, seconds")
    args = parser.parse_args(argv)
    print(f"bench_closure_compile: CPU seconds in a fresh interpreter (goal: build + render under {GOAL_SECONDS:g} s)")
    header = f"  {'system':<24} {'K':>4} {'moments':>7} | {'build':>7} {'C':>7} {'Python':>7} {'total':>7}"
    print(header + (" | baseline total  ratio" if args.baseline else ""))
    for name in args.systems:
        for order in args.orders:
            row = measure(ROOT, name, order, args.budget)
            label = "spec" if order == 0 else str(order)
            if isinstance(row, str):
                print(f"  {name:<24} {label:>4} not compiled: {row}")
                continue
            total = sum(row[1:])
            line = (f"  {name:<24} {label:>4} {row[0]:>7} | {row[1]:>7.2f} {row[2]:>7.2f} {row[3]:>7.2f} {total:>7.2f}"
                    + ("" if total <= GOAL_SECONDS else "  (over the goal)"))
            if args.baseline:
                base = measure(args.baseline, name, order, args.budget)
                line += (f" | {sum(base[1:]):>14.2f} {sum(base[1:]) / total:>6.2f}" if not isinstance(base, str)
                         else f" | baseline: {base}")
            print(line, flush=True)


if __name__ == "__main__":
    main()
