"""Large numpy modules (issue 29): the straight-line module against the one whose functions are data
(`--step-style table`, backends/shared/python_table.py), in one run: file size, import time and memory, and
the batched step against the C step_batch of the same system.

    PYTHONPATH=$PWD python bench/bench_python_import.py [--cases car4 car6 car8] [--forms raw]
        [--batch 1000] [--steps 5] [--trials 3] [--smoke]

Cases: the paper's car with every moment of x, y up to order k (`car2`..`car8`: 20, 145, 607, 1846 moments
raw). Per module: its size in MB; the CPU seconds and the growth of the peak resident memory (MB) of
importing it in a fresh interpreter after numpy (`python -c "import numpy; ...; import module"`, best of
TRIALS, Python's bytecode cache off, so every import compiles the source as a first import does); and
microseconds of CPU per trajectory-step of one trajectory's `propagate` (best of TRIALS), and of `propagate`
over BATCH trajectories (each its own start) for STEPS steps against the C step_batch (gcc -O2 -march=native,
`--step-style auto`, called through ctypes in this process) over the same batch: the two alternate for
TRIALS rounds, and the table prints their medians and the median of the rounds' ratios (a loaded machine
slows both alike). A table module's batch goes through SciPy's sparse product when SciPy is importable (its
`USE_SCIPY`); the column "numpy alone" is the same module with USE_SCIPY = False in the same rounds, its
ratio to C in brackets. Goals (issue 29): import of the order-8 module under 0.3 s and 50 MB; the batched
numpy step within 3x of C.

    PYTHONPATH=$PWD python bench/bench_python_import.py --pickles car8central.pkl [--batch 100]
        [--tables-file-above BYTES] [--target jax]

(bench/pickle_system.py writes the pickles: `PYTHONPATH=$PWD python bench/pickle_system.py car8 --central -o
car8central.pkl`.)

The tables file (backends/tables_file.py): each pickled MomentSystem (`--pickles`, a build of the central car
takes minutes) rendered with `--step-style table` twice, its tables inline (Options(tables_file=False)) and in
the tables file beside the module (the default past python_table.TABLES_FILE_ABOVE bytes). The two alternate
for TRIALS rounds of a fresh import each (as above) and of `propagate` over BATCH trajectories for STEPS steps
in this process; the table prints medians and the median of the rounds' ratios (tables file / inline).
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_jax import c_batch_runner, import_file, problem, spec_text  # noqa: E402
from treeringc import Options, build_system, load_spec, render  # noqa: E402
from treeringc.backends.shared import python_table  # noqa: E402
from treeringc.options import Budget  # noqa: E402

# The peak resident memory of this process image: VmHWM (ru_maxrss would carry over the peak of the
# process that forked it, and the bench process holds a whole MomentSystem), else ru_maxrss.
IMPORT = """import resource, sys, time
import {prelude}
def peak_kb():
    try:
        with open("/proc/self/status") as status:
            return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
before = peak_kb()
started = time.process_time()
sys.path.insert(0, {directory!r})
import {module}
seconds = time.process_time() - started
print({{"seconds": seconds, "mb": (peak_kb() - before) / 1024.0}})
"""


def import_figures(path: Path, trials: int, prelude: str = "numpy") -> dict:
    """Best CPU seconds and peak-memory growth of importing `path` in a fresh interpreter (no bytecode cache)
    after importing `prelude` (the array libraries)."""
    runs = []
    for _ in range(trials):
        code = IMPORT.format(directory=str(path.parent), module=path.stem, prelude=prelude)
        out = subprocess.run([sys.executable, "-B", "-c", code], check=True, capture_output=True, text=True)
        runs.append(json.loads(out.stdout.strip().replace("'", '"')))
    return {"seconds": min(r["seconds"] for r in runs), "mb": min(r["mb"] for r in runs)}


def best(function, trials: int) -> float:
    times = []
    for _ in range(trials):
        started = time.process_time()
        function()
        times.append(time.process_time() - started)
    return min(times)


def rounds(functions: dict, count: int) -> dict:
    """CPU seconds of each function over `count` rounds, the functions alternating within a round."""
    times = {name: [] for name in functions}
    for _ in range(count):
        for name, function in functions.items():
            started = time.process_time()
            function()
            times[name].append(time.process_time() - started)
    return times


def written(system, options: Options, directory: Path, stem: str, language: str = "python") -> Path:
    """Render `system` into its own subdirectory `stem` of `directory` (the module and any tables file beside
    it); the module's path."""
    files = render(system, language, options=options)
    (directory / stem).mkdir()
    for generated in files:
        data = generated.content
        (directory / stem / generated.name).write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return directory / stem / files[0].name


