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
- the run-time exponential (inputs inside A): time per step of a unicycle whose speed and turn rate are inputs,
  in Python (one trajectory, Python floats) and C (-O2, one trajectory), at input sizes needing s = 1, 10, 100
  substeps, against the same model with the inputs made constants (compile-time exponential, same basis) as
  baseline; and the relative error of the step, and of scipy.linalg.expm, against the exponential of the
  augmented matrix (probed from `rhs`) taken by mpmath at 40 digits.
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
from treeringc.options import Options  # noqa: E402

RAW = Options(central=False)     # the figures below are of the raw moments (the README's table)
from treeringc.algebra.generator import exact_step, moment_ode  # noqa: E402
from treeringc.algebra.lift import lift_sde  # noqa: E402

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


def compile_cost(repeat: int, orders=(1, 2, 3, 4)) -> None:
    print("compile time, car with heading diffusion, moments of x, y up to order K")
    print(f"{'K':>2} {'moments':>8} {'moment ODE s':>13} {'expm s':>8} {'exact total s':>14} "
          f"{'EM moments':>11} {'EM s':>7} {'ratio':>6}")
    for order in orders:
        spec = load_spec_text(CAR.format(method="exact", order=order).encode(), "car.yaml")
        sde = lift_sde(spec)
        t_ode, ode = best(lambda: moment_ode(sde), repeat)
        t_expm, _ = best(lambda: exact_step(sde, ode, spec.time.dt), repeat)
        t_total, system = best(lambda: build_system(spec, RAW), repeat)
        em_spec = load_spec_text(CAR.format(method="euler-maruyama", order=order).encode(), "car.yaml")
        t_em, em = best(lambda: build_system(em_spec, RAW), repeat)
        print(f"{order:>2} {system.n_moments:>8} {t_ode:>13.3f} {t_expm:>8.3f} {t_total:>14.3f} "
              f"{em.n_moments:>11} {t_em:>7.3f} {t_total / t_em:>6.1f}")


def digits() -> None:
    import importlib.util
    import tempfile

    from scipy.linalg import expm

    from treeringc import render

    system = build_system(load_spec_text(INTEGRATOR.encode(), "di.yaml"), RAW)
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


UNICYCLE = """treeringc: 1
name: uni
{constants}time: {{continuous: true, dt: 0.1, discretise: exact}}
wiener: [W]
{inputs}states:
  x: {{drift: u_v*cos(theta)}}
  y: {{drift: u_v*sin(theta), diffusion: {{W: 0.05}}}}
  theta: {{drift: u_w + 0.1, diffusion: {{W: 0.3}}}}
moments: [{{order: 2, of: [x, y]}}]
"""


def _load(system, directory: Path):
    import importlib.util

    from treeringc import render

    (generated,) = render(system, "python")
    path = directory / f"{system.name}_{abs(hash(generated.content))}.py"
    path.write_text(generated.content)
    loader = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(module)
    return module


def _c_step_seconds(system, directory: Path, u, repeat: int, steps: int) -> float:
    """Seconds per step of NAME_propagate in C (-O2), through ctypes."""
    import ctypes
    import subprocess

    from treeringc import render

    files = render(system, "c")
    directory = directory / f"c{abs(hash(files[-1].content))}"   # dlopen caches by path: one per system
    directory.mkdir(exist_ok=True)
    for generated in files:
        (directory / generated.name).write_text(generated.content)
    library = directory / f"lib{system.name}.so"
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(library), str(directory / f"{system.name}.c"), "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(library))
    n = system.n_moments
    m0 = (ctypes.c_double * n)(*([0.5] * n))
    inputs = (ctypes.c_double * max(1, steps * len(u)))(*(list(u) * steps))
    traj = (ctypes.c_double * ((steps + 1) * n))()
    propagate = getattr(lib, f"{system.name}_propagate")
    propagate.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p]
    seconds, _ = best(lambda: propagate(m0, steps, inputs if u else None, traj), repeat)
    return seconds / steps


def runtime_exponential(repeat: int, sizes=(1.0, 20.0, 240.0), steps=None) -> None:
    import tempfile

    import mpmath
    from scipy.linalg import expm

    runtime = build_system(load_spec_text(UNICYCLE.format(constants="", inputs="inputs: [u_v, u_w]\n").encode(),
                                          "uni.yaml"))
    print(f"\nrun-time exponential: unicycle, speed and turn rate as inputs ({runtime.n_moments} moments), "
          "time per step, one trajectory")
    print(f"{'|u|':>6} {'s':>4} {'Python us':>10} {'const Py us':>12} {'ratio':>6} {'C us':>8} {'const C us':>11} "
          f"{'ratio':>6} {'error':>8} {'scipy error':>12}")
    with tempfile.TemporaryDirectory() as name:
        directory = Path(name)
        module = _load(runtime, directory)
        n = runtime.n_moments
        for size in sizes:
            u = [size, size / 4]
            constant = build_system(load_spec_text(UNICYCLE.format(
                constants=f"constants: {{u_v: {u[0]}, u_w: {u[1]}}}\n", inputs="").encode(), "uni.yaml"))
            baseline = _load(constant, directory)
            m = module.initial_moments(x=0.3, y=-0.2, theta=0.4)
            substeps = max(1, int(np.ceil(module.DT * module._norm_bound(u))))
            steps = steps or (2000 if substeps < 50 else 200)
            inputs = np.tile(u, (steps, 1))
            t_py, _ = best(lambda: module.propagate(m, inputs=inputs), repeat)
            t_const, _ = best(lambda: baseline.propagate(m, steps), repeat)
            t_c = _c_step_seconds(runtime, directory, u, repeat, steps)
            t_c_const = _c_step_seconds(constant, directory, [], repeat, 20 * steps)
            b = module.rhs(np.zeros(n), u)
            a = np.stack([module.rhs(np.eye(n)[j], u) - b for j in range(n)], axis=1)
            augmented = np.zeros((n + 1, n + 1))
            augmented[:n, :n], augmented[:n, n] = a, b
            start = np.append(m, 1.0)
            with mpmath.workdps(40):   # the exponential of the same (double) matrix to 40 digits
                high = mpmath.expm(mpmath.matrix(augmented.tolist()) * mpmath.mpf(module.DT))
                reference = np.array([float(mpmath.fsum(high[i, j] * mpmath.mpf(float(v)) for j, v in enumerate(start)))
                                      for i in range(n)])
            scale = np.max(np.abs(reference))
            error = float(np.max(np.abs(module.step(m, u) - reference)) / scale)
            scipy_error = float(np.max(np.abs((expm(augmented * module.DT) @ start)[:n] - reference)) / scale)
            print(f"{size:>6.0f} {substeps:>4} {t_py / steps * 1e6:>10.1f} {t_const / steps * 1e6:>12.1f} "
                  f"{t_py / t_const:>6.0f} {t_c * 1e6:>8.2f} {t_c_const * 1e6:>11.3f} {t_c / t_c_const:>6.0f} "
                  f"{error:>8.1e} {scipy_error:>12.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args()
    if args.smoke:
        compile_cost(1, orders=(1,))
        digits()
        runtime_exponential(1, sizes=(1.0,), steps=10)
        return
    compile_cost(args.repeat)
    digits()
    runtime_exponential(args.repeat)


if __name__ == "__main__":
    main()
