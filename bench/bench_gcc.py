"""gcc -O2 on large generated C files: CPU seconds and peak memory against the issue-29 goal (10 s, 1 GiB).

    PYTHONPATH=$PWD python bench/bench_gcc.py [--cases chain96 car9] [--baseline] [--smoke]

Cases: `chain96`, a 96-state linear chain x_i: 0.5 x_i + 0.1 x_{i-1} + w with normal initial laws and every
moment of order <= 2 (4752 moments), raw and central; `car9`, the paper's car (specs/dubins.yaml) with every
moment of x, y up to order 9 (2967 moments, raw; `car9central`, `car8central`: central coordinates). Each generated .c is compiled by `gcc -O2 -std=c99 -Wall
-Wextra -Werror -pedantic -c` in a child that reports its own child's CPU time (user + system) and peak
resident memory (getrusage), so each figure is one compile's. `--baseline` also compiles the same file with
the start functions straight-line (c_start_tables off, as before issue 29) in the same run and prints the
ratio; it costs about a minute of gcc for chain96. `--smoke` runs an 8-chain and the order-2 car only.

`--system FILE.pkl` adds a case of a pickled MomentSystem (sys.setrecursionlimit(100000) before loading; the
central car at order 8 takes 5-25 CPU minutes to build, its pickle seconds to load; bench/pickle_system.py
writes one), rendered with the table
step (`--central` for central coordinates). `--cpp` also compiles the C++ header (`g++ -O2 -std=c++17 -Wall
-Wextra -Werror -pedantic` on a file that includes it and instantiates propagate and step_batch for double).
`--numeric-baseline` also compiles the same files with every table as numeric initialisers (c_blob.BLOB_ABOVE
infinite: the form before the byte tables) and prints the ratio. `--checkout-baseline DIR` compiles the same
system as another checkout (e.g. /work/main) renders it (a fresh interpreter with DIR's treeringc; the system
pickled for it), each compile `--rounds` times alternately with this tree's, and prints the medians and the ratio.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from treeringc import build_system, load_spec_text, render
from treeringc.backends.shared import c_blob, c_start_tables
from treeringc.options import Budget, Options

ROOT = Path(__file__).resolve().parent.parent
GOAL_SECONDS, GOAL_MIB = 10.0, 1024.0
MEASURE = ("import json, resource, subprocess, sys\n"
           "subprocess.run(sys.argv[1:], check=True)\n"
           "usage = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
           "print(json.dumps([usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024]))\n")


def chain(n: int) -> str:
    lines = "".join(f"  x{i}: 0.5*x{i}{f' + 0.1*x{i - 1}' if i else ''} + w\n" for i in range(n))
    laws = "".join(f"  x{i}: {{dist: normal, mean: 0.1, std: 0.5}}\n" for i in range(n))
    names = ", ".join(f"x{i}" for i in range(n))
    return (f"treeringc: 1\nname: chain{n}\nstates:\n{lines}disturbances:\n  w: {{dist: normal, std: 1}}\n"
            f"initial:\n{laws}moments: [{{order: 2, of: [{names}]}}]\n")


def car(order: int) -> str:
    text = (ROOT / "specs" / "dubins.yaml").read_text()
    text = re.sub(r"^moments:.*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)
    return re.sub(r"^name: .*$", f"name: car_o{order}", text, flags=re.M)


# name -> (spec text, coordinates compiled); the order-9 car's central completion takes far longer than its raw
# one (the order-8 car's: over 25 CPU minutes and 5 GB on a loaded machine), so it is a case of its own
CASES = {"chain96": (lambda: chain(96), (False, True)), "car9": (lambda: car(9), (False,)),
         "car9central": (lambda: car(9), (True,)), "car8central": (lambda: car(8), (True,)),
         "chain8": (lambda: chain(8), (False, True)), "car2": (lambda: car(2), (False, True))}


def gcc(source: Path) -> tuple:
    """(CPU seconds, peak MiB) of gcc -O2 on `source`."""
    command = [shutil.which("gcc"), "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
               source.name, "-o", "/dev/null"]
    result = subprocess.run([sys.executable, "-c", MEASURE, *command], cwd=source.parent, check=True,
                            capture_output=True, text=True)
    return tuple(json.loads(result.stdout))


def gxx(header: Path, system) -> tuple:
    """(CPU seconds, peak MiB) of g++ -O2 on a file that includes `header` and instantiates its step for double."""
    source = header.parent / f"use_{header.stem}.cpp"
    n = system.name
    coeffs, c = (f"const {n}::coeffs<double> *c, ", "c, ") if system.parameters else ("", "")
    conversions = f"    {n}::to_raw(m, out);\n    {n}::from_raw(m, out);\n" if system.central else ""
    signature = f"void use_{n}({coeffs}const double *m, const double *u, double *out, std::size_t n)"
    source.write_text(f'#include "{header.name}"\n{signature};\n{signature}\n'
                      f"{{\n    (void){n}::step_batch({c}n, m, u, out);\n    (void){n}::propagate({c}m, n, u, out);\n"
                      f"{conversions}}}\n")
    command = [shutil.which("g++"), "-O2", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
               source.name, "-o", "/dev/null"]
    result = subprocess.run([sys.executable, "-c", MEASURE, *command], cwd=source.parent, check=True,
                            capture_output=True, text=True)
    return tuple(json.loads(result.stdout))


# Run by a fresh interpreter of another checkout: render a pickled system as bench_gcc's --system does.
CHECKOUT_RENDER = """import pickle, sys
sys.setrecursionlimit(100000)
from treeringc import render
from treeringc.options import Options
path, target, out, central, style = sys.argv[1:6]
system = pickle.load(open(path, "rb"))
for generated in render(system, target, options=Options(central=central == "1", step_style=style)):
    open(out + "/" + generated.name, "w").write(generated.content)
