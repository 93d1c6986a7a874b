"""Build a bench case once and pickle its MomentSystem, for the scripts that take pickled systems
(bench_gcc.py --system, bench_python_import.py --pickles): the central car at order 8 takes minutes of CPU and
several GB to build, its pickle seconds to load.

    PYTHONPATH=$PWD python bench/pickle_system.py car8 --central -o car8central.pkl [--max-seconds 3600]

CASE is one of bench_jax.py's cases (`car2`..`car10`: the paper's car with every moment of x, y up to that
order; `bicycle`) or a spec file. Prints the build's CPU seconds and peak memory.
"""
from __future__ import annotations

import argparse
import pickle
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_jax import spec_text  # noqa: E402
from treeringc import Options, build_system, load_spec_text  # noqa: E402
from treeringc.options import Budget  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case")
    parser.add_argument("--central", action="store_true", help="central coordinates (default: raw)")
    parser.add_argument("-o", "--output", required=True, type=Path)
    parser.add_argument("--max-seconds", type=float, default=3600.0)
    args = parser.parse_args(argv)
    sys.setrecursionlimit(100000)   # a MomentSystem's expression trees are deep: pickling recurses through them
    started = time.process_time()
    spec = load_spec_text(spec_text(args.case).encode(), f"{Path(args.case).stem}.yaml")
    system = build_system(spec, Options(central=args.central, budget=Budget(max_seconds=args.max_seconds)))
    seconds = time.process_time() - started
    with open(args.output, "wb") as stream:
        pickle.dump(system, stream, protocol=pickle.HIGHEST_PROTOCOL)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"{args.case} ({'central' if args.central else 'raw'}): {system.n_moments} moments, built in "
          f"{seconds:.1f} s CPU, peak {peak:.0f} MB; wrote {args.output}")


if __name__ == "__main__":
    main()
