"""A noise sweep with one compiled module: how the risk of leaving a corridor grows with the heading noise.

    python examples/noise_sweep/sweep.py [--steps 50] [--points 9]

The unicycle of unicycle.yaml drives along x at 1 m/s, steering against its heading bias (u_theta = -bias/dt); its
heading noise sigma_th, speed noise sigma_v, time step dt and heading bias are run-time parameters. The
script compiles the spec once (to a temporary directory), then propagates the exact moments for a whole grid
of sigma_th values in one batched call (params={..., "sigma_th": array}), and prints, per value, the mean
and standard deviation of the lateral position y after `steps` steps and the Cantelli bound on the risk of
|y| >= 0.5 m (the sum of the two one-sided bounds). No recompilation between values: a planner that widens
its noise at night, or a sweep to tune a controller, calls the same module.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from treeringc import compile_spec  # noqa: E402

CORRIDOR = 0.5


def load_module(directory: Path):
    (generated,) = compile_spec(str(HERE / "unicycle.yaml"), "python")
    path = directory / generated.name
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location("unicycle_sweep", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def sweep(module, sigmas: np.ndarray, steps: int) -> dict:
    """Moments after `steps` steps for every sigma_th at once (the other parameters at their defaults)."""
    params = dict(module.DEFAULT_PARAMETERS, sigma_th=sigmas)
    steer = -module.DEFAULT_PARAMETERS["bias"] / module.DEFAULT_PARAMETERS["dt"]
    u = np.tile([0.0, steer], (steps, 1, 1))                                    # (steps, 1, inputs)
    m0 = module.initial_moments(params=params)                                  # (points, moments)
    trajectory = module.propagate(m0, steps, u, params=params)                  # (steps + 1, points, moments)
    final = trajectory[-1]
    mean, cov = module.mean(final, params=params), module.covariance(final, params=params)
    # P(y > c) and P(y < -c), each bounded by Cantelli's inequality: violated when a . p + b > 0, p = (x, y)
    above = module.halfspace_risk(final, np.array([0.0, 1.0]), -CORRIDOR, params=params)
    below = module.halfspace_risk(final, np.array([0.0, -1.0]), -CORRIDOR, params=params)
    return {"sigma_th": sigmas, "y_mean": mean[:, 1], "y_std": np.sqrt(cov[:, 1, 1]),
            "risk": np.minimum(1.0, above + below), "trajectory": trajectory}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--points", type=int, default=9)
    parser.add_argument("--max-sigma", type=float, default=0.2)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as directory:
        module = load_module(Path(directory))
        result = sweep(module, np.linspace(0.0, args.max_sigma, args.points), args.steps)
    print(f"after {args.steps} steps of dt = {module.DEFAULT_PARAMETERS['dt']} s, corridor |y| < {CORRIDOR} m:")
    print(" sigma_th   E[y]      sd(y)     risk bound")
    for s, m, d, r in zip(result["sigma_th"], result["y_mean"], result["y_std"], result["risk"]):
        print(f"  {s:6.3f}  {m:8.4f}  {d:8.4f}  {r:9.4f}")
    return result


if __name__ == "__main__":
    main()
