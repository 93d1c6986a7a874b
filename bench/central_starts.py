"""Digits of the central start from a mean and covariance at run time (issue 11 with issue 13), against 50 digits.

    PYTHONPATH=$PWD python bench/central_starts.py

`initial_moments_gaussian` of the central form evaluates closed forms in double precision. For a pose
(x, y, theta) at 5e6 with centimetre positions and a heading spread from 0.1 to 1e-4 rad, and for a group of two
correlated angles, it prints the largest error of a central entry relative to its value, against the same
closed forms evaluated at 50 digits by the compiler (treeringc.algebra.central.joint_central_moment). With one angle in
the group the zero at a zero spread is factored out exactly (expm1), so every entry keeps every digit; with
two angles the cross terms prevent that and small entries keep only an absolute accuracy near 1e-17.
"""
from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np
import sympy

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import render  # noqa: E402
from treeringc.algebra.central import joint_central_moment  # noqa: E402
from treeringc.laws.gaussian import GaussianComponent, JointLaw  # noqa: E402
from treeringc.options import Options  # noqa: E402
from treeringc.pipeline import build_system  # noqa: E402
from treeringc.frontend.spec import load_spec_text  # noqa: E402

POSE = (ROOT / "specs" / "dubins.yaml").read_text() + "dependent: [[x, y, theta]]\n"
TWO_ANGLES = """
treeringc: 1
name: headings
states:
  x: x + cos(a)*cos(b)
  a: a + w
  b: b + 0.5*w
disturbances:
  w: {dist: normal, mean: 0.05, std: 0.1}
dependent: [[x, a, b]]
moments: [x, x^2, "cos(a)^2*sin(b)^2", "sin(a)^2*cos(b)^2", "cos(a)*sin(a)*cos(b)*sin(b)"]
"""


def module_of(text: str, directory: Path):
    system = build_system(load_spec_text(text.encode(), "bench.yaml"), Options(central=True))
    (generated,) = render(system, "python")
    path = directory / generated.name
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(system.name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return system, module


def worst(system, module, names, kinds, mean, cov, point):
    value = module.initial_moments_gaussian(np.array([float(v) for v in mean]),
                                            np.array([[float(v) for v in row] for row in cov]), names, **point)
    law = JointLaw("g", "mvnormal", names, (GaussianComponent(1, tuple(mean), tuple(map(tuple, cov))),), None)
    states = [i for i, v in enumerate(system.states) if v.split("(")[-1].rstrip(")") in names or v in names]
    error = 0.0
    for k, name in enumerate(module.MOMENTS):
        if not name.startswith("C["):
            continue
        exponents = system.exponents[k]
        if any(e for i, e in enumerate(exponents) if i not in states):
            continue
        reference = float(joint_central_moment(law, kinds, tuple(exponents[i] for i in states)))
        if reference:
            error = max(error, abs(value[k] - reference) / abs(reference))
    return error


def main() -> None:
    R = sympy.Rational
    with tempfile.TemporaryDirectory() as directory:
        pose, pose_module = module_of(POSE, Path(directory))
        two, two_module = module_of(TWO_ANGLES, Path(directory))
        print("heading spread (rad) | pose (x, y, theta) at 5e6, 1 cm | two correlated angles")
        print("---|---:|---:")
        # --smoke: one spread, only to check that the script runs (tests/test_bench_smoke.py)
        for spread in ("0.1",) if "--smoke" in sys.argv[1:] else ("0.1", "0.01", "0.001", "0.0001"):
            v = R(spread) ** 2
            one = worst(pose, pose_module, ("x", "y", "theta"), ("poly", "poly", "angle"),
                        [R(5000000), R(-3000000), R(7, 10)],
                        [[R(1, 10000), R(1, 100000), 0], [R(1, 100000), R(2, 10000), 0], [0, 0, v]], {"v": 1.0})
            both = worst(two, two_module, ("x", "a", "b"), ("poly", "angle", "angle"), [R(1), R(7, 10), R(-3, 10)],
                         [[R(1, 100), 0, 0], [0, v, v / 3], [0, v / 3, v]], {})
            print(f"{spread} | {one:.1e} | {both:.1e}")


if __name__ == "__main__":
    main()
