"""C step_batch against a naive structure-of-arrays loop, and the table step's batch against one-trajectory
propagate (issue 29).

    PYTHONPATH=$PWD python bench/bench_batch.py [--orders 2 4 6 8] [--batch 1000] [--steps 20] [--smoke]

For the paper's car (specs/dubins.yaml) with every moment of x, y up to each order (20, 145, 607 and 1846
moments at orders 2, 4, 6, 8; raw coordinates, as the naive code), one run measures at -O3 -march=native:
- `step_batch` (the style `--step-style auto` picks) over BATCH trajectories laid out as structure of arrays,
  against the loop a user would write without treeringc's emitter: for each trajectory j, every update
  relation as SymPy prints it (bench/naive_c.py: each basis moment's update expanded monomial by monomial from
  the lifted ring, disturbance moments in a struct), reading m[k * n + j];
- with `--step-style table`: `step_batch` over TABLE_BATCH trajectories against `propagate` of one trajectory,
  per trajectory-step;
and prints ns per trajectory-step and the ratios naive / step_batch and propagate / table step_batch (>= 1.0:
the goal). Both sides of a ratio alternate trial by trial; each figure is the minimum over the trials. Both
codes are checked to give the same moments (relative difference printed). `--naive-max-moments` skips the
naive loop above that size (gcc needs minutes for one straight-line function of that many terms);
`--naive-flags` compiles the naive loop (main.c) with other flags than the generated code, e.g. -O1 (the
table then says so; gcc still needed about 15 minutes for the order-6 loop at -O1 on the loaded machine, and
the order-8 one, 1846 moments, is about three times larger). `--naive-split ROWS` writes the naive loop as
one loop over the trajectories per ROWS update relations, called in turn (what a user does when gcc cannot
compile one function of thousands of relations: gcc's time grows faster than a function's size; the table
says so); `--keep DIR` leaves the programs in DIR. `--table-batch` sets the table step's batch (256: a power-of-two stride between the columns of
the structure of arrays, the hard case for the cache).

    PYTHONPATH=$PWD python bench/bench_batch.py --orders 8 --naive-max-moments 2000 \
        --naive-flags="-std=c99 -O1 -march=native"
"""
from __future__ import annotations

import argparse
import re
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from naive_c import naive_c  # noqa: E402
from treeringc import build_system, load_spec_text, render  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from c_clock import clock_head  # noqa: E402

FLAGS = ["-std=c99", "-O3", "-march=native"]
TABLE_BATCH = 256

MAIN = clock_head(for_format=True) + r"""#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"
#include "naive.h"
#define NM {P}_N_MOMENTS
#define N {batch}
#define STEPS {steps}
#define TRIALS {trials}

/* the naive loop: every update relation per trajectory, over structure of arrays */
{naive_loops}

static double *a, *b, *c, *traj;

static void start(double *soa, size_t n)
{{
    double x0[{P}_N_STATES], m[NM];
    size_t j, k, i;
    for (j = 0; j < n; ++j) {{
        for (i = 0; i < {P}_N_STATES; ++i) x0[i] = 0.1 + 0.01 * (double)((j * 7 + i) % 13);
        {name}_initial_moments(x0, m);
        for (k = 0; k < NM; ++k) soa[k * n + j] = m[k];
    }}
}}

int main(int argc, char **argv)
{{
    naive_disturbance_moments d;
    double best_gen = 1e30, best_naive = 1e30, worst = 0.0, t0;
    int trial, s;
    const int table = argc > 1;
    const size_t n = table ? {table_batch} : N;
    naive_init(&d);
    a = malloc(sizeof(double) * NM * N);
    b = malloc(sizeof(double) * NM * N);
    c = malloc(sizeof(double) * NM * N);
    traj = malloc(sizeof(double) * NM * (STEPS + 1));
    start(a, n);
    {{
        size_t k;
        {name}_step_batch(n, a, NULL, b);
        if (!table) naive_batch(n, a, &d, c);
        else {{
            double m0[NM];
            for (k = 0; k < NM; ++k) m0[k] = a[k * n];
            {name}_propagate(m0, 1, NULL, traj);
            for (k = 0; k < NM; ++k) c[k * n] = traj[NM + k];
        }}
        for (k = 0; k < NM; ++k) {{
            const double x = b[k * n], y = c[k * n];
            const double e = fabs(x - y) / (fabs(y) > 1.0 ? fabs(y) : 1.0);
            if (e > worst) worst = e;
        }}
    }}
    for (trial = 0; trial < TRIALS; ++trial) {{
        start(a, n);
        t0 = now();
        for (s = 0; s < STEPS; s += 2) {{
            {name}_step_batch(n, a, NULL, b);
            {name}_step_batch(n, b, NULL, a);
        }}
        t0 = (now() - t0) / ((double)STEPS * (double)n);
        if (t0 < best_gen) best_gen = t0;
        start(a, n);
        t0 = now();
        if (!table) {{
            for (s = 0; s < STEPS; s += 2) {{
                naive_batch(n, a, &d, b);
                naive_batch(n, b, &d, a);
            }}
        }} else {{
            size_t j, k;
            double m0[NM];
            for (j = 0; j < n; ++j) {{
                for (k = 0; k < NM; ++k) m0[k] = a[k * n + j];
                {name}_propagate(m0, STEPS, NULL, traj);
                a[j] = traj[STEPS * NM];
            }}
        }}
        t0 = (now() - t0) / ((double)STEPS * (double)n);
        if (t0 < best_naive) best_naive = t0;
    }}
    printf("generated %.6g\nbaseline %.6g\ndifference %.3g\nsink %g\n", best_gen * 1e9, best_naive * 1e9, worst, a[0]);
    return 0;
}}
"""


