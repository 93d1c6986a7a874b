"""The uniform law's E[w^k cos(c w)], E[w^k sin(c w)] for k >= 1 at a run-time frequency c (issue 24): the
power series of int_0^1 v^k cos/sin(t v) dv below |t| = uniform_switch(k), its closed form (integration by
parts) above, t = c * half-width.

Oracles: the integral in 300-digit arithmetic (the same by-parts formula, whose cancellation 300 digits
absorb) cross-checked against mpmath quadrature, over t from 1e-12 to 1e8 and across the switch; the same
spec with the input written in as a constant (folded at compile time by the 50-digit numeric path, which
never reads the run-time forms), in every target; and a Monte Carlo of the model.
"""
from __future__ import annotations

import subprocess

import mpmath
import numpy as np
import pytest
import sympy

from c_harness import CXX_FLAGS, C_FLAGS, compile_cached, compiler
from conftest import import_generated, system_of
from montecarlo import Z_LIMIT, lifted, moment_values
from test_joint_parameters import assert_close

from treeringc import Options, load_spec_text, render
from treeringc.backends.shared.python_family import ProgramPrinter
from treeringc.errors import SpecError
from treeringc.laws.arithmetic import UNIFORM_RUNTIME_MOST_POWER, uniform_half_integral, uniform_switch

# the documented accuracy (docs/spec-format.md): error / max(|value|, 1 / ((k + 1) max(1, |t|))), the scale of
# the integral's terms; measured 4.8e-15 (k = 8 just above its switch)
ACCURACY = 1e-14
GRID = [1e-12, 1e-6, 1e-3, 0.1, 0.5, 1, 2, 2.9999, 3, 3.0001, 3.5, 3.9999, 4, 4.0001, 6, 10, 31.7, 100, 1e3,
        1e4, 1e8]


def _reference(k, t):
    with mpmath.workdps(300):
        t = mpmath.mpf(t)
        cosine, sine = mpmath.sin(t) / t, (1 - mpmath.cos(t)) / t
        for i in range(1, k + 1):
            cosine, sine = mpmath.sin(t) / t - i / t * sine, -mpmath.cos(t) / t + i / t * cosine
        return cosine if k % 2 == 0 else sine


