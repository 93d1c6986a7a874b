"""Order-4 risk bounds of a disc constraint against Monte Carlo, Cantelli and an LP reference (issue 26).

    PYTHONPATH=$PWD python bench/bench_risk.py [--samples 200000] [--discs 20] [--lp-cases 8] [--cc gcc]

Three systems (the unicycle with inputs, the double integrator in its phase plane, the paper's car), each with
`disc: {violated_if: "r^2 - (X - ox)^2 - (Y - oy)^2 > 0", order: 4}` and 20 random discs beside the mean path
(their edge 0.5 to 4 standard deviations from the mean at a random step), in one run:
- soundness: at every step and disc, every bound for every law (cantelli, markov4, moment4, best) against the
  Monte Carlo frequency of the un-lifted system (treeringc.tools.simulate, the oracle of `verify`) minus 4
  of its standard errors; the Monte Carlo size is printed;
- tightness: the median ratio to Cantelli of markov4 and best over the (step, disc) pairs whose frequency is
  below 1e-2 (and Cantelli above 1e-12);
- the moment-problem bound against an LP over a refined grid of support points (bench/risk_reference.py,
  scipy.optimize.linprog) on --lp-cases of those moment sets: the largest difference;
- cost in C (-O2), by method and as a ratio to Cantelli: ns per bound from given moments of g
  (NAME_chance_bound4 against NAME_chance_bound: like with like), per whole NAME_risk_disc call (which also
  forms the moments of g from the moment vector) and per disc of NAME_risk_many_disc (every disc of a step in
  one call, the moment combinations that read no argument formed once); and the step cost of the order-4
  basis against the order-2 one of the same system; each the median of --trials rounds in which every
  variant is timed once (interleaved, so that the load of a shared machine reaches them alike);
- the analytic reference: the sharp order-4 bound of a normal g against Cantelli at true risks 1e-2..1e-6.
"""
from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from risk_reference import moment_problem_lp  # noqa: E402
from treeringc import build_system, load_spec_text, render  # noqa: E402
from treeringc.errors import TreeringcError  # noqa: E402
from treeringc.options import Budget, Options  # noqa: E402
from treeringc.tools.simulate import Scenario, sample_paths  # noqa: E402
from c_clock import clock_head  # noqa: E402

METHODS = ("cantelli", "markov4", "moment4", "best")
DISC = 'constraints:\n  disc: {{violated_if: "r^2 - ({x} - ox)^2 - ({y} - oy)^2 > 0", args: [ox, oy, r]{order}}}\n'
# spec, the disc's two states, coordinates (central=True): the central order-4 completions of the car and the
# unicycle did not close within 600 s on the development machine, so those two run in raw coordinates
SYSTEMS = {
    "unicycle": ("unicycle_inputs.yaml", "x", "y", False),
    "double_integrator": ("linear_gaussian.yaml", "pos", "vel", True),
    "car": ("dubins.yaml", "x", "y", False),
}
Z = 4.0

