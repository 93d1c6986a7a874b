"""Continuous-time specs (issue 16): compile cost of the exact step and the digits that survive.

    PYTHONPATH=$PWD python bench/bench_sde.py [--repeat 3]

In one run it prints
- compile time of the car with heading diffusion (specs/car_sde.yaml's model) with all moments of x, y up to
  order K, split into the moment ODE (generator completion) and the compile-time matrix exponential
  (mpmath, 50 digits), against the same model discretised by Euler-Maruyama (the discrete TreeRing) as
  baseline, with basis sizes;
- digits: the double integrator with white acceleration noise, stepped exactly for 1000 steps, against Van
  Loan's recursion in double (scipy), near the origin and far from it (p = 1e4, 1e6): the relative error of
  the raw moments and of the covariance recovered from them.
Times are the minimum over --repeat runs.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from treeringc import build_system, load_spec_text  # noqa: E402
from treeringc.generator import exact_step, moment_ode  # noqa: E402
from treeringc.lift import lift_sde  # noqa: E402

CAR = """treeringc: 1
name: car
constants: {{omega: 0.3}}
time: {{continuous: true, dt: 0.1, discretise: {method}}}
wiener: [W_v, W_theta]
states:
  x: {{drift: v*cos(theta)}}
  y: {{drift: v*sin(theta)}}
  v: {{diffusion: {{W_v: 0.05}}}}
  theta: {{drift: omega, diffusion: {{W_theta: 0.2}}}}
moments: [{{order: {order}, of: [x, y]}}]
"""

INTEGRATOR = """treeringc: 1
name: di
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
states:
  p: {drift: v}
  v: {diffusion: {W: 0.5}}
moments: [{order: 2, of: [p, v]}]
"""


def best(function, repeat):
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - started)
    return min(times), result


def compile_cost(repeat: int) -> None:
    print("compile time, car with heading diffusion, moments of x, y up to order K")
    print(f"{'K':>2} {'moments':>8} {'moment ODE s':>13} {'expm s':>8} {'exact total s':>14} "
          f"{'EM moments':>11} {'EM s':>7} {'ratio':>6}")
    for order in (1, 2, 3, 4):
        spec = load_spec_text(CAR.format(method="exact", order=order).encode(), "car.yaml")
        sde = lift_sde(spec)
        t_ode, ode = best(lambda: moment_ode(sde), repeat)
        t_expm, _ = best(lambda: exact_step(sde, ode, spec.time.dt), repeat)
        t_total, system = best(lambda: build_system(spec), repeat)
        em_spec = load_spec_text(CAR.format(method="euler-maruyama", order=order).encode(), "car.yaml")
        t_em, em = best(lambda: build_system(em_spec), repeat)
        print(f"{order:>2} {system.n_moments:>8} {t_ode:>13.3f} {t_expm:>8.3f} {t_total:>14.3f} "
              f"{em.n_moments:>11} {t_em:>7.3f} {t_total / t_em:>6.1f}")


def digits() -> None:
    import importlib.util
    import tempfile

    from scipy.linalg import expm

    from treeringc import render

    system = build_system(load_spec_text(INTEGRATOR.encode(), "di.yaml"))
    with tempfile.TemporaryDirectory() as directory:
        (generated,) = render(system, "python")
        path = Path(directory) / generated.name
        path.write_text(generated.content)
        loader = importlib.util.spec_from_file_location("di_module", path)
        module = importlib.util.module_from_spec(loader)
        loader.loader.exec_module(module)
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    G = np.array([[0.0], [0.5]])
    M = np.zeros((4, 4))
    M[:2, :2], M[:2, 2:], M[2:, 2:] = -F, G @ G.T, F.T
    E = expm(M * 0.1)
    phi = E[2:, 2:].T
    Q = phi @ E[:2, 2:]
    print("\ndigits after 1000 exact steps of the double integrator, against Van Loan in double")
    print(f"{'p0':>8} {'raw moments rel err':>20} {'covariance rel err':>19} {'covariance digits':>18}")
    for p0 in (0.0, 1e4, 1e6):
        mean, cov = np.array([p0, 1.0]), np.array([[1e-4, 0.0], [0.0, 1e-4]])
        second = cov + np.outer(mean, mean)
        m = np.array([mean[0], mean[1], second[0, 0], second[0, 1], second[1, 1]])
        order = [module.INDEX[name] for name in ("p", "v", "p^2", "p*v", "v^2")]
        state = np.empty(len(module.MOMENTS))
        state[order] = m
        final = module.propagate(state, 1000)[-1][order]
        for _ in range(1000):
            mean, cov = phi @ mean, phi @ cov @ phi.T + Q
        second = cov + np.outer(mean, mean)
        expected = np.array([mean[0], mean[1], second[0, 0], second[0, 1], second[1, 1]])
        raw = float(np.max(np.abs(final - expected) / np.abs(expected)))
        got_cov = np.array([[final[2] - final[0] ** 2, final[3] - final[0] * final[1]],
                            [final[3] - final[0] * final[1], final[4] - final[1] ** 2]])
        cov_err = float(np.max(np.abs(got_cov - cov)) / np.max(np.abs(cov)))
        print(f"{p0:>8.0e} {raw:>20.2e} {cov_err:>19.2e} {-np.log10(max(cov_err, 1e-17)):>18.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    compile_cost(args.repeat)
    digits()


if __name__ == "__main__":
    main()
