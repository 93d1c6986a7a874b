"""Propagated moments against Monte Carlo of the original (un-lifted) systems, every moment and step."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from montecarlo import Z_LIMIT, lifted, worst_z, worst_z_each

N = 40_000
STEPS = 15


def run(module, simulate, inputs=None):
    m0 = module.initial_moments()
    trajectory = module.propagate(m0, STEPS, inputs) if inputs is not None else module.propagate(m0, STEPS)
    z, name, t = worst_z(module, trajectory, simulate())
    assert z < Z_LIMIT, f"moment {name} at step {t} is off by {z:.1f} standard errors"
    return trajectory


def dubins_car(rng):
    """The paper's car: Beta(10, 1000) speed and N(0.04, var 0.03) heading increments."""
    x, y, v = np.zeros(N), np.zeros(N), np.ones(N)
    theta = rng.normal(0, 0.01, N)
    for t in range(STEPS + 1):
        yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
        x, y = x + v * np.cos(theta), y + v * np.sin(theta)
        v = v + rng.beta(10, 1000, N)
        theta = theta + rng.normal(0.04, np.sqrt(0.03), N)


def test_dubins_car_of_the_paper(compile_python):
    module = compile_python(ROOT / "specs" / "dubins.yaml")
    run(module, lambda: dubins_car(np.random.default_rng(1)))


def test_unicycle_with_inputs_and_uncertain_initial_angle(compile_python):
    module = compile_python(ROOT / "specs" / "unicycle_inputs.yaml")
    rng = np.random.default_rng(2)
    inputs = np.column_stack([np.linspace(-1, 1, STEPS), np.sin(np.arange(STEPS))])
    dt = 0.1

    def simulate():
        x = np.zeros(N)
        y = rng.normal(0, 0.1, N)
        v = rng.uniform(0.9, 1.1, N)
        theta = rng.normal(0.3, 0.2, N)
        for t in range(STEPS + 1):
            yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
            if t == STEPS:
                return
            u_v, u_theta = inputs[t]
            x, y = x + dt * v * np.cos(theta), y + dt * v * np.sin(theta)
            v = v + dt * u_v + rng.normal(0, 0.05, N)
            theta = theta + dt * u_theta + rng.uniform(-0.05, 0.05, N)

    run(module, simulate, inputs)


def test_nonlinear_polynomial_chain(compile_python):
    module = compile_python(ROOT / "specs" / "polynomial_chain.yaml")
    rng = np.random.default_rng(3)

    def simulate():
        p = rng.normal(1, 0.3, N)
        q = rng.exponential(1 / 4, N)
        r = np.zeros(N)
        for t in range(STEPS + 1):
            yield t, {"p": p, "q": q, "r": r}
            p, q, r = (0.9 * p + rng.laplace(0.1, 0.2, N),
                       0.8 * q + 0.1 * p**2 + rng.gamma(2, 0.05, N),
                       0.7 * r + 0.1 * p * q + rng.choice([-0.1, 0, 0.2], N, p=[0.3, 0.5, 0.2]))

    run(module, simulate)


MIXED = """
treeringc: 1
name: mixed
states:
  x: 0.5*x + w*cos(theta) + sin(2*theta + pi/4)
  theta: theta + 0.5*w + w2
disturbances:
  w: {dist: uniform, low: -0.2, high: 0.4}
  w2: {dist: normal, mean: 0, std: 0.1}
initial:
  x: {dist: laplace, loc: 0, scale: 0.1}
  theta: {dist: uniform, low: 0, high: 1}
moments: [x, x^2, x^3]
"""


@pytest.mark.parametrize("form", ["reduced", "unreduced"])
def test_one_noise_drives_a_position_polynomially_and_a_heading_inside_cos(compile_python, form):
    """E[w^k cos(a w)^m sin(b w)^n] mixed moments, integer angle multiples, an irrational constant phase."""
    from treeringc.pipeline import Options

    module = compile_python(MIXED, Options(form=form))
    rng = np.random.default_rng(4)

    def simulate():
        x = rng.laplace(0, 0.1, N)
        theta = rng.uniform(0, 1, N)
        for t in range(STEPS + 1):
            yield t, lifted({"x": x, "theta": theta}, ["theta"])
            w = rng.uniform(-0.2, 0.4, N)
            x = 0.5 * x + w * np.cos(theta) + np.sin(2 * theta + np.pi / 4)
            theta = theta + 0.5 * w + rng.normal(0, 0.1, N)

    run(module, simulate)


def test_a_wrong_coefficient_is_caught(compile_python):
    """The oracle itself must be able to fail: perturb one folded coefficient by 1 %."""
    module = compile_python(ROOT / "specs" / "dubins.yaml")
    original, original_one = module.step, module._step_one

    def perturbed(m, u=None):
        out = original(m, u)
        out[..., module.INDEX["x^2"]] *= 1.01
        return out

    def perturbed_one(m):      # one trajectory: propagate steps on Python floats
        out = original_one(m)
        out[module.INDEX["x^2"]] *= 1.01
        return out

    module.step, module._step_one = perturbed, perturbed_one
    with pytest.raises(AssertionError, match="x\\^2"):
        run(module, lambda: dubins_car(np.random.default_rng(1)))


def test_worst_z_each_is_worst_z_of_each_trajectory():
    """One pass over the samples for several trajectories gives each one's worst_z: the exact moments of a
    Gaussian random walk, and the same with a planted error of 10% in E[x^2] from step 3 on."""
    from types import SimpleNamespace

    module = SimpleNamespace(MOMENTS=["x", "x^2", "c"])
    steps = np.arange(6)
    exact = np.stack([0.1 * steps, 0.01 * steps ** 2 + 0.04 * steps + 1.0, np.ones(6)], axis=1)
    planted = exact.copy()
    planted[3:, 1] *= 1.1

    def path():
        rng = np.random.default_rng(3)
        x = rng.normal(0.0, 1.0, 20_000)
        for t in steps:
            yield int(t), {"x": x, "c": np.ones_like(x)}
            x = x + rng.normal(0.1, 0.2, x.size)
    each = worst_z_each(module, {"exact": exact, "planted": planted}, path())
    assert each == {"exact": worst_z(module, exact, path()), "planted": worst_z(module, planted, path())}
    assert each["exact"][0] < Z_LIMIT < each["planted"][0] and each["planted"][1] == "x^2" and each["planted"][2] >= 3