DRIVER = clock_head(for_format=True) + r"""#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NM {macro}_N_MOMENTS
#define ROWS {rows}
#define DISCS {discs}
#define TRIALS {trials}
static double traj[ROWS * NM], args[DISCS * 3];
static const double given_traj[] = {{{traj}}};
static const double given_args[] = {{{args}}};
static double sink;
{inputs_decl}

static int ascending(const void *a, const void *b)
{{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}
{given_pass}
/* one pass of `what`: 0 NAME_risk_disc at every (step, disc), 1 the bound from given moments of g, 2 every
   disc of a step through NAME_risk_many_disc, 3 the step along the trajectory; in s per evaluation */
static double pass(int what, int method)
{{
    const double start = now();
    size_t t, j;
    int again;
    if (what == 3) {{
        for (t = 0; t + 1 < ROWS; ++t) {name}_step(traj + t * NM, {inputs}traj + (t + 1) * NM);
        return (now() - start) / (ROWS - 1);
    }}
    for (again = 0; again < 10; ++again) {{    /* a trial well above the clock's resolution */
        if (what == 0)
            for (t = 0; t < ROWS; ++t)
                for (j = 0; j < DISCS; ++j) sink += {name}_risk_disc(traj + t * NM, args + 3 * j, method);
{other_passes}    }}
    return (now() - start) / (10.0 * ROWS * DISCS);
}}

int main(void)
{{
    /* every (what, method) timed once per round, the rounds interleaved (the load of a shared machine reaches
       them alike), and the median over the rounds printed */
    static const int whats[] = {{{whats}}}, methods[] = {{{methods}}};
    static const char *const labels[] = {{{labels}}};
    enum {{ N = sizeof whats / sizeof whats[0] }};
    static double times[N][TRIALS];
    size_t k, v;
    for (k = 0; k < ROWS * NM; ++k) traj[k] = given_traj[k];
    for (k = 0; k < DISCS * 3; ++k) args[k] = given_args[k];
{given_setup}    for (k = 0; k < TRIALS; ++k)
        for (v = 0; v < N; ++v) times[v][k] = pass(whats[v], methods[v]);
    for (v = 0; v < N; ++v) {{
        qsort(times[v], TRIALS, sizeof(double), ascending);
        printf("%s %.12e\n", labels[v], TRIALS % 2 ? times[v][TRIALS / 2]
                                                  : 0.5 * (times[v][TRIALS / 2 - 1] + times[v][TRIALS / 2]));
    }}
    fprintf(stderr, "%g\n", sink);
    return 0;
}}
"""

# the order-4 module only: the bound from given moments of g (E[g], Var[g], mu_3, mu_4, formed once beforehand)
# and every disc of a step in one NAME_risk_many_disc call (the argument-free moment combinations formed once)
GIVEN_PASS = r"""
static double given[ROWS * DISCS * 4];
static double risks[DISCS];
"""
GIVEN_SETUP = r"""    for (k = 0; k < ROWS * DISCS; ++k)
        {name}_constraint_central_moments_disc(traj + (k / DISCS) * NM, args + 3 * (k % DISCS), given + 4 * k);
"""
OTHER_PASSES = r"""        else if (what == 1) {{
            const double *g = given;
            if (method == 0)
                for (j = 0; j < ROWS * DISCS; ++j, g += 4) sink += {name}_chance_bound(g[0], g[1], method);
            else
                for (j = 0; j < ROWS * DISCS; ++j, g += 4) sink += {name}_chance_bound4(g[0], g[1], g[2], g[3], method);
        }} else
            for (t = 0; t < ROWS; ++t) {{
                {name}_risk_many_disc(traj + t * NM, DISCS, args, method, risks);
                for (j = 0; j < DISCS; ++j) sink += risks[j];
            }}
"""
BOUNDS = (0, 3, 4, 5)      # cantelli, markov4, moment4, best (vp and gauss are not bounds for every law)


def _variants(order4: bool):
    """(what, method, label) timed by the driver: whole calls and the step; given moments and risk_many too at
    order 4 (labels as the report reads them: "5", "given5", "many5", "step")."""
    out = [(0, m, str(m)) for m in (BOUNDS if order4 else (0,))] + [(3, 0, "step")]
    if order4:
        out += [(1, m, f"given{m}") for m in BOUNDS] + [(2, m, f"many{m}") for m in BOUNDS]
    return out