def header(note: str, columns, alignments: str) -> None:
    """The run's note (numpy's version, the load) and a Markdown table's header: the names `columns`, and
    `alignments` l or r per column (separated by spaces)."""
    print(f"# numpy {np.__version__}; {note}; load {os.getloadavg()[0]:.1f}\n")
    print("| " + " | ".join(columns) + " |")
    print("|" + "".join("---|" if a == "l" else "---:|" for a in alignments.split()))


def tables_file_rounds(pickles, args) -> None:
    """Inline tables against the tables file, alternating (the module docstring)."""
    import pickle

    sys.setrecursionlimit(100000)
    step = f", and `propagate` over {args.batch} trajectories x {args.steps} steps" if args.target == "python" else ""
    header(f"{args.target} modules; imports in a fresh interpreter after numpy{', jax' * (args.target == 'jax')}, no "
           f"bytecode cache{step}, {args.trials} alternating rounds (medians)",
           ["system", "moments", "terms", "form", "module MB", "tables file MB", "import s", "import MB",
            "batch us/traj-step", "import ratio", "batch ratio", "same result"], "l r r l r r r r r r r l")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for pickled in pickles:
            with open(pickled, "rb") as handle:
                system = pickle.load(handle)
            terms = sum(map(len, system.updates))
            forms = {"inline": Options(central=system.central, step_style="table", tables_file=False),
                     "tables file": Options(central=system.central, step_style="table")}
            paths = {form: written(system, options, directory, f"{Path(pickled).stem}_{k}", args.target)
                     for k, (form, options) in enumerate(forms.items())}
            # the JAX modules' imports only (their batched step is bench_jax.py's)
            modules = {form: import_file(path) for form, path in paths.items()} if args.target == "python" else {}
            if modules:
                m0, u = problem(modules["inline"], system, args.batch, args.steps, rng)
            for module in modules.values():   # the first call builds what a table computes once (its CSR form)
                module.propagate(m0, 1, None if u is None else u[:1])
            imports = {form: [] for form in forms}
            batches = {form: [] for form in forms}
            results = {form: None for form in forms}
            for trial in range(args.trials):
                # which form goes first alternates too: the second of a pair ran after the first's import
                for form, path in list(paths.items())[::1 if trial % 2 == 0 else -1]:
                    imports[form].append(import_figures(path, 1, "numpy, jax" if args.target == "jax" else "numpy"))
                    started = time.process_time()
                    if modules:
                        results[form] = modules[form].propagate(m0, args.steps, u)
                    batches[form].append(time.process_time() - started)
            same = np.array_equal(results["inline"], results["tables file"]) if modules else None
            for form, path in paths.items():
                data = sum(p.stat().st_size for p in path.parent.iterdir() if p != path)
                seconds = statistics.median(r["seconds"] for r in imports[form])
                mb = statistics.median(r["mb"] for r in imports[form])
                batch_us = statistics.median(batches[form]) / (args.batch * args.steps) * 1e6
                import_ratio = statistics.median(a["seconds"] / b["seconds"]
                                                 for a, b in zip(imports[form], imports["inline"]))
                batch_ratio = statistics.median(a / b for a, b in zip(batches[form], batches["inline"]))
                batch = f"{batch_us:.1f} | {import_ratio:.2f}x | {batch_ratio:.2f}x | {'yes' if same else 'NO'}" \
                    if modules else f"- | {import_ratio:.2f}x | - | -"
                print(f"| {Path(pickled).stem} | {system.n_moments} | {terms} | {args.target} {form} | "
                      f"{path.stat().st_size / 1e6:.2f} | {data / 1e6:.2f} | {seconds:.3f} | {mb:.0f} | {batch} |")
                sys.stdout.flush()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=["car4", "car6", "car8"])
    parser.add_argument("--forms", nargs="+", choices=("raw", "central"), default=["raw"])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--styles", nargs="+", default=["straight", "table"])
    parser.add_argument("--smoke", action="store_true", help="car2 raw, tiny sizes: only checks that the script runs")
    parser.add_argument("--pickles", nargs="+", help="pickled MomentSystems: inline tables against the tables file")
    parser.add_argument("--target", choices=("python", "jax"), default="python",
                        help="with --pickles: the numpy or the JAX module (JAX: imports after `import jax` only)")
    parser.add_argument("--tables-file-above", type=int, default=None,
                        help="bytes of tables past which a module gets its tables file (python_table.TABLES_FILE_ABOVE; "
                             "0 forces one, to measure small systems)")
    args = parser.parse_args(argv)
    if args.tables_file_above is not None:
        python_table.TABLES_FILE_ABOVE = args.tables_file_above
    if args.pickles:
        tables_file_rounds(args.pickles, args)
        return 0
    if args.smoke:
        args.cases, args.forms, args.batch, args.steps, args.trials = ["car2"], ["raw"], 4, 2, 1
    header(f"batches of {args.batch} trajectories over {args.steps} steps; CPU; {args.trials} alternating rounds "
           f"(medians), imports best of {args.trials} in a fresh interpreter after numpy, no bytecode cache",
           ["case", "form", "moments", "terms", "style", "MB", "import s", "import MB", "one trajectory us/step",
            "batch us/traj-step", "numpy alone", "C step_batch us/traj-step", "numpy / C"], "l l r r l r r r r r r r r")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for case, form in itertools.product(args.cases, args.forms):
            path = directory / f"{case}.yaml"
            path.write_text(spec_text(case))
            options = Options(central=form == "central", budget=Budget(max_seconds=1800.0))
            system = build_system(load_spec(str(path)), options)
            terms = sum(map(len, system.updates))
            m0, u, c_run = None, None, None
            for style in args.styles:
                module_path = written(system, Options(central=system.central, step_style=style), directory,
                                      f"{case}_{form}_{style}")
                imported = import_figures(module_path, args.trials)
                module = import_file(module_path)
                if m0 is None:
                    m0, u = problem(module, system, args.batch, args.steps, rng)
                    c_run = c_batch_runner(system, directory, m0, u, args.steps)
                one_us = best(lambda: module.propagate(m0[0], args.steps, None if u is None else u[:, 0]),
                              args.trials) / args.steps * 1e6

                def batch(scipy=True):
                    module.USE_SCIPY = scipy
                    module.propagate(m0, args.steps, u)
                functions = {"batch": batch, "C": c_run}
                if hasattr(module, "USE_SCIPY"):
                    functions["alone"] = lambda: batch(False)
                times = rounds(functions, args.trials)
                per = {name: statistics.median(t) / (args.batch * args.steps) * 1e6 for name, t in times.items()}
                ratio = {name: statistics.median(a / c for a, c in zip(t, times["C"])) for name, t in times.items()}
                alone = f"{per['alone']:.2f}" if "alone" in per else "-"
                alone_ratio = f" ({ratio['alone']:.1f}x)" if "alone" in per else ""
                print(f"| {case} | {form} | {system.n_moments} | {terms} | {style} | "
                      f"{module_path.stat().st_size / 1e6:.2f} | {imported['seconds']:.3f} | {imported['mb']:.0f} | "
                      f"{one_us:.0f} | {per['batch']:.2f} | {alone} | {per['C']:.2f} | "
                      f"{ratio['batch']:.1f}x{alone_ratio} |")
                sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
