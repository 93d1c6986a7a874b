"""Compile at scale: seconds, moments, generated sizes and peak memory versus moment order.

    PYTHONPATH=$PWD python bench/bench_compile.py                      # car and diffdrive, orders 2-8
    PYTHONPATH=$PWD python bench/bench_compile.py --repeat 3           # best of 3 (what docs/scale.md shows)
    PYTHONPATH=$PWD python bench/bench_compile.py --family car --orders 2-10
    PYTHONPATH=$PWD python bench/bench_compile.py --family car --orders 6 --gcc   # + gcc -O2 of the C
    PYTHONPATH=$PWD python bench/bench_compile.py --family car --orders 8 --central --baseline /work/main

`--central` times the central coordinates (the compiler's default; the shift to them counted in the
completion), `--baseline TREE` the same stages with another checkout's treeringc too, alternately run by run,
and prints the ratios baseline / this tree (CLI runs are skipped then).

For every (family, order) a fresh interpreter runs the stages in process (load+lift, completion, IR,
rendering per language) and reports its peak resident memory (ru_maxrss); then `treeringc compile --lang L`
is timed end to end as a user runs it (interpreter start and imports included). The growth law is a
least-squares line through log(seconds) against log(moments) over the orders with at least 100 moments,
where fixed costs no longer dominate; it is fitted to the in-process times (the CLI times carry 0.5-0.8 s
of start-up and the machine's noise). On a shared machine times vary by tens of percent between runs. Output: Markdown tables on stdout.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LANGUAGES = ("python", "c", "cpp")
FAMILIES = {
    "car": (ROOT / "specs" / "dubins.yaml", "x, y"),
    "diffdrive": (HERE / "specs" / "diffdrive.yaml", "x, y"),
    "unicycle3d": (HERE / "specs" / "unicycle3d.yaml", "x, y, z"),
}
DEFAULT_ORDERS = {"car": "2-8", "diffdrive": "2-8", "unicycle3d": "2-4"}
FIT_MIN_MOMENTS = 100


def spec_text(family: str, order: int) -> str:
    path, variables = FAMILIES[family]
    text = path.read_text()
    text = re.sub(r"^moments:.*$", f"moments: [{{order: {order}, of: [{variables}]}}]", text, flags=re.M)
    return re.sub(r"^name: .*$", f"name: {family}_o{order}", text, flags=re.M)


def worker(spec_path: str, languages, central: bool = False) -> None:
    """Runs in a child interpreter: stage times, sizes and the peak RSS of this process, as JSON."""
    sys.path.insert(0, str(HERE))
    from stages import run_stages

    system, times, sizes = run_stages(spec_path, languages, central=central)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"moments": len(system.moments), "times": times, "sizes": sizes,
                      "peak_mib": usage.ru_maxrss / 1024, "terms": sum(len(u) for u in system.updates),
                      "cpu": usage.ru_utime + usage.ru_stime}))


def _environment(root: Path = ROOT):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _stage_run(spec: Path, languages, central: bool, root: Path = ROOT) -> dict:
    out = subprocess.run([sys.executable, __file__, "--worker", str(spec), *(["--central"] if central else []),
                          *languages], check=True, capture_output=True, text=True, env=_environment(root))
    return json.loads(out.stdout)


def _best(row, run):
    """The best time of each stage over runs (the least disturbed by other load), the largest peak memory."""
    if row is None:
        return run
    row["times"] = {k: min(v, run["times"][k]) for k, v in row["times"].items()}
    row["peak_mib"] = max(row["peak_mib"], run["peak_mib"])
    row["cpu"] = min(row["cpu"], run["cpu"])
    return row


def measure(family: str, order: int, languages, directory: Path, repeat: int = 1, central: bool = False) -> dict:
    """The best of `repeat` fresh runs for every time (the least disturbed by other load), the largest
    peak memory."""
    spec = directory / f"{family}_o{order}.yaml"
    spec.write_text(spec_text(family, order))
    row = None
    for _ in range(repeat):
        row = _best(row, _stage_run(spec, languages, central))
    row["cli"] = {}
    for language in languages:
        target = directory / f"{family}_o{order}_{language}"
        runs = []
        for _ in range(repeat):
            shutil.rmtree(target, ignore_errors=True)
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "treeringc.cli", "compile", "--lang", language, str(spec),
                            *(["--central"] if central else []), "--max-seconds", "1000000", "-o", str(target)],
                           check=True, env=_environment(), stdout=subprocess.DEVNULL)
            runs.append(time.perf_counter() - start)
        row["cli"][language] = min(runs)
    return row


def compare(family: str, order: int, languages, directory: Path, baseline: Path, repeat: int,
            central: bool) -> None:
    """The stages in this tree and in `baseline`, run by run alternately (a busy machine slows both alike),
    best of `repeat`: a Markdown table of seconds and the ratios baseline / this tree."""
    spec = directory / f"{family}_o{order}.yaml"
    spec.write_text(spec_text(family, order))
    rows = {"baseline": None, "this tree": None}
    for _ in range(repeat):
        rows["baseline"] = _best(rows["baseline"], _stage_run(spec, languages, central, baseline))
        rows["this tree"] = _best(rows["this tree"], _stage_run(spec, languages, central))
    stages = list(rows["this tree"]["times"])
    print(f"\n### {family} order {order}, {'central' if central else 'raw'} coordinates: "
          f"{rows['this tree']['moments']} moments (baseline {baseline}; best of {repeat})\n")
    print("| tree | " + " | ".join(f"{s} s" for s in stages) + " | total s | process CPU s | peak MiB |")
    print("|" + "---|" * (len(stages) + 4))
    for name, row in rows.items():
        t = row["times"]
        print(f"| {name} | " + " | ".join(f"{t[s]:.3f}" for s in stages)
              + f" | {sum(t.values()):.3f} | {row['cpu']:.2f} | {row['peak_mib']:.0f} |")
    base, this = rows["baseline"]["times"], rows["this tree"]["times"]
    print("| baseline / this tree | " + " | ".join(f"{base[s] / this[s]:.2f}x" for s in stages)
          + f" | {sum(base.values()) / sum(this.values()):.2f}x | "
          f"{rows['baseline']['cpu'] / rows['this tree']['cpu']:.2f}x | |")
    print("\n(stage times are wall seconds; process CPU is the child's user + system time, imports included: "
          "the steadier figure on a loaded machine)")
    if rows["baseline"]["moments"] != rows["this tree"]["moments"]:
        print(f"\n(the baseline found {rows['baseline']['moments']} moments)")


def gcc_compile(family: str, order: int, directory: Path) -> str:
    """gcc -O2 on the generated C (warnings as errors, as the tests build it): seconds and peak memory."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return "gcc not found"
    target = directory / f"{family}_o{order}_c"
    (source,) = sorted(target.glob("*.c"))
    command = [gcc, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", source.name,
               "-o", "/dev/null"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=target)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    memory = f"{peak / 1024:.0f} MiB" if peak > before else f"<= {before / 1024:.0f} MiB (not above earlier children)"
    return (f"{family} order {order}: gcc -O2 of {source.name} ({source.stat().st_size / 1e6:.1f} MB): "
            f"{seconds:.1f} s, peak {memory}")


