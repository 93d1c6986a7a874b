"""Significant digits of a chance constraint's E[g] and Var[g] kept far from the origin, raw and central form.

    PYTHONPATH=$PWD python bench/far_constraints.py [--steps 100] [--markdown] [--smoke]

For the paper's car (disc), the unicycle with inputs (ellipse) and the double integrator (anchored
half-space), the positions start at an offset with a normal position spread of 1 mm, both forms are
propagated in double precision (the generated Python), and E[g], Var[g] of six obstacles near the start are
compared with the reference: the central form at the origin, evaluated on the far trajectory moved back by the
offset (exact: Sterbenz) with the obstacle moved back too (dyadic positions, exact). The reference thus has
the far run's own means; what differs is only how each form evaluates the constraint. Digits = -log10 of
the largest relative error over t = 1..steps and the obstacles (16: equal to the last bit).
A second column pair compares with the system *started* at the origin, where the far means also carry the
rounding of a position near the offset (about 2^-30 per step at 5e6).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "bench"))

from far_from_origin import inputs, module_of  # noqa: E402

OFFSETS = (0.0, 1e3, 1e5, 5e6)
SYSTEMS = {
    "dubins": ("disc", 'r^2 - (x - ox)^2 - (y - oy)^2 > 0', ["ox", "oy", "r"], ("x", "y")),
    "unicycle_inputs": ("ellipse", "1 - ka*(x - cx)^2 - kb*(y - cy)^2 - kc*(x - cx)*(y - cy) > 0",
                        ["cx", "cy", "ka", "kb", "kc"], ("x", "y")),
    "linear_gaussian": ("halfspace", "a*(pos - p0) + b*vel > c", ["p0", "a", "b", "c"], ("pos",)),
}
POSITION_ARGS = {"ox": "x", "oy": "y", "cx": "x", "cy": "y", "p0": "pos"}


def spec_text(name: str, offset: float, central: bool) -> str:
    data = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
    for state in SYSTEMS[name][3]:
        data["initial"][state] = {"dist": "normal", "mean": offset, "std": 1e-3}
    data["central"] = central
    constraint, condition, args, _ = SYSTEMS[name]
    data["constraints"] = {constraint: {"violated_if": condition, "args": args}}
    return yaml.safe_dump(data, sort_keys=False)


def run(module, steps: int):
    u = inputs(len(module.INPUTS), steps)
    return module.propagate(module.initial_moments(), steps, *(() if u is None else (u,)))


def obstacles(name: str, rng) -> dict:
    dyadic = lambda v: np.round(v * 2.0 ** 20) / 2.0 ** 20   # noqa: E731 - exact under the offsets
    if name == "dubins":
        return {"ox": dyadic(rng.uniform(1, 10, 6)), "oy": dyadic(rng.uniform(-3, 3, 6)), "r": rng.uniform(0.5, 2, 6)}
    if name == "unicycle_inputs":
        return {"cx": dyadic(rng.uniform(0, 3, 6)), "cy": dyadic(rng.uniform(-1, 1, 6)), "ka": rng.uniform(4, 40, 6),
                "kb": rng.uniform(4, 40, 6), "kc": rng.uniform(-2, 2, 6)}
    return {"p0": dyadic(rng.uniform(-1, 1, 6)), "a": rng.uniform(-1, 1, 6), "b": rng.uniform(-1, 1, 6),
            "c": rng.uniform(-1, 1, 6)}


def digits(value, reference) -> float:
    error = np.max(np.abs(value - reference) / np.abs(reference))
    return float(np.clip(-np.log10(max(error, 1e-16)), 0.0, 16.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    options = parser.parse_args()
    systems, offsets = (dict(list(SYSTEMS.items())[-1:]), OFFSETS[-1:]) if options.smoke else (SYSTEMS, OFFSETS)
    if options.smoke:
        options.steps = 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        directory = Path(tmp)
        for name, (constraint, _, _, positions) in systems.items():
            origin = module_of(spec_text(name, 0.0, True), directory, f"{name}_origin")
            started = run(origin, options.steps)
            for offset in offsets:
                args = obstacles(name, np.random.default_rng(1))
                far_args = {k: v + offset if k in POSITION_ARGS else v for k, v in args.items()}
                central = module_of(spec_text(name, offset, True), directory, f"{name}_c{int(offset)}")
                raw = module_of(spec_text(name, offset, False), directory, f"{name}_r{int(offset)}")
                traj = run(central, options.steps)
                shift = np.array([offset if n in {f"mean({p})" for p in positions} else 0.0 for n in central.MOMENTS])
                ref_mean, ref_var = origin.constraint_moments((traj - shift)[1:, None], constraint, **args)
                start_mean, start_var = origin.constraint_moments(started[1:, None], constraint, **args)
                c_mean, c_var = central.constraint_moments(traj[1:, None], constraint, **far_args)
                r_mean, r_var = raw.constraint_moments(run(raw, options.steps)[1:, None], constraint, **far_args)
                rows.append((name, constraint, offset, digits(r_mean, ref_mean), digits(r_var, ref_var),
                             digits(c_mean, ref_mean), digits(c_var, ref_var), digits(c_mean, start_mean),
                             digits(c_var, start_var)))
    header = ("system", "constraint", "offset", "raw E[g]", "raw Var[g]", "central E[g]", "central Var[g]",
              "central E[g] vs origin start", "central Var[g] vs origin start")
    if options.markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for row in rows:
            print(f"| {row[0]} | {row[1]} | {row[2]:g} | " + " | ".join(f"{v:.1f}" for v in row[3:]) + " |")
        return
    print(" ".join(f"{h:>14}" for h in header[:3]) + "  " + "  ".join(header[3:]))
    for row in rows:
        print(f"{row[0]:>14} {row[1]:>14} {row[2]:>14g}  " + "  ".join(f"{v:8.1f}" for v in row[3:]))


if __name__ == "__main__":
    main()