"""


def write_checkout(tree: Path, system, options: Options, directory: Path, target: str) -> Path:
    """The file of `system` as checkout `tree` renders it."""
    directory.mkdir(parents=True, exist_ok=True)
    pickled = directory / "system.pkl"
    with open(pickled, "wb") as stream:
        pickle.dump(system, stream, protocol=pickle.HIGHEST_PROTOCOL)
    environment = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run([sys.executable, "-c", CHECKOUT_RENDER, str(pickled), target, str(directory),
                    "1" if options.central else "0", options.step_style], env=environment, check=True,
                   cwd=directory)   # not this tree's directory: `python -c` puts the working directory first on the path
    pickled.unlink()
    return directory / f"{system.name}.{'c' if target == 'c' else 'hpp'}"


def write_c(system, options: Options, directory: Path, straight_starts: bool, target: str = "c",
            numeric: bool = False) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    chosen, blob_above = c_start_tables.chosen, c_blob.BLOB_ABOVE
    if straight_starts:   # the start functions as they were before issue 29
        c_start_tables.chosen = lambda *args: False
    if numeric:           # every table as numeric initialisers, as before the byte tables
        c_blob.BLOB_ABOVE = float("inf")
    try:
        files = render(system, target, options=options)
    finally:
        c_start_tables.chosen, c_blob.BLOB_ABOVE = chosen, blob_above
    for generated in files:
        (directory / generated.name).write_text(generated.content)
    return directory / f"{system.name}.{'c' if target == 'c' else 'hpp'}"


SWEEP = (1000, 4000, 16000, 64000, 256000)
SWEEP_SOURCE = """{tables}
double sweep(const double *v);
double sweep(const double *v)
{{
    double s = 0.0;
    size_t k;
    for (k = 0; k < {n}; ++k) s += {coefficient} * v[{index}];
    return s;
}}
"""


def blob_sweep(scratch: Path, rounds: int = 3) -> None:
    """gcc -O2 on one loop over a table of n doubles and n indices, numeric against bytes (the two in turn, the
    median of `rounds`): what c_blob.BLOB_ABOVE is chosen from."""
    print("| elements | numeric gcc s | bytes gcc s | numeric / bytes |")
    print("|---|---|---|---|")
    kept = c_blob.BLOB_ABOVE
    for n in SWEEP:
        sources = []
        for blob_above in (float("inf"), 0):
            c_blob.BLOB_ABOVE = blob_above
            tables = c_blob.Tables("c", "sweep")
            coefficient = tables.make("sweep_coefficient_", "double", n, [repr(1.0 / (1 + k)) for k in range(n)])
            index = tables.make("sweep_index_", "unsigned short", n, [str(k * 7919 % 1000) for k in range(n)])
            body = SWEEP_SOURCE.format(tables="\n".join(t.declaration("static const") for t in (coefficient, index)),
                                       n=n, coefficient=coefficient.at("k"), index=index.at("k"))
            source = scratch / f"sweep_{n}_{'bytes' if blob_above == 0 else 'numbers'}.c"
            source.write_text("#include <stddef.h>\n#include <stdint.h>\n#include <string.h>\n" + tables.loaders_text() + body)
            sources.append(source)
        c_blob.BLOB_ABOVE = kept
        times = [[], []]
        for _ in range(rounds):
            for k, source in enumerate(sources):
                times[k].append(gcc(source)[0])
        numeric, blob = (sorted(t)[len(t) // 2] for t in times)
        print(f"| {n} | {numeric:.2f} | {blob:.2f} | {numeric / blob:.1f}x |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["chain96", "car9"], choices=sorted(CASES))
    parser.add_argument("--baseline", action="store_true", help="also compile straight-line starts (slow)")
    parser.add_argument("--smoke", action="store_true", help="tiny cases only (tests/test_bench_smoke.py)")
    parser.add_argument("--max-seconds", type=float, default=600.0, help="treeringc's completion budget per case")
    parser.add_argument("--system", nargs="+", default=[], metavar="PICKLE", help="pickled MomentSystems to compile")
    parser.add_argument("--central", action="store_true", help="--system: render in central coordinates")
    parser.add_argument("--cpp", action="store_true", help="also compile the C++ header with g++")
    parser.add_argument("--numeric-baseline", action="store_true",
                        help="also compile every table as numeric initialisers (slow: minutes past 1000 moments)")
    parser.add_argument("--blob-sweep", action="store_true", help="gcc on numeric against byte tables by size")
    parser.add_argument("--checkout-baseline", type=Path, metavar="DIR",
                        help="also compile the files another checkout renders, alternately with this tree's")
    parser.add_argument("--rounds", type=int, default=3, help="--checkout-baseline: compiles of each, medians kept")
    args = parser.parse_args()
    if shutil.which("gcc") is None:
        raise SystemExit("gcc not found")
    if args.blob_sweep:
        with tempfile.TemporaryDirectory() as scratch:
            blob_sweep(Path(scratch))
        return
    cases = ["chain8", "car2"] if args.smoke else [] if args.system and args.cases == ["chain96", "car9"] else args.cases
    print(f"-O2 -c, CPU seconds (user + system) and peak MiB; goal <= {GOAL_SECONDS:g} s and {GOAL_MIB:g} MiB; "
          f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print("| case | form | file | moments | treeringc s | MB | compiler s | peak MiB | goal | baseline s | MiB | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")

    def measured(name: str, central: bool, system, options: Options, seconds_taken: float, scratch: str) -> None:
        for target in ("c", "cpp") if args.cpp or args.smoke else ("c",):
            compiler = gcc if target == "c" else (lambda path: gxx(path, system))
            source = write_c(system, options, Path(scratch) / f"{name}_{central}_{target}", False, target)
            baseline = ["-", "-", "-"]
            if args.checkout_baseline:
                old = write_checkout(args.checkout_baseline.resolve(), system, options,
                                     Path(scratch) / f"{name}_{central}_{target}_checkout", target)
                pairs = [(compiler(old), compiler(source)) for _ in range(args.rounds)]
                (old_seconds, old_mib), (seconds, mib) = [
                    (sorted(p[k][0] for p in pairs)[len(pairs) // 2], max(p[k][1] for p in pairs)) for k in (0, 1)]
                baseline = [f"{old_seconds:.1f}", f"{old_mib:.0f}", f"{old_seconds / seconds:.2f}x"]
                print(f"  {target}: checkout {old.stat().st_size / 1e6:.1f} MB, "
                      + ", ".join(f"{a[0]:.1f}/{b[0]:.1f} s" for a, b in pairs) + " (checkout/this tree)", flush=True)
            else:
                seconds, mib = compiler(source)
            verdict = "ok" if seconds <= GOAL_SECONDS and mib <= GOAL_MIB else "MISSED"
            if args.baseline or args.numeric_baseline:
                old = write_c(system, options, Path(scratch) / f"{name}_{central}_{target}_old",
                              straight_starts=args.baseline, target=target, numeric=args.numeric_baseline)
                old_seconds, old_mib = compiler(old)
                baseline = [f"{old_seconds:.1f}", f"{old_mib:.0f}", f"{old_seconds / seconds:.1f}x"]
            print(f"| {name} | {'central' if central else 'raw'} | {source.name} | {system.n_moments} | "
                  f"{seconds_taken:.1f} | {source.stat().st_size / 1e6:.1f} | {seconds:.1f} | {mib:.0f} | {verdict} | "
                  + " | ".join(baseline) + " |", flush=True)

    with tempfile.TemporaryDirectory() as scratch:
        for name in cases:
            text, coordinates = CASES[name]
            for central in coordinates:
                options = Options(central=central, budget=Budget(max_seconds=args.max_seconds))
                started = time.process_time()
                system = build_system(load_spec_text(text().encode(), f"{name}.yaml"), options)
                measured(name, central, system, options, time.process_time() - started, scratch)
        sys.setrecursionlimit(100000)   # a pickled MomentSystem's expression trees are deep
        for path in args.system:
            started = time.process_time()
            with open(path, "rb") as stream:
                system = pickle.load(stream)
            options = Options(central=args.central, step_style="table")
            measured(Path(path).stem, args.central, system, options, time.process_time() - started, scratch)


if __name__ == "__main__":
    main()