def car(order: int) -> str:
    text = (HERE.parent / "specs" / "dubins.yaml").read_text()
    text = re.sub(r"^moments:.*$", f"moments: [{{order: {order}, of: [x, y]}}]", text, flags=re.M)
    return re.sub(r"^name: .*$", f"name: car_o{order}", text, flags=re.M)


def naive_body(source: str) -> str:
    """The naive step's update lines, reading and writing column j of structure-of-arrays."""
    body = source[source.index("    (void)d;\n") + len("    (void)d;\n"):source.rindex("}")]
    return re.sub(r"\b(m|out)\[(\d+)\]", r"\1[\2 * n + j]", body).replace("    ", "        ", 1) \
        .replace("\n    ", "\n        ")


NAIVE_LOOP = """{attribute}static void naive_{name}(size_t n, const double *m, const naive_disturbance_moments *d, double *out)
{{
    size_t j;
    (void)m;
    (void)d;
    for (j = 0; j < n; ++j) {{
{body}
    }}
}}
"""


def naive_loops(body: str, split: int) -> str:
    """naive_batch: one loop over the trajectories with every update relation (split 0), or, with `split`
    relations per loop, one such loop per group of relations called in turn (each relation is one line of the
    body: gcc's time grows faster than the size of one function, so a user with thousands of relations would
    split them; each loop reads m and writes its rows of out, which must not be m)."""
    if not split:
        return NAIVE_LOOP.format(attribute="", name="batch", body=body.rstrip("\n"))
    lines = body.rstrip("\n").split("\n")
    groups = ["\n".join(lines[i:i + split]) for i in range(0, len(lines), split)]
    # noinline: gcc inlines a static function called once, which would make naive_batch one function again
    parts = [NAIVE_LOOP.format(attribute="__attribute__((noinline)) ", name=f"part{i}", body=group)
             for i, group in enumerate(groups)]
    calls = "".join(f"    naive_part{i}(n, m, d, out);\n" for i in range(len(groups)))
    return "".join(parts) + ("static void naive_batch(size_t n, const double *m, const naive_disturbance_moments *d, "
                             "double *out)\n{\n" + calls + "}\n")


def run(command, **kwargs) -> str:
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(map(str, command))}\n{result.stdout}{result.stderr}")
    return result.stdout


