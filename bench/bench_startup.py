"""Start-up of `treeringc compile` as a process: a fresh compile, an up-to-date compile and `--check`, against
the old path measured in the same run (`--force`: compile everything, as every run did before the stamp check).

Run: python bench/bench_startup.py [--repeat N] [--spec FILE] [--smoke]
Prints, per target language, the median wall and CPU time of each case over N fresh processes, the ratio of
the old path to the new one, and which of SymPy / numpy / Jinja each case imported. Goal (issue 17): an
up-to-date compile and --check under 0.3 s, without SymPy. First it prints a forced compile's CPU time against
`import sympy` (issue 29: at most 1.2x), with Jinja's compiled templates cached and without, and the CPU of
importing alone every module that compile loads (its floor while SymPy is imported).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("sympy", "numpy", "jinja2")
PROBE = ("import json, sys\nfrom treeringc.cli import run\ncode = run(sys.argv[1:])\n"
         f"sys.stderr.write(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)) + '\\n')\n"
         "sys.exit(code)\n")


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(args, environment=None, probe=PROBE) -> tuple:
    """(wall seconds, CPU seconds, heavy modules imported) of one fresh process."""
    cpu, started = _children_cpu(), time.perf_counter()
    merged = dict(os.environ, PYTHONHASHSEED="0", **(environment or {}))
    result = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True,
                            env={k: v for k, v in merged.items() if v is not None})
    elapsed, cpu = time.perf_counter() - started, _children_cpu() - cpu
    if result.returncode not in (0, 1):
        raise SystemExit(f"failed: {' '.join(args)}\n{result.stderr}")
    if probe is not PROBE:
        return elapsed, cpu, []
    return elapsed, cpu, json.loads(result.stderr.strip().splitlines()[-1])


def measure(args, repeat: int, before=None, environment=None, probe=PROBE) -> dict:
    """Median wall time and median CPU time (user + system: what the process costs, less sensitive than
    wall time to other load on the machine)."""
    walls, cpus, imported = [], [], []
    for _ in range(repeat):
        if before:
            before()
        wall, cpu, imported = timed(args, environment, probe)
        walls.append(wall)
        cpus.append(cpu)
    return {"median": statistics.median(walls), "cpu": statistics.median(cpus), "imported": imported}


def forced_against_sympy(args) -> None:
    """Issue 29's goal: a forced compile (C) at most 1.2x the CPU of `import sympy`, with Jinja's compiled
    templates cached from an earlier run (the warm case, every run after the first) and without the cache.
    Python's bytecode of treeringc is cached first, as an installed package has it (SymPy's is): under
    PYTHONDONTWRITEBYTECODE=1 a checkout without __pycache__ compiles every module from source at each start,
    about 0.5 s of CPU more (2.7x instead of 1.5x in one run)."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        command = ["compile", args.spec, "--lang", "c", "-o", out, "--force", "-q"]
        timed(command, {"PYTHONDONTWRITEBYTECODE": None, "TREERINGC_CACHE_DIR": ""})   # writes __pycache__
        sympy = measure([], args.repeat, probe="import sympy")
        print(f"import sympy: {sympy['cpu']:.3f} s CPU (median of {args.repeat})")
        for label, environment in (("template cache warm", {"TREERINGC_CACHE_DIR": cache}),
                                   ("no template cache", {"TREERINGC_CACHE_DIR": ""})):
            if not args.smoke:   # (--smoke's figures mean nothing: its one run of each is the cold one)
                timed(command, environment)   # fills the cache (warm case)
            figures = measure(command, args.repeat, environment=environment)
            ratio = figures["cpu"] / sympy["cpu"]
            print(f"compile --force --lang c ({label}): {figures['cpu']:.3f} s CPU = {ratio:.2f}x import sympy; "
                  f"goal <= 1.2x: {'met' if ratio <= 1.2 else 'MISSED'}")
        loaded = modules_loaded_by(command)
        for label, names in (("every module it loads", loaded),
                             ("its third-party modules alone: SymPy's, Jinja, YAML, click",
                              [name for name in loaded if name.split(".")[0] != "treeringc"])):
            floor = measure([], args.repeat, probe=import_probe(names))
            print(f"imports alone of a forced compile, {label} (no work): {floor['cpu']:.3f} s CPU = "
                  f"{floor['cpu'] / sympy['cpu']:.2f}x import sympy")


def modules_loaded_by(command) -> list:
    """The modules a forced compile has loaded when it ends, in the order they were loaded."""
    listing = (f"import sys\nfrom treeringc.cli import run\nrun({command!r})\n"
               "print('\\n'.join(name for name in sys.modules if not name.startswith('__')))\n")
    result = subprocess.run([sys.executable, "-c", listing], capture_output=True, text=True, check=True,
                            env=dict(os.environ, PYTHONHASHSEED="0", TREERINGC_CACHE_DIR=""))
    return [name for name in result.stdout.split() if name]


def import_probe(names) -> str:
    """A probe that imports `names` in order and does no work: the floor under a compile that loads them (the
    1.2x goal cannot be met while its third-party imports alone cost more)."""
    return ("import importlib\n"
            f"for name in {names!r}:\n"
            "    try:\n        importlib.import_module(name)\n"
            "    except Exception:\n        pass\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--spec", default=str(ROOT / "specs" / "dubins.yaml"))
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args()
    languages = ("c",) if args.smoke else ("python", "c", "cpp")
    if args.smoke:
        args.repeat = 1
    forced_against_sympy(args)
    baseline = measure(["--version"], args.repeat)
    print(f"floor, interpreter + click (treeringc --version): {baseline['median']:.3f} s wall, "
          f"{baseline['cpu']:.3f} s CPU (medians of {args.repeat})")
    print(f"{'target':8s} {'case':34s} {'wall':>8s} {'CPU':>8s}  imports")
    for language in languages:
        with tempfile.TemporaryDirectory() as out:
            base = ["compile", args.spec, "--lang", language, "-o", out]

            def clear():
                for name in os.listdir(out):
                    os.unlink(os.path.join(out, name))

            cases = {
                "fresh compile (no outputs)": measure(base, args.repeat, clear),
                "up-to-date compile": measure(base, args.repeat),
                "--check (up to date)": measure(base + ["--check"], args.repeat),
                "old path: compile --force": measure(base + ["--force"], args.repeat),
                "old path: --check --force": measure(base + ["--check", "--force"], args.repeat),
            }
            for name, figures in cases.items():
                print(f"{language:8s} {name:34s} {figures['median']:7.3f}s {figures['cpu']:7.3f}s  "
                      f"{','.join(figures['imported']) or '-'}")
            for clock in ("median", "cpu"):
                old, new = cases["old path: compile --force"][clock], cases["up-to-date compile"][clock]
                old_check, check = cases["old path: --check --force"][clock], cases["--check (up to date)"][clock]
                print(f"{language:8s} {'wall' if clock == 'median' else 'CPU'}: up-to-date compile {old / new:.1f}x "
                      f"faster than the old path, --check {old_check / check:.1f}x; goal < 0.3 s: "
                      f"{'met' if max(new, check) < 0.3 else 'MISSED'}")


if __name__ == "__main__":
    main()