def fit(points):
    """Slope and intercept of log(seconds) against log(moments)."""
    xs = [math.log(m) for m, _ in points]
    ys = [math.log(s) for _, s in points]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    return slope, my - slope * mx


def parse_orders(text: str):
    if "-" in text:
        low, high = text.split("-")
        return list(range(int(low), int(high) + 1))
    return [int(part) for part in text.split(",")]


def report(family: str, rows, languages) -> None:
    print(f"\n### {family}\n")
    print("| order | moments | terms | load+lift s | completion s | IR s | "
          + " | ".join(f"render {lang} s" for lang in languages) + " | "
          + " | ".join(f"CLI {lang} s" for lang in languages) + " | "
          + " | ".join(f"{lang} MB" for lang in languages) + " | peak MiB |")
    print("|" + "---|" * (6 + 3 * len(languages) + 1))
    for order, row in rows:
        t = row["times"]
        cells = [str(order), str(row["moments"]), str(row["terms"]), f"{t['load_lift']:.3f}",
                 f"{t['completion']:.3f}", f"{t['ir']:.3f}"]
        cells += [f"{t[f'render_{lang}']:.3f}" for lang in languages]
        cells += [f"{row['cli'][lang]:.2f}" for lang in languages]
        cells += [f"{row['sizes'][lang] / 1e6:.2f}" for lang in languages]
        cells.append(f"{row['peak_mib']:.0f}")
        print("| " + " | ".join(cells) + " |")
    points = [(row["moments"], row) for _, row in rows if row["moments"] >= FIT_MIN_MOMENTS]
    if len(points) >= 2:
        print()
        series = {"completion": lambda r: r["times"]["completion"],
                  "in-process total (all stages, all languages)": lambda r: sum(r["times"].values())}
        for label, value in series.items():
            slope, intercept = fit([(m, value(r)) for m, r in points])
            print(f"- {label}: seconds ~ {math.exp(intercept):.3g} * moments^{slope:.2f} "
                  f"(fit over {len(points)} orders with >= {FIT_MIN_MOMENTS} moments)")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        central = "--central" in sys.argv
        worker(sys.argv[2], tuple(a for a in sys.argv[3:] if a != "--central"), central)
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", choices=sorted(FAMILIES) + ["all"], default="all",
                        help="all = car and diffdrive")
    parser.add_argument("--orders", help="e.g. 2-8 or 4,6 (default per family)")
    parser.add_argument("--languages", default=",".join(LANGUAGES))
    parser.add_argument("--gcc", action="store_true", help="also time gcc -O2 on the generated C of each "
                        "order >= 4 (slow: minutes at order 6)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per measurement; the best time is kept")
    parser.add_argument("--keep", type=Path, help="keep the specs and generated files in this directory")
    parser.add_argument("--central", action="store_true", help="central coordinates (the compiler's default); "
                        "without it the stages are timed in raw coordinates")
    parser.add_argument("--baseline", type=Path, help="another checkout (e.g. /work/main): its stages timed "
                        "alternately with this tree's, and the ratios printed (no CLI runs)")
    args = parser.parse_args()
    languages = tuple(args.languages.split(","))
    families = ["car", "diffdrive"] if args.family == "all" else [args.family]
    directory = args.keep or Path(tempfile.mkdtemp(prefix="treeringc-bench-"))
    directory.mkdir(parents=True, exist_ok=True)
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores; times in seconds, sizes in MB (10^6 bytes)")
    gcc_lines = []
    for family in families:
        rows = []
        for order in parse_orders(args.orders or DEFAULT_ORDERS[family]):
            if args.baseline is not None:
                compare(family, order, languages, directory, args.baseline.resolve(), args.repeat, args.central)
                continue
            rows.append((order, measure(family, order, languages, directory, args.repeat, args.central)))
            print(f"  {family} order {order}: {rows[-1][1]['moments']} moments", file=sys.stderr)
            if args.gcc and "c" in languages and order >= 4:
                gcc_lines.append(gcc_compile(family, order, directory))
                print("  " + gcc_lines[-1], file=sys.stderr)
        if rows:
            report(family, rows, languages)
    if gcc_lines:
        print("\n### gcc\n")
        for line in gcc_lines:
            print(f"- {line}")
    if args.keep is None:
        shutil.rmtree(directory, ignore_errors=True)


if __name__ == "__main__":
    main()
