"""Significant digits of the covariance kept by the raw and the central form, far from the origin (issue 11).

    PYTHONPATH=$PWD python bench/far_from_origin.py [--steps 100] [--markdown] [--smoke]

For each system (the paper's car, the unicycle with inputs, the double integrator) the positions start at
an offset (0 to 5e6, a UTM northing) with either the spec's own start or a normal position spread of 1 cm or
1 mm, and both forms are propagated in double precision (the generated Python; C computes the same
operations). The reference is the central moment system of the same start propagated in mpmath at 40
digits (the same IR, coefficients as emitted), so each column counts the digits that double-precision
evaluation of that form keeps. Digits = -log10 of the largest error of a covariance entry relative to
sqrt(Var_a Var_b), over t = 1..steps (16: agrees to the last bit). The central form started far away also
equals the same form started at the origin bit for bit (none of its coefficients depends on the offset);
tests/test_central.py checks that to 1e-10 in Python, C and C++.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import warnings
from pathlib import Path

import mpmath
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec_text

from treeringc import render  # noqa: E402
from treeringc.tools.verify import significant_digits  # noqa: E402

SYSTEMS = ("dubins", "unicycle_inputs", "linear_gaussian")
OFFSETS = (0.0, 1e3, 1e5, 5e6)
NOISES = (None, 1e-2, 1e-3)


def _normal(mean, std):
    return {"dist": "normal", "mean": mean, "std": std}


def spec_text(name: str, offset: float, noise, central: bool) -> str:
    data = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
    if name == "linear_gaussian":
        data["initial"]["pos"] = _normal(offset, 1 if noise is None else noise)
    elif noise is None:
        data["initial"]["x"] = offset
        data["initial"]["y"] = offset if name == "dubins" else _normal(offset, 0.1)
    else:
        data["initial"]["x"], data["initial"]["y"] = _normal(offset, noise), _normal(offset, noise)
    data["central"] = central
    return yaml.safe_dump(data, sort_keys=False)


def module_of(text: str, directory: Path, tag: str):
    (generated,) = render(build_system(load_spec_text(text.encode(), "far.yaml")), "python")
    path = directory / f"{tag}.py"
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(tag, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def inputs(n_inputs: int, steps: int):
    if not n_inputs:
        return None
    t = np.arange(steps)
    return np.column_stack([np.sin(0.3 * t + i) for i in range(n_inputs)])


def reference_covariances(system, m0: np.ndarray, steps: int, digits: int = 40) -> np.ndarray:
    """Covariances of the central `system` stepped in mpmath from m0: the step's terms, exactly as emitted."""
    u = inputs(len(system.inputs), steps)
    with mpmath.workdps(digits):
        m = [mpmath.mpf(float(v)) for v in m0]
        out = []
        for t in range(steps + 1):
            out.append([[float(m[system.covariance_index[a][b]]) for b in range(len(system.covariance_vars))]
                        for a in range(len(system.covariance_vars))])
            if t == steps:
                break
            atoms = []
            for atom in system.input_atoms:
                if atom.kind == "input":
                    atoms.append(mpmath.mpf(float(u[t, atom.phase[0][0]])))
                else:
                    phase = sum(mpmath.mpf(c) * mpmath.mpf(float(u[t, i])) for i, c in atom.phase) + atom.offset
                    atoms.append(mpmath.cos(phase) if atom.kind == "cos" else mpmath.sin(phase))
            new = []
            for terms in system.updates:
                total = mpmath.mpf(0)
                for term in terms:
                    value = mpmath.mpf(term.coefficient)
                    for j, p in enumerate(term.input_powers):
                        if p:
                            value *= atoms[j] ** p
                    for i in term.factors:
                        value *= m[i]
                    total += value
                new.append(total)
            m = new
    return np.array(out)


def covariances(module, steps: int) -> np.ndarray:
    u = inputs(len(module.INPUTS), steps)
    m0 = module.initial_moments()
    trajectory = module.propagate(m0, steps, u) if u is not None else module.propagate(m0, steps)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return module.covariance(trajectory)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table (for the README)")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args()
    systems, noises, offsets = (SYSTEMS[:1], NOISES[:1], OFFSETS[::3]) if args.smoke else (SYSTEMS, NOISES, OFFSETS)
    if args.smoke:
        args.steps = 3
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        counter = 0
        for name in systems:
            for noise in noises:
                for offset in offsets:
                    figures = {}
                    for central in (True, False):
                        counter += 1
                        text = spec_text(name, offset, noise, central)
                        module = module_of(text, directory, f"m{counter}")
                        figures[central] = covariances(module, args.steps)
                        if central:
                            system = build_system(load_spec_text(text.encode(), "far.yaml"))
                            reference = reference_covariances(system, module.initial_moments(), args.steps)
                    digits = {c: max(0.0, float(np.min(significant_digits(v[1:], reference[1:]))))
                              for c, v in figures.items()}
                    spread = "spec" if noise is None else f"{noise * 1e3:g} mm"
                    rows.append((name, f"{offset:g}", spread, digits[False], digits[True]))
    header = ("system", "offset", "position spread", "raw digits", "central digits")
    if args.markdown:   # one row per system and spread, one column per offset: "raw / central"
        offsets = [f"{o:g}" for o in offsets]
        print("| system | position spread | " + " | ".join(f"at {o}" for o in offsets) + " |")
        print("|---|---|" + "|".join(["---:"] * len(offsets)) + "|")
        cells = {(r[0], r[2], r[1]): f"{r[3]:.1f} / {r[4]:.1f}" for r in rows}
        for name in systems:
            for noise in noises:
                spread = "spec" if noise is None else f"{noise * 1e3:g} mm"
                print(f"| {name} | {spread} | " + " | ".join(cells[(name, spread, o)] for o in offsets) + " |")
    else:
        print(f"fewest significant digits of any covariance entry over t = 1..{args.steps} (16 = every bit)")
        print(f"{header[0]:18}{header[1]:>8}{header[2]:>17}{header[3]:>12}{header[4]:>16}")
        for row in rows:
            print(f"{row[0]:18}{row[1]:>8}{row[2]:>17}{row[3]:>12.1f}{row[4]:>16.1f}")


if __name__ == "__main__":
    main()
