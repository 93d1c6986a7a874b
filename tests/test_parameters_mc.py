"""Parameterised propagators with non-default parameter values against hand-written Monte Carlo simulators of
the original systems (tests/montecarlo.py: z-scores over every moment and step)."""
from __future__ import annotations

import numpy as np

from montecarlo import Z_LIMIT, lifted, worst_z
from parametric_specs import SPECS

N = 40_000
STEPS = 15


def check(module, params, simulate, inputs=None, **point):
    m0 = module.initial_moments(params=params, **point)
    trajectory = module.propagate(m0, STEPS, inputs, params=params)
    z, name, t = worst_z(module, trajectory, simulate())
    assert z < Z_LIMIT, f"moment {name} at step {t} is off by {z:.1f} standard errors"


def simulate_car(p, rng, inputs, x, y, theta, v=None):
    """Sample paths of SPECS["car"] under the parameter values p from the initial samples x, y, theta (v from
    its law): (t, lifted states) for t = 0..len(inputs)."""
    v = rng.uniform(0.8, p["v_max"], x.size) if v is None else v
    for t in range(len(inputs) + 1):
        yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
        if t == len(inputs):
            return
        x, y = x + p["dt"] * v * np.cos(theta + p["phi"]), y + p["dt"] * v * np.sin(theta)
        v = v + p["sigma_v"] * rng.normal(0, 1, x.size)
        theta = theta + p["dt"] * inputs[t, 0] + p["sigma_th"] * rng.normal(0, 1, x.size)


def test_car_with_wider_noise_and_another_time_step(compile_python):
    module = compile_python(SPECS["car"])
    params = {"dt": 0.2, "sigma_th": 0.3, "sigma_v": 0.1, "v_max": 1.5, "phi": -0.2}
    inputs = np.column_stack([np.sin(np.arange(STEPS))])
    rng = np.random.default_rng(11)
    check(module, params, lambda: simulate_car(params, rng, inputs, np.zeros(N), np.zeros(N),
                                               rng.normal(0.1, params["sigma_th"], N)), inputs)


FAMILY_PARAMS = {"a": 0.8, "mu": -0.2, "s": 0.3, "lo": -0.5, "hi": 0.2, "al": 3.0, "be": 2.0, "k": 0.8, "sc": 0.5,
                 "r": 2.0, "l": -0.1, "b": 0.2, "p": 0.1, "v1": 0.4, "c0": 0.05}


def simulate_families(p, rng, steps=STEPS, n=N):
    """Sample paths of SPECS["families"] under the parameter values p: (t, states) for t = 0..steps."""
    x = rng.normal(p["mu"], p["s"], n)
    y = rng.gamma(p["k"], p["sc"], n)
    for t in range(steps + 1):
        yield t, {"x": x, "y": y}
        w_n = rng.normal(p["mu"], p["s"], n)
        x_next = p["a"] * x + w_n + rng.uniform(p["lo"], p["hi"], n) + rng.beta(p["al"], p["be"], n)
        y = (p["a"] * y + rng.gamma(p["k"], p["sc"], n) + rng.exponential(1 / p["r"], n)
             + rng.laplace(p["l"], p["b"], n) + rng.choice([-0.1, 0.0, p["v1"]], n, p=[p["p"], 0.5, 0.5 - p["p"]])
             + p["c0"] + x * w_n)
        x = x_next


def test_every_family_with_parameters(compile_python):
    module = compile_python(SPECS["families"])
    rng = np.random.default_rng(12)
    check(module, FAMILY_PARAMS, lambda: simulate_families(FAMILY_PARAMS, rng))


def test_trigonometric_moments_of_parametric_laws(compile_python):
    module = compile_python(SPECS["trig"])
    params = {"s": 0.5, "f": 0.7, "k": 1.7, "sc": 0.4, "b": 0.4, "h": 0.9, "q": 0.3, "z": 1.1}
    rng = np.random.default_rng(13)

    def simulate():
        p = params
        x, y = np.zeros(N), np.zeros(N)
        theta = rng.uniform(-p["h"], p["h"], N)
        phi = np.zeros(N)   # started at 0 (below): sin and cos of 0 are exact
        for t in range(STEPS + 1):
            yield t, lifted({"x": x, "y": y, "theta": theta, "phi": phi}, ["theta", "phi"])
            w_n = rng.normal(0, p["s"], N)
            w_g = rng.gamma(p["k"], p["sc"], N)
            w_u = rng.uniform(-p["h"], p["h"], N)
            w_l = rng.laplace(0, p["b"], N)
            w_d = rng.choice([0.0, p["z"]], N, p=[p["q"], 1 - p["q"]])
            x, y, theta, phi = (x + np.cos(theta) + w_n * np.cos(phi), y + np.sin(phi) + w_g * np.sin(theta),
                                theta + w_n + p["f"] * w_g + w_u, phi + 2 * w_l + w_d + p["f"] * w_n)

    check(module, params, simulate, phi=0.0)


def test_exponential_and_point_laws_with_inputs(compile_python):
    module = compile_python(SPECS["misc"])
    params = {"tau": 3.0, "r": 1.5, "c": -0.3, "g": 0.8}
    inputs = np.column_stack([np.cos(np.arange(STEPS))])
    rng = np.random.default_rng(14)

    def simulate():
        p = params
        x = rng.exponential(1 / p["r"], N)
        theta = np.full(N, p["c"])
        z = rng.uniform(0.5, 1.5, N)
        for t in range(STEPS + 1):
            yield t, lifted({"x": x, "theta": theta, "z": z}, ["theta"])
            if t == STEPS:
                return
            w_e = rng.exponential(1 / p["r"], N)
            u = inputs[t, 0]
            x, theta, z = (x - x / p["tau"] + p["g"] * u + w_e, theta + p["c"] + w_e / 2 + p["g"] * u,
                           z + p["c"] * np.cos(theta) + p["c"])

    check(module, params, simulate, inputs)