def module_of(system, work: Path, tag: str):
    (generated,) = render(system, "python")
    path = work / f"{tag}_{generated.name}"
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(f"bench_risk_{tag}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def inputs_of(spec, steps: int):
    """Smooth inputs for the systems that take them (none otherwise)."""
    if not spec.inputs:
        return None
    t = np.arange(steps)[:, None]
    return np.hstack([np.sin(t / 5.0 + k) * 0.5 for k in range(len(spec.inputs))])


def discs_beside(module, trajectory, rng, count):
    """Discs whose edge lies 0.5 to 4 standard deviations from the mean of (X, Y) at a random step."""
    means = module.mean(trajectory)[:, :2]
    covariances = module.covariance(trajectory)[:, :2, :2]
    steps = rng.integers(1, trajectory.shape[0], count)
    angle = rng.uniform(0, 2 * np.pi, count)
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    spread = np.sqrt(np.einsum("ni,nij,nj->n", direction, covariances[steps], direction))
    r = spread * rng.uniform(0.3, 1.5, count)
    centre = means[steps] + direction * (r + spread * rng.uniform(0.5, 4.0, count))[:, None]
    return {"ox": centre[:, 0], "oy": centre[:, 1], "r": r}


def run_system(label, spec_name, x, y, central, args, work: Path, rng):
    base = (ROOT / "specs" / spec_name).read_text()
    options = Options(central=central, budget=Budget(max_seconds=600))
    started = time.perf_counter()
    text = base + DISC.format(x=x, y=y, order=", order: 4")
    spec = load_spec_text(text.encode(), spec_name)
    system = build_system(spec, options)
    compile_seconds = time.perf_counter() - started
    system2 = build_system(load_spec_text((base + DISC.format(x=x, y=y, order="")).encode(), spec_name), options)
    module = module_of(system, work, label)
    inputs = inputs_of(spec, args.steps)
    start = module.initial_moments()
    trajectory = module.propagate(start, args.steps, inputs) if inputs is not None else module.propagate(
        start, args.steps)
    discs = discs_beside(module, trajectory, rng, args.discs)
    bounds = {m: module.risk(trajectory[:, None], "disc", m, **discs) for m in METHODS}
    frequency = np.empty((args.steps + 1, args.discs))
    scenario = Scenario(args.steps, inputs, ())
    for t, state in sample_paths(spec, scenario, args.samples, np.random.default_rng(rng.integers(1 << 30))):
        px, py = state[x][None, :], state[y][None, :]
        g = discs["r"][:, None] ** 2 - (px - discs["ox"][:, None]) ** 2 - (py - discs["oy"][:, None]) ** 2
        frequency[t] = (g > 0).mean(axis=1)
    error = np.sqrt(np.maximum(frequency * (1 - frequency), 1.0 / args.samples) / args.samples)
    sound = {m: int(np.sum(b < frequency - Z * error)) for m, b in bounds.items()}
    small = (frequency < 1e-2) & (bounds["cantelli"] > 1e-12)
    ratios = {m: float(np.median(bounds[m][small] / bounds["cantelli"][small])) if small.any() else float("nan")
              for m in ("markov4", "best")}
    # LP reference on moment sets spread over the (step, disc) pairs with a negative mean
    mean, var, third, fourth = module.constraint_central_moments(trajectory[:, None], "disc", **discs)
    candidates = np.argwhere((mean < 0) & (bounds["moment4"] > 1e-6))
    lp_worst, lp_seconds = 0.0, 0.0
    if args.lp_cases and len(candidates):
        chosen = candidates[rng.choice(len(candidates), min(args.lp_cases, len(candidates)), replace=False)]
        started = time.perf_counter()
        for t, j in chosen:
            reference = moment_problem_lp(mean[t, j], var[t, j], third[t, j], fourth[t, j], points=args.lp_points)
            lp_worst = max(lp_worst, abs(float(bounds["moment4"][t, j]) - reference))
        lp_seconds = time.perf_counter() - started
    cost = c_cost(system, system2, trajectory, discs, inputs, args, work, label) if shutil.which(args.cc) else None
    return {"label": label, "moments": system.n_moments, "moments2": system2.n_moments,
            "coordinates": system.coordinates, "compile": compile_seconds, "sound": sound, "pairs": frequency.size,
            "small": int(small.sum()), "ratios": ratios, "lp": (len(candidates) and min(args.lp_cases,
                                                                                         len(candidates)), lp_worst,
                                                                   lp_seconds), "cost": cost, "module": module}


def c_cost(system, system2, trajectory, discs, inputs, args, work: Path, label: str):
    """ns per NAME_risk_disc call per method and per step, of the order-4 module; the order-2 module's step."""
    out = {}
    for tag, sys_ in (("order4", system), ("order2", system2)):
        directory = work / f"c_{label}_{tag}"
        directory.mkdir()
        for generated in render(sys_, "c"):
            (directory / generated.name).write_text(generated.content)
        module_trajectory = trajectory if tag == "order4" else None
        if module_trajectory is None:     # the order-2 module's own trajectory (another basis)
            module = module_of(sys_, directory, f"{label}_{tag}")
            start = module.initial_moments()
            module_trajectory = (module.propagate(start, args.steps, inputs) if inputs is not None
                                 else module.propagate(start, args.steps))
        arg_rows = np.stack([discs["ox"], discs["oy"], discs["r"]], axis=1)
        name = sys_.name
        # the step's inputs: the first row for every step (the timing does not depend on their values)
        input_text = "u, " if inputs is not None else "NULL, "
        variants = _variants(tag == "order4")
        inputs_decl = ("static const double u[] = {" + ", ".join(repr(float(v)) for v in inputs[0]) + "};\n"
                       if inputs is not None else "")
        driver = DRIVER.format(name=name, macro=name.upper(), rows=module_trajectory.shape[0], discs=len(arg_rows),
                               traj=", ".join(repr(float(v)) for v in module_trajectory.ravel()),
                               args=", ".join(repr(float(v)) for v in arg_rows.ravel()), trials=args.trials,
                               inputs=input_text, inputs_decl=inputs_decl,
                               whats=", ".join(str(w) for w, _, _ in variants),
                               methods=", ".join(str(m) for _, m, _ in variants),
                               labels=", ".join(f'"{label}"' for _, _, label in variants),
                               given_pass=GIVEN_PASS if tag == "order4" else "",
                               given_setup=GIVEN_SETUP.format(name=name) if tag == "order4" else "",
                               other_passes=OTHER_PASSES.format(name=name) if tag == "order4" else "")
        (directory / "main.c").write_text(driver)
        subprocess.run([args.cc, "-std=c99", "-O2", "-o", str(directory / "bench"), str(directory / "main.c"),
                        str(directory / f"{name}.c"), "-lm"], check=True)
        lines = subprocess.run([str(directory / "bench")], check=True, capture_output=True, text=True).stdout
        for line in lines.split("\n"):
            if line:
                key, value = line.split()
                out[(tag, key)] = float(value)
    return out


def gaussian_reference(module) -> None:
    """What four moments can do at best for a normal g at a given true risk: the sharp moment bound (moment4 of
    the moments of N(-k, 1), third 0 and fourth 3) against Cantelli's 1 / (1 + k^2), k = the normal quantile.
    Beside no true law: the analytic reference for the tightness medians above."""
    from statistics import NormalDist

    print("normal g, the bound from its exact first four moments (the sharpest any method of order 4 can give):")
    print(f"  {'true risk':>10s} {'k sigma':>8s} {'cantelli':>9s} {'best':>9s} {'best/C':>7s}")
    for risk in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
        k = -NormalDist().inv_cdf(risk)
        cantelli = float(module.risk_bound(-k, 1.0, "cantelli"))
        best = float(module.risk_bound(-k, 1.0, "best", 0.0, 3.0))
        print(f"  {risk:10.0e} {k:8.2f} {cantelli:9.4f} {best:9.5f} {best / cantelli:7.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200_000, help="Monte Carlo paths per system")
    parser.add_argument("--discs", type=int, default=20)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--lp-cases", type=int, default=8, help="moment sets compared with the LP, per system")
    parser.add_argument("--lp-points", type=int, default=2001)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--systems", nargs="+", choices=sorted(SYSTEMS), default=list(SYSTEMS))
    parser.add_argument("--cc", default="gcc")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, one system (figures mean nothing)")
    args = parser.parse_args()
    if args.smoke:
        args.samples, args.discs, args.steps, args.lp_cases, args.lp_points, args.trials = 2000, 3, 4, 1, 801, 2
        args.systems = ["double_integrator"]
    print(f"Monte Carlo: {args.samples} paths per system, {args.discs} discs, steps 0..{args.steps}; "
          f"sound = no bound below the frequency minus {Z:g} standard errors")
    rng = np.random.default_rng(26)
    results = []
    with tempfile.TemporaryDirectory() as directory:
        for label in args.systems:
            spec_name, x, y, central = SYSTEMS[label]
            try:
                results.append(run_system(label, spec_name, x, y, central, args, Path(directory), rng))
            except TreeringcError as exc:      # a completion over budget: said, and the other systems still run
                print(f"{label}: not compiled: {str(exc).splitlines()[0]}")
            except ValueError as exc:          # moments the bounds refuse (rounding of raw coordinates): said too
                print(f"{label}: REFUSED: {str(exc).splitlines()[0]}")
    print(f"{'system':18s} {'coords':8s} {'moments':>13s} {'compile':>8s} "
          + " ".join(f"{'below:' + m:>14s}" for m in METHODS) + f" {'pairs<1e-2':>10s} "
          f"{'markov4/C':>9s} {'best/C':>7s} {'LP cases':>8s} {'|moment4-LP|':>12s}")
    for r in results:
        print(f"{r['label']:18s} {r['coordinates']:8s} {r['moments2']:5d}->{r['moments']:<6d} {r['compile']:7.1f}s "
              + " ".join(f"{r['sound'][m]:>8d}/{r['pairs']:<5d}" for m in METHODS)
              + f" {r['small']:>10d} {r['ratios']['markov4']:9.3f} {r['ratios']['best']:7.3f} {r['lp'][0]:>8d}"
              f" {r['lp'][1]:12.2e}")
    print(f"C (-O2), ns per NAME_risk_disc call (ratio to Cantelli), and the step of the order-4 basis against the "
          f"order-2 one (medians of {args.trials} interleaved rounds):")
    names = {0: "cantelli", 3: "markov4", 4: "moment4", 5: "best"}
    for r in results:
        cost = r["cost"]
        if cost is None:
            print(f"  {r['label']}: no {args.cc}")
            continue
        base = cost[("order4", "0")]
        parts = [f"{names[k]} {cost[('order4', str(k))] * 1e9:.1f} ns ({cost[('order4', str(k))] / base:.2f}x)"
                 for k in (0, 3, 4, 5)]
        step4, step2 = cost[("order4", "step")], cost[("order2", "step")]
        print(f"  {r['label']}: whole call " + ", ".join(parts)
              + f"; step {step2 * 1e6:.2f} us -> {step4 * 1e6:.2f} us ({step4 / step2:.1f}x)")
        base = cost[("order4", "given0")]
        parts = [f"{names[k]} {cost[('order4', f'given{k}')] * 1e9:.1f} ns ({cost[('order4', f'given{k}')] / base:.2f}x)"
                 for k in (0, 3, 4, 5)]
        print(f"  {r['label']}: from given moments of g (NAME_chance_bound / NAME_chance_bound4) " + ", ".join(parts))
        base = cost[("order4", "many0")]
        parts = [f"{names[k]} {cost[('order4', f'many{k}')] * 1e9:.1f} ns ({cost[('order4', f'many{k}')] / base:.2f}x)"
                 for k in (0, 3, 4, 5)]
        print(f"  {r['label']}: per disc of NAME_risk_many_disc ({args.discs} discs per call) " + ", ".join(parts))
    if results:
        gaussian_reference(results[0]["module"])
    failures = sum(sum(r["sound"].values()) for r in results)
    print("soundness: " + ("every bound >= frequency - 4 SE everywhere" if not failures
                           else f"{failures} (step, disc, method) triples BELOW the frequency"))


if __name__ == "__main__":
    main()