def test_the_reference_is_the_quadrature():
    mpmath.mp.dps = 30
    for k in (1, 2, 5, 8):
        for t in (1e-3, 0.7, 3.0, 4.0, 25.0):
            f = (lambda v: v ** k * mpmath.cos(t * v)) if k % 2 == 0 else (lambda v: v ** k * mpmath.sin(t * v))
            quadrature = mpmath.quad(f, mpmath.linspace(0, 1, 2 + int(t // 2)))
            assert abs(quadrature - _reference(k, t)) < mpmath.mpf(10) ** -25


@pytest.mark.parametrize("k", range(1, UNIFORM_RUNTIME_MOST_POWER + 1))
def test_run_time_form_within_the_stated_accuracy(k):
    t = sympy.Symbol("t", real=True)
    text = ProgramPrinter().doprint(uniform_half_integral(k, t))    # what the numpy module evaluates
    switch = uniform_switch(k)
    for x in GRID + [switch * (1 - 1e-15), switch * (1 + 1e-15)]:
        for value in (x, -x):
            with np.errstate(over="ignore", invalid="ignore"):   # the untaken series at |t| = 1e8 overflows
                got = float(eval(text, {"np": np, "t": np.float64(value)}))   # our own printed formula
            exact = float(_reference(k, value))
            scale = max(abs(exact), 1.0 / ((k + 1) * max(1.0, abs(value))))
            assert abs(got - exact) <= ACCURACY * scale, (k, value, got, exact)


SPEC = """
treeringc: 1
name: unif
inputs: [v]
states:
  x: x + w*cos(theta) + w^2*sin(theta)
  theta: theta + v*w
disturbances:
  w: {dist: uniform, low: -0.5, high: 1.5}
initial:
  x: 0
  theta: 0.3
moments: [x, x^2]
"""
STEPS = 8
# t = v * half-width (1): below, at and above every switch, small and large
RAW_SPEEDS = [1e-7, 0.3, 2.999, 3.0, 3.001, 4.5, 50.0]
# central coordinates subtract run-time coefficients in their variances: at tiny frequencies they lose digits
# for every family (a laplace law the same), so they are compared at frequencies of order 1 and above
CENTRAL_SPEEDS = [1.0, 2.999, 3.001, 4.5, 50.0]
_made = {}


def _systems(central):
    if central not in _made:
        options = Options(central=central)
        speeds = CENTRAL_SPEEDS if central else RAW_SPEEDS
        _made[central] = (system_of(SPEC, options),
                          [system_of(SPEC.replace("inputs: [v]\n", f"constants: {{v: {v!r}}}\n"), options)
                           for v in speeds], speeds)
    return _made[central]


def _folded(central, tmp_path):
    _, folded, speeds = _systems(central)
    for v, system in zip(speeds, folded):
        module = import_generated(system, tmp_path)
        yield v, module.propagate(module.initial_moments(), STEPS)


@pytest.mark.parametrize("central", [False, True])
@pytest.mark.parametrize("language", ["python", "jax", "casadi"])
def test_python_family_equals_the_folded_frequency(central, language, tmp_path):
    if language != "python":
        backend = pytest.importorskip(language)
        if language == "jax":
            backend.config.update("jax_enable_x64", True)
    system, _, _ = _systems(central)
    module = import_generated(system, tmp_path, language)
    for v, expected in _folded(central, tmp_path):
        start = np.asarray(module.initial_moments(), dtype=float).ravel()
        u = np.full((STEPS, 1), v)
        if language == "casadi":
            got = np.asarray(module.propagate(start, inputs=u.T), dtype=float).T
        else:
            got = np.asarray(module.propagate(start, STEPS, u), dtype=float)
        assert_close(got, expected)


C_DRIVER = r"""
#include <stdio.h>
#include "unif.h"
int main(void)
{
    double u[STEPS], m0[UNIF_N_MOMENTS], traj[(STEPS + 1) * UNIF_N_MOMENTS];
    size_t i;
    for (i = 0; i < STEPS; ++i) if (scanf("%lf", &u[i]) != 1) return 2;
    unif_initial_moments_default(m0);
    printf("%d\n", unif_propagate(m0, STEPS, u, traj));
    for (i = 0; i < (STEPS + 1) * UNIF_N_MOMENTS; ++i) printf("%.17g\n", traj[i]);
    return 0;
}
"""
CXX_DRIVER = r"""
#include <cstdio>
#include "unif.hpp"
int main()
{
    double u[STEPS], m0[unif::kNumMoments], traj[(STEPS + 1) * unif::kNumMoments];
    for (std::size_t i = 0; i < STEPS; ++i) if (std::scanf("%lf", &u[i]) != 1) return 2;
    unif::initial_moments_default(m0);
    std::printf("%d\n", unif::propagate(m0, STEPS, u, traj));
    for (std::size_t i = 0; i < (STEPS + 1) * unif::kNumMoments; ++i) std::printf("%.17g\n", traj[i]);
    return 0;
}
"""


@pytest.mark.parametrize("central", [False, True])
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_and_cpp_equal_the_folded_frequency(central, language, tmp_path):
    tool = compiler("gcc" if language == "c" else "g++")
    if tool is None:
        pytest.skip(f"no {language} compiler")
    system, _, _ = _systems(central)
    for generated in render(system, language):
        (tmp_path / generated.name).write_text(generated.content)
    source = "driver.c" if language == "c" else "driver.cpp"
    (tmp_path / source).write_text(f"#define STEPS {STEPS}\n" + (C_DRIVER if language == "c" else CXX_DRIVER))
    command = [tool, *(C_FLAGS if language == "c" else CXX_FLAGS), "-O1", "-o", "driver", source]
    binary = compile_cached(command + (["unif.c", "-lm"] if language == "c" else []), cwd=tmp_path)
    for v, expected in _folded(central, tmp_path):
        out = subprocess.run([str(binary)], input=" ".join([repr(v)] * STEPS), capture_output=True, text=True,
                             check=True).stdout.split()
        assert out[0] == "0"
        assert_close(np.array(out[1:], dtype=float).reshape(expected.shape), expected)


def test_monte_carlo_with_a_varying_frequency(tmp_path):
    module = import_generated(_systems(False)[0], tmp_path)
    u = np.array([0.0, 1e-4, 0.8, 2.9, 3.1, 3.9, 4.2, 12.0])[:, None]
    trajectory = module.propagate(module.initial_moments(), len(u), u)
    rng = np.random.default_rng(4)
    x, theta = np.zeros(100_000), np.full(100_000, 0.3)
    for t, (v,) in enumerate(u, 1):
        w = rng.uniform(-0.5, 1.5, x.size)
        x, theta = x + w * np.cos(theta) + w ** 2 * np.sin(theta), theta + v * w
        samples = lifted({"x": x, "theta": theta}, ("theta",))
        for k, name in enumerate(module.MOMENTS):
            values = moment_values(name, samples)
            if values.std() < 1e-12:     # cos(theta) after a step at frequency 0: a number (vector sin rounds)
                assert trajectory[t, k] == pytest.approx(values.mean(), rel=1e-12)
                continue
            z = (values.mean() - trajectory[t, k]) / (values.std() / np.sqrt(values.size))
            assert abs(z) < Z_LIMIT, (t, name, z)


def test_jax_derivative_across_the_switch(tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = _systems(False)[0]
    jax_module, numpy_module = import_generated(system, tmp_path, "jax"), import_generated(system, tmp_path)
    k = list(numpy_module.MOMENTS).index("x^2")

    def final(module, v):
        return module.propagate(module.initial_moments(), 3, v * np.ones((3, 1)))[-1, k]

    gradient = jax.grad(lambda v: final(jax_module, v))
    for v in (1e-3, 2.9, 3.1, 3.99, 4.01, 9.0):
        h = 1e-6
        fd = (final(numpy_module, v + h) - final(numpy_module, v - h)) / (2 * h)
        assert float(gradient(v)) == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_beta_at_a_run_time_frequency_names_the_family_and_key():
    text = SPEC.replace("{dist: uniform, low: -0.5, high: 1.5}", "{dist: beta, alpha: 2, beta: 3}")
    with pytest.raises(SpecError, match="beta") as raised:
        system_of(text, Options(central=False))
    assert "alpha" in str(raised.value) and "characteristic function" in str(raised.value)


def test_a_power_above_the_tested_range_is_refused_naming_it():
    text = SPEC.replace("w^2*sin(theta)", "w^9*sin(theta)")
    with pytest.raises(SpecError, match="k <= 8"):
        system_of(text, Options(central=False))