def measure(order: int, style: str, directory: Path, args, with_naive: bool) -> dict:
    directory.mkdir(parents=True, exist_ok=True)
    spec_path = directory / f"car_o{order}.yaml"
    spec_path.write_text(car(order))
    options = Options(central=False, step_style=style, budget=Budget(max_seconds=900))
    system = build_system(load_spec_text(spec_path.read_bytes(), str(spec_path)), options)
    for generated in render(system, "c", options=options):
        (directory / generated.name).write_text(generated.content)
    if with_naive:
        header, source, _ = naive_c(str(spec_path))
        body = naive_body(source)
        source = source[:source.index("void naive_step")]   # its relations are in main.c's loop
    else:
        header, source, body = ("typedef struct { double unused; } naive_disturbance_moments;\n"
                                "void naive_init(naive_disturbance_moments *d);\n"), \
            "#include \"naive.h\"\nvoid naive_init(naive_disturbance_moments *d) { d->unused = 0.0; }\n", \
            "        (void)m; (void)d; (void)out;"
    (directory / "naive.h").write_text(header)
    (directory / "naive.c").write_text(source)
    (directory / "main.c").write_text(MAIN.format(
        name=system.name, P=system.name.upper(), batch=args.batch, steps=args.steps, trials=args.trials,
        table_batch=min(args.table_batch, args.batch), naive_loops=naive_loops(body, args.naive_split)))
    executable = directory / "bench"
    objects = []
    for source_name, flags in ((f"{system.name}.c", FLAGS), ("naive.c", FLAGS), ("main.c", naive_flags(args))):
        objects.append(directory / (source_name[:-2] + ".o"))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        run([args.cc, *flags, "-I", str(directory), "-c", str(directory / source_name), "-o", str(objects[-1])])
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        print(f"  (order {order}, {style}: {args.cc} {' '.join(flags)} {source_name}: "
              f"{after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime:.1f} s CPU)",
              file=sys.stderr, flush=True)
    run([args.cc, *FLAGS, *map(str, objects), "-o", str(executable), "-lm"])
    table = style == "table"
    figures = {}
    for line in run([str(executable)] + (["table"] if table else [])).splitlines():
        key, value = line.split()
        figures[key] = float(value)
    figures["moments"] = system.n_moments
    return figures


def naive_flags(args) -> list:
    """The flags of main.c, which holds the naive loop (and the timing loops, which call the generated code)."""
    return args.naive_flags.split() if args.naive_flags else FLAGS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orders", type=int, nargs="+", default=[2, 4, 6, 8])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--naive-max-moments", type=int, default=700)
    parser.add_argument("--naive-flags", default="", help=f"flags of the naive loop (default: {' '.join(FLAGS)})")
    parser.add_argument("--table-batch", type=int, default=TABLE_BATCH)
    parser.add_argument("--naive-split", type=int, default=0, metavar="ROWS",
                        help="the naive loop as one loop per ROWS update relations (0: one loop of all)")
    parser.add_argument("--cc", default=shutil.which("gcc") or "gcc")
    parser.add_argument("--smoke", action="store_true", help="order 2, 16 trajectories, 2 steps, 1 trial")
    parser.add_argument("--keep", type=Path, help="write the programs here (kept) instead of a scratch directory")
    args = parser.parse_args()
    if args.smoke:    # the naive loop split, so that the smoke test compiles that form too
        args.orders, args.batch, args.steps, args.trials, args.naive_split = [2], 16, 2, 1, args.naive_split or 7
    naive = "naive SoA loop" + (f" ({' '.join(naive_flags(args))})" if args.naive_flags else "") + \
        (f" (a loop per {args.naive_split} relations)" if args.naive_split else "")
    print(f"car, raw, {' '.join(FLAGS)}; ns per trajectory-step (minimum over {args.trials} trials)")
    print(f"| order | moments | step_batch (auto) | {naive} | naive / step_batch | table step_batch "
          f"({min(args.table_batch, args.batch)}) | one-trajectory propagate | propagate / table batch |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as scratch:
        scratch = args.keep or scratch
        for order in args.orders:
            auto = measure(order, "auto", Path(scratch) / f"o{order}_auto", args, with_naive=True) \
                if order <= 6 or args.naive_max_moments > 1000 else None
            if auto is not None and auto["moments"] > args.naive_max_moments:
                auto = None
            table = measure(order, "table", Path(scratch) / f"o{order}_table", args, with_naive=False)
            for figures in filter(None, (auto, table)):
                if figures["difference"] > 1e-12:
                    raise SystemExit(f"order {order}: the codes differ by {figures['difference']:.3g}")
            cells = ([f"{auto['generated']:.1f}", f"{auto['baseline']:.1f}",
                      f"{auto['baseline'] / auto['generated']:.2f}x"] if auto else
                     ["-", f"skipped (> {args.naive_max_moments} moments)", "-"])
            print(f"| {order} | {table['moments']} | " + " | ".join(cells) + f" | {table['generated']:.1f} | "
                  f"{table['baseline']:.1f} | {table['baseline'] / table['generated']:.2f}x |", flush=True)


if __name__ == "__main__":
    main()
