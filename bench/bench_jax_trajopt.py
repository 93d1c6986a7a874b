"""The JAX trajectory example (examples/jax_trajopt) end to end, this tree against a baseline tree, run by run
alternately (issue 28's goal: under half the baseline's time).

    PYTHONPATH=$PWD python bench/bench_jax_trajopt.py --baseline TREE [--rounds 3] [--samples 100000]
        [--cache DIR] [--smoke]

Each round runs `python examples/jax_trajopt/trajopt.py --epsilon 0.05 --samples SAMPLES` once from this tree
and once from TREE (each with its own checkout first on PYTHONPATH and its own example script, as a user of
that checkout runs it), the order alternating between rounds so a busy machine slows both alike. Reported per
tree: the median over rounds of the child's CPU seconds (user + system, every thread of the interpreter) and
of its wall seconds, the ratios this tree / baseline, and whether the example printed OK. A cold interpreter
every run: JAX's persistent compilation cache is off unless --cache DIR is given, which runs this tree's
example with JAX_COMPILATION_CACHE_DIR=DIR (the documented user-facing option, docs/jax.md): its first run
fills the cache (reported as "cold"), the later rounds read it ("warm"); the baseline never gets it.

The baseline for issue 28 is the main of when the issue was filed: 65bd722, the merge base of main and the
first commit of the step as data (de6d21d), e.g. `git worktree add --detach /tmp/base 65bd722`.
"""
from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_example(tree: Path, samples: int, generated: Path, cache: str | None = None) -> dict:
    """One end-to-end run of the example from `tree`: CPU and wall seconds of the child, and its verdict."""
    environment = dict(os.environ, PYTHONPATH=str(tree), JAX_PLATFORMS="cpu")
    environment.pop("JAX_COMPILATION_CACHE_DIR", None)
    if cache is not None:
        environment["JAX_COMPILATION_CACHE_DIR"] = cache
    command = [sys.executable, str(tree / "examples" / "jax_trajopt" / "trajopt.py"), "--epsilon", "0.05",
               "--samples", str(samples), "--generated", str(generated)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    finished = subprocess.run(command, env=environment, cwd=str(tree), capture_output=True, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    lines = finished.stdout.strip().splitlines()
    return {"cpu": cpu, "wall": wall, "ok": finished.returncode == 0 and bool(lines) and lines[-1] == "OK",
            "output": finished.stdout + finished.stderr}


def load_average() -> str:
    try:
        return " ".join(f"{value:.1f}" for value in os.getloadavg())
    except OSError:
        return "n/a"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", type=Path, default=None, help="the checkout to compare against (required "
                        "unless --smoke)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--cache", type=Path, default=None,
                        help="JAX's persistent compilation cache for this tree's runs (cold first, then warm)")
    parser.add_argument("--smoke", action="store_true", help="one round, 1000 samples, this tree as its own baseline")
    args = parser.parse_args(argv)
    if args.smoke:
        args.rounds, args.samples, args.baseline = 1, 1000, args.baseline or ROOT
    if args.baseline is None:
        parser.error("--baseline TREE is required")
    baseline = args.baseline.resolve()
    print(f"# examples/jax_trajopt end to end: this tree ({ROOT}) against {baseline}; {args.rounds} rounds "
          f"alternating; {args.samples} Monte Carlo samples; Python {platform.python_version()}, "
          f"{os.cpu_count()} cores; load average before: {load_average()}\n")
    runs = {"this tree": [], "baseline": []}
    cold = None
    with tempfile.TemporaryDirectory() as tmp:
        for round_number in range(args.rounds):
            order = ("this tree", "baseline") if round_number % 2 == 0 else ("baseline", "this tree")
            for name in order:
                tree = ROOT if name == "this tree" else baseline
                cache = None if name == "baseline" or args.cache is None else str(args.cache)
                result = run_example(tree, args.samples, Path(tmp) / name.replace(" ", "_"), cache)
                if not result["ok"]:
                    print(f"{name}: the example failed\n{result['output']}")
                    return 1
                if cache is not None and cold is None:
                    cold = result   # the run that filled the cache
                else:
                    runs[name].append(result)
                print(f"round {round_number + 1}: {name} {result['cpu']:.2f} s CPU, {result['wall']:.2f} s wall "
                      f"(load {load_average()})")
                sys.stdout.flush()
    print()
    medians = {name: {key: statistics.median(run[key] for run in values) for key in ("cpu", "wall")}
               for name, values in runs.items() if values}
    label = "this tree" + (" (warm cache)" if args.cache is not None else "")
    print("| tree | runs | CPU s (median) | wall s (median) |")
    print("|---|---:|---:|---:|")
    print(f"| baseline {baseline} | {len(runs['baseline'])} | {medians['baseline']['cpu']:.2f} | "
          f"{medians['baseline']['wall']:.2f} |")
    if "this tree" in medians:
        print(f"| {label} | {len(runs['this tree'])} | {medians['this tree']['cpu']:.2f} | "
              f"{medians['this tree']['wall']:.2f} |")
    if cold is not None:
        print(f"| this tree (cold cache, first run) | 1 | {cold['cpu']:.2f} | {cold['wall']:.2f} |")
    print()
    if "this tree" in medians:
        cpu = medians["this tree"]["cpu"] / medians["baseline"]["cpu"]
        wall = medians["this tree"]["wall"] / medians["baseline"]["wall"]
        print(f"this tree / baseline: CPU {cpu:.2f}x, wall {wall:.2f}x (goal: under 0.5x): "
              f"{'met' if cpu < 0.5 else 'not met'} in CPU, {'met' if wall < 0.5 else 'not met'} in wall")
    if cold is not None:
        print(f"cold cache / baseline: CPU {cold['cpu'] / medians['baseline']['cpu']:.2f}x, "
              f"wall {cold['wall'] / medians['baseline']['wall']:.2f}x")
    print(f"load average after: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
