"""Compile time of the paper's Dubins spec, end to end (load, lift, TreeRing, IR, Python rendering).

Run: python bench/compile_dubins.py [--repeat N] [--smoke]
Prints (1) the in-process compile time, median and best over N runs with every cache cleared, against a
baseline measured in the same process: merely loading and parsing the spec; (2) the wall time of the
`treeringc compile` command in a fresh process (interpreter start and imports included), against the
baseline of a fresh `python -c "import sympy"`, which any SymPy-based tool pays.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from treeringc import build_system, load_spec

from treeringc.laws import distributions

from treeringc import render

SPEC = Path(__file__).resolve().parent.parent / "specs" / "dubins.yaml"


def once() -> float:
    distributions._char_moment_cached.cache_clear()
    started = time.perf_counter()
    render(build_system(load_spec(str(SPEC))), "python")
    return time.perf_counter() - started


def load_only() -> float:
    started = time.perf_counter()
    load_spec(str(SPEC))
    return time.perf_counter() - started


def fresh_process(command) -> float:
    started = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args()
    processes = 1 if args.smoke else 3
    if args.smoke:
        args.repeat = 1
    once()  # imports and first-use caches are not what a user pays per compile
    times = [once() for _ in range(args.repeat)]
    baseline = statistics.median(load_only() for _ in range(args.repeat))
    median = statistics.median(times)
    print(f"dubins.yaml -> python: median {median * 1000:.0f} ms, best {min(times) * 1000:.0f} ms "
          f"over {args.repeat} runs; spec loading alone {baseline * 1000:.1f} ms "
          f"(compile/load ratio {median / baseline:.0f}x)")
    with tempfile.TemporaryDirectory() as out:
        cli = [sys.executable, "-m", "treeringc.cli", "compile", str(SPEC), "-o", out]
        command = statistics.median(fresh_process(cli) for _ in range(processes))
    imports = statistics.median(fresh_process([sys.executable, "-c", "import sympy"]) for _ in range(processes))
    print(f"treeringc compile in a fresh process: {command * 1000:.0f} ms; `import sympy` alone: "
          f"{imports * 1000:.0f} ms (ratio {command / imports:.1f}x)")


if __name__ == "__main__":
    main()
