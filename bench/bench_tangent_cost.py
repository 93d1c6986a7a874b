"""Cost in C of the DR-RRT disc rules per evaluation: the disc's Cantelli against the order-4 tangent bound.

    PYTHONPATH=$PWD python bench/bench_tangent_cost.py [--trials 50] [--nodes 64] [--cc gcc]

examples/dr_rrt/car_tangent4.yaml (central coordinates, 181 moments) rendered to C and built with -O2; the
moment vectors are the nodes of a Cantelli tree of the disc scene (planned with the generated Python module of
the same system), the argument sets the scene's four discs with n from each disc towards the node's mean (as
planner.Disc.half_plane_risk forms them). Per (node, disc), in ns, the median of --trials rounds in which every
variant is timed once (interleaved, so that the load of a shared machine reaches them alike):
- single calls of NAME_risk_disc (Cantelli, the order-2 rule's bound) and NAME_risk_tangent with each method
  that is a bound for every law (cantelli, markov4, moment4, best);
- the order-4 rule as the planner evaluates it: NAME_risk_disc Cantelli and NAME_risk_tangent best, the lesser;
- per disc of NAME_risk_many_tangent (the four discs of a node in one call: the moment combinations that read
  no argument formed once), each method;
- the bound alone from the tangent's moments of g formed beforehand (NAME_chance_bound against
  NAME_chance_bound4: like with like), each method; its branch (and markov4's fallback) depends on the node.
Ratios are to the disc's Cantelli single call (what the order-4 rule replaces) and to the tangent's Cantelli
through the same function (like with like).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "examples" / "dr_rrt"))

from car_model import HERE, Car  # noqa: E402
from planner import CantelliRule, plan  # noqa: E402
from scene import DISC_SCENE  # noqa: E402
from treeringc import build_system, load_spec, render  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from c_clock import clock_head  # noqa: E402

SPEC = HERE / "car_tangent4.yaml"
METHODS = {0: "cantelli", 3: "markov4", 4: "moment4", 5: "best"}

DRIVER = clock_head(for_format=True) + r"""#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NM {macro}_N_MOMENTS
#define ROWS {rows}
#define DISCS {discs}
static const double traj[] = {{{traj}}};
static const double disc_args[] = {{{disc_args}}};       /* ox, oy, r per (row, disc) */
static const double tangent_args[] = {{{tangent_args}}};  /* nx, ny, ox, oy, r per (row, disc) */
static double sink;

static double given[ROWS * DISCS * 4];   /* the tangent's E[g], Var[g], mu_3, mu_4 per (row, disc) */

/* what: 0 disc Cantelli, 1 tangent single call (method), 2 the rule (disc Cantelli, tangent best, the lesser),
   3 tangent risk_many (method), 4 the bound alone from the tangent's given moments (method) */
static void pass(int what, int method)
{{
    size_t t, j;
    double risks[DISCS];
    for (t = 0; t < ROWS; ++t) {{
        const double *m = traj + t * NM;
        if (what == 4) {{
            const double *g = given + 4 * DISCS * t;
            for (j = 0; j < DISCS; ++j, g += 4)
                sink += method == 0 ? {name}_chance_bound(g[0], g[1], 0)
                                    : {name}_chance_bound4(g[0], g[1], g[2], g[3], method);
            continue;
        }}
        if (what == 3) {{
            {name}_risk_many_tangent(m, DISCS, tangent_args + 5 * DISCS * t, method, risks);
            for (j = 0; j < DISCS; ++j) sink += risks[j];
            continue;
        }}
        for (j = 0; j < DISCS; ++j) {{
            const double *d = disc_args + 3 * (DISCS * t + j), *n = tangent_args + 5 * (DISCS * t + j);
            if (what == 0) sink += {name}_risk_disc(m, d, 0);
            else if (what == 1) sink += {name}_risk_tangent(m, n, method);
            else sink += fmin({name}_risk_disc(m, d, 0), {name}_risk_tangent(m, n, 5));
        }}
    }}
}}

static double trial(int what, int method)
{{
    const double start = now();
    int again;
    for (again = 0; again < 10; ++again) pass(what, method);   /* a trial well above the clock's resolution */
    return (now() - start) / (10.0 * ROWS * DISCS);
}}

