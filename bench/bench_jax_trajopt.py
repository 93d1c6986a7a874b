"""The JAX trajectory example (examples/jax_trajopt) end to end, this tree against a baseline tree, run by run
alternately (issue 28's goal: under half the baseline's time).

    PYTHONPATH=$PWD python bench/bench_jax_trajopt.py --baseline TREE [--rounds 3] [--samples 100000] [--warm]
        [--smoke]

Each round runs `python examples/jax_trajopt/trajopt.py --epsilon 0.05 --samples SAMPLES` once from this tree
and once from TREE (each with its own checkout first on PYTHONPATH and its own example script, as a user of
that checkout runs it), the order alternating between rounds so a busy machine slows both alike. Reported per
tree: the median over rounds of the child's CPU seconds (user + system, every thread of the interpreter) and
of its wall seconds, the ratios this tree / baseline, and whether the example printed OK.

By default every run is cold: a fresh directory for the generated module and no JAX compilation cache. With
--warm each tree keeps its generated directory and a persistent JAX compilation cache of its own across its
runs (JAX_COMPILATION_CACHE_DIR, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0: the user-facing options
docs/jax.md documents), as a user re-running the example has them: its first run fills them and is reported
apart as its cold run, the later ones are the warm medians. Both trees get the same treatment.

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
from typing import Optional

ROOT = Path(__file__).resolve().parent.parent


def run_example(tree: Path, samples: int, generated: Path, cache: Optional[Path] = None) -> dict:
    """One end-to-end run of the example from `tree`: CPU and wall seconds of the child, and its verdict."""
    environment = dict(os.environ, PYTHONPATH=str(tree), JAX_PLATFORMS="cpu")
    for name in ("JAX_COMPILATION_CACHE_DIR", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"):
        environment.pop(name, None)
    if cache is not None:
        environment.update(JAX_COMPILATION_CACHE_DIR=str(cache), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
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
    parser.add_argument("--warm", action="store_true",
                        help="keep each tree's generated module and a JAX compilation cache across its runs")
    parser.add_argument("--smoke", action="store_true", help="one round, 1000 samples, this tree as its own baseline")
    args = parser.parse_args(argv)
    if args.smoke:
        args.rounds, args.samples, args.baseline = 1, 1000, args.baseline or ROOT
    if args.baseline is None:
        parser.error("--baseline TREE is required")
    baseline = args.baseline.resolve()
    print(f"# examples/jax_trajopt end to end: this tree ({ROOT}) against {baseline}; {args.rounds} rounds "
          f"alternating; {args.samples} Monte Carlo samples; {'warm' if args.warm else 'cold'} runs; Python "
          f"{platform.python_version()}, {os.cpu_count()} cores; load average before: {load_average()}\n")
    trees = {"this tree": ROOT, "baseline": baseline}
    runs = {name: [] for name in trees}
    cold = {}
    with tempfile.TemporaryDirectory() as tmp:
        for round_number in range(args.rounds + (1 if args.warm else 0)):
            order = list(trees) if round_number % 2 == 0 else list(trees)[::-1]
            for name in order:
                key = name.replace(" ", "_")
                generated = Path(tmp) / (key if args.warm else f"{key}_{round_number}")
                cache = Path(tmp) / f"{key}_jax_cache" if args.warm else None
                result = run_example(trees[name], args.samples, generated, cache)
                if not result["ok"]:
                    print(f"{name}: the example failed\n{result['output']}")
                    return 1
                if args.warm and name not in cold:
                    cold[name] = result   # the run that filled its generated directory and cache
                else:
                    runs[name].append(result)
                print(f"round {round_number + 1}: {name} {result['cpu']:.2f} s CPU, {result['wall']:.2f} s wall "
                      f"(load {load_average()}){' (cold: fills the cache)' if cold.get(name) is result else ''}")
                sys.stdout.flush()
    print()
    medians = {name: {key: statistics.median(run[key] for run in values) for key in ("cpu", "wall")}
               for name, values in runs.items()}
    print("| tree | runs | CPU s (median) | wall s (median) |")
    print("|---|---:|---:|---:|")
    for name, tree in trees.items():
        label = f"{name} {tree}" + (" (warm)" if args.warm else "")
        print(f"| {label} | {len(runs[name])} | {medians[name]['cpu']:.2f} | {medians[name]['wall']:.2f} |")
    for name, result in cold.items():
        print(f"| {name} (cold, the first run) | 1 | {result['cpu']:.2f} | {result['wall']:.2f} |")
    print()
    this, base = medians["this tree"], medians["baseline"]
    cpu, wall = this["cpu"] / base["cpu"], this["wall"] / base["wall"]
    print(f"this tree / baseline{' (warm)' if args.warm else ''}: CPU {cpu:.2f}x, wall {wall:.2f}x (goal: under "
          f"0.5x): {'met' if cpu < 0.5 else 'not met'} in CPU, {'met' if wall < 0.5 else 'not met'} in wall")
    if cold:
        print(f"cold first runs, this tree / baseline: CPU {cold['this tree']['cpu'] / cold['baseline']['cpu']:.2f}x, "
              f"wall {cold['this tree']['wall'] / cold['baseline']['wall']:.2f}x")
    print(f"load average after: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