static int ascending(const void *a, const void *b)
{{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}

int main(void)
{{
    /* every variant timed once per round, the rounds interleaved (the load of a shared machine reaches them
       alike), and the median over the rounds printed: vp and gauss (1, 2) are not bounds for every law */
    static const int whats[] = {{0, 1, 3, 4, 1, 3, 4, 1, 3, 4, 1, 3, 4, 2}};
    static const int methods[] = {{0, 0, 0, 0, 3, 3, 3, 4, 4, 4, 5, 5, 5, 5}};
    static const char *const labels[] = {{"disc0", "tangent0", "many0", "given0", "tangent3", "many3", "given3",
                                          "tangent4", "many4", "given4", "tangent5", "many5", "given5", "rule"}};
    enum {{ N = sizeof whats / sizeof whats[0] }};
    static double times[N][{trials}];
    size_t k, v;
    for (k = 0; k < ROWS * DISCS; ++k)
        {name}_constraint_central_moments_tangent(traj + (k / DISCS) * NM, tangent_args + 5 * k, given + 4 * k);
    for (k = 0; k < {trials}; ++k)
        for (v = 0; v < N; ++v) times[v][k] = trial(whats[v], methods[v]);
    for (v = 0; v < N; ++v) {{
        qsort(times[v], {trials}, sizeof(double), ascending);
        printf("%s %.12e\n", labels[v], {trials} % 2 ? times[v][{trials} / 2]
                                                     : 0.5 * (times[v][{trials} / 2 - 1] + times[v][{trials} / 2]));
    }}
    fprintf(stderr, "%g\n", sink);
    return 0;
}}
"""


def load_python(system, work: Path):
    """The generated Python module of `system` as a planner car (the spec's constants)."""
    import importlib.util

    (generated,) = render(system, "python")
    path = work / generated.name
    path.write_text(generated.content)
    module_spec = importlib.util.spec_from_file_location("bench_tangent_car", path)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    constants = {name: float(value) for name, value in load_spec(str(SPEC)).constants}
    return Car(module, constants["dt"], constants["speed"], constants["max_turn"])


def argument_sets(car, moments):
    """Per (node, disc): the disc's (ox, oy, r) and the tangent's (nx, ny, ox, oy, r), n towards the mean."""
    means = car.moments.mean(moments)
    discs, tangents = [], []
    for mean in means:
        for disc in DISC_SCENE.obstacles:
            offset = mean - np.asarray(disc.centre)
            n = offset / np.linalg.norm(offset)
            discs.append((*disc.centre, disc.radius))
            tangents.append((n[0], n[1], *disc.centre, disc.radius))
    return np.array(discs), np.array(tangents)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--nodes", type=int, default=64, help="moment vectors (tree nodes) timed")
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: only checks that the script runs")
    args = parser.parse_args(argv)
    if args.smoke:
        args.trials, args.nodes = 2, 4
    if shutil.which(args.cc) is None:
        print(f"no {args.cc}: nothing to time")
        return
    began = time.perf_counter()
    system = build_system(load_spec(str(SPEC)), Options(central=True, budget=Budget(max_seconds=600)))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        car = load_python(system, work)
        tree = plan(car, DISC_SCENE, CantelliRule(0.1), iterations=max(args.nodes, 20), seed=0)
        outside = [n.moments for n in tree.nodes
                   if all(np.linalg.norm(car.moments.mean(n.moments) - np.asarray(d.centre)) > d.radius
                          for d in DISC_SCENE.obstacles)]
        moments = np.stack(outside[: args.nodes])
        disc_args, tangent_args = argument_sets(car, moments)
        for generated in render(system, "c"):
            (work / generated.name).write_text(generated.content)
        name = system.name
        driver = DRIVER.format(name=name, macro=name.upper(), rows=len(moments), discs=len(DISC_SCENE.obstacles),
                               traj=", ".join(repr(float(v)) for v in moments.ravel()),
                               disc_args=", ".join(repr(float(v)) for v in disc_args.ravel()),
                               tangent_args=", ".join(repr(float(v)) for v in tangent_args.ravel()),
                               trials=args.trials)
        (work / "main.c").write_text(driver)
        subprocess.run([args.cc, "-std=c99", "-O2", "-o", str(work / "bench"), str(work / "main.c"),
                        str(work / f"{name}.c"), "-lm"], check=True)
        lines = subprocess.run([str(work / "bench")], check=True, capture_output=True, text=True).stdout
    cost = {key: float(value) for key, value in (line.split() for line in lines.splitlines() if line)}
    disc, tangent = cost["disc0"], cost["tangent0"]
    print(f"C cost per (node, disc), {SPEC.name} ({len(car.moments.MOMENTS)} "
          f"moments, central), {len(moments)} nodes x {len(DISC_SCENE.obstacles)} discs, gcc -O2, medians of "
          f"{args.trials} interleaved rounds (built and compiled in {time.perf_counter() - began:.0f} s)")
    print(f"  disc Cantelli, single call (the order-2 rule): {disc * 1e9:.1f} ns")
    for key, label in (("given", "the bound alone from the tangent's given E[g], Var[g], mu_3, mu_4"),
                       ("tangent", "tangent, single call"), ("many", "tangent, per disc of risk_many")):
        parts = [f"{METHODS[k]} {cost[f'{key}{k}'] * 1e9:.1f} ns ({cost[f'{key}{k}'] / disc:.2f}x disc Cantelli, "
                 f"{cost[f'{key}{k}'] / cost[f'{key}0']:.2f}x its Cantelli)" for k in METHODS]
        print(f"  {label}: " + "; ".join(parts))
    print(f"  the order-4 rule, min(disc Cantelli, tangent best), single calls: {cost['rule'] * 1e9:.1f} ns "
          f"({cost['rule'] / disc:.2f}x disc Cantelli, {cost['rule'] / tangent:.2f}x tangent Cantelli)")


if __name__ == "__main__":
    main()
