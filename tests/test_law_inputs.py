"""Disturbance laws whose keys read inputs (issue 24): a noise spread proportional to a commanded speed.

A normal, laplace, uniform or point law whose keys read inputs is location(u) + scale(u) x its standard law
(treeringc.frontend.read_laws.STANDARD_LAWS), so the updates are rewritten in the standard disturbance and every
target computes them through its run-time coefficients. Oracles, independent of the rewriting: a Monte Carlo
that samples each disturbance from the law as written (numpy's normal, laplace and uniform with the step's
input values), and the numpy module for the other targets (1e-12 relative). The error path: a variance that
turns negative under an input is a ValueError (numpy) or an error code (C, C++), naming the coefficient.
"""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from c_harness import CXX_FLAGS, C_FLAGS, compile_cached, compiler
from conftest import import_generated, system_of
from montecarlo import Z_LIMIT, central_samples, lifted, moment_values
from test_joint_parameters import assert_close

from treeringc import Options, load_spec_text, render
from treeringc.errors import SpecError

SPEC = """
treeringc: 1
name: lawin
inputs: [v, steer]
states:
  x: x + 0.1*v*cos(theta) + w_x
  y: y + 0.1*v*sin(theta) + w_y
  theta: theta + 0.1*v*steer + w_th + w_p
disturbances:
  w_x: {dist: normal, mean: 0.01*v, std: 0.05*v}
  w_y: {dist: laplace, loc: 0, scale: 0.02*v + 0.01}
  w_th: {dist: uniform, low: -0.02*v, high: 0.03*v}
  w_p: 0.01*steer
initial:
  x: 0
  y: {dist: normal, mean: 0, var: 0.01}
  theta: {dist: normal, mean: 0.1, std: 0.1}
moments: [x, y, x^2, y^2, x*y, cos(theta)]
"""
STEPS = 15
COORDINATES = {"central": True, "raw": False}
_made = {}


def _system(coordinates):
    if coordinates not in _made:
        _made[coordinates] = system_of(SPEC, Options(central=COORDINATES[coordinates]))
    return _made[coordinates]


def _inputs():
    k = np.arange(STEPS)
    return np.stack([1.0 + 0.8 * np.sin(k), 0.4 * np.cos(k)], axis=1)


def _paths(samples, rng):
    """(t, states) of the model with each disturbance drawn from its law as written, at the step's inputs."""
    x = np.zeros(samples)
    y = rng.normal(0.0, 0.1, samples)
    theta = rng.normal(0.1, 0.1, samples)
    yield 0, {"x": x, "y": y, "theta": theta}
    for t, (v, steer) in enumerate(_inputs(), 1):
        w_x = rng.normal(0.01 * v, 0.05 * v, samples)
        w_y = rng.laplace(0.0, 0.02 * v + 0.01, samples)
        w_th = rng.uniform(-0.02 * v, 0.03 * v, samples)
        x, y, theta = (x + 0.1 * v * np.cos(theta) + w_x, y + 0.1 * v * np.sin(theta) + w_y,
                       theta + 0.1 * v * steer + w_th + 0.01 * steer)
        yield t, {"x": x, "y": y, "theta": theta}


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
def test_moments_match_monte_carlo_of_the_written_laws(coordinates, tmp_path):
    module = import_generated(_system(coordinates), tmp_path)
    trajectory = module.propagate(module.initial_moments(), STEPS, _inputs())
    worst = 0.0
    for t, states in _paths(100_000, np.random.default_rng(7)):
        samples = lifted(states, ("theta",))
        means = {name: values.mean() for name, values in samples.items()}
        for k, name in enumerate(module.MOMENTS):
            values = central_samples(name, samples, means) if coordinates == "central" else moment_values(name, samples)
            spread = values.std() / np.sqrt(values.size)
            if spread == 0.0:
                continue
            worst = max(worst, abs(values.mean() - trajectory[t, k]) / spread)
    assert worst < Z_LIMIT, f"worst |z| = {worst:.2f}"


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
@pytest.mark.parametrize("language", ["jax", "casadi"])
def test_jax_and_casadi_equal_numpy(coordinates, language, tmp_path):
    backend = pytest.importorskip(language)
    if language == "jax":
        backend.config.update("jax_enable_x64", True)
    system = _system(coordinates)
    numpy_module, module = import_generated(system, tmp_path), import_generated(system, tmp_path, language)
    expected = numpy_module.propagate(numpy_module.initial_moments(), STEPS, _inputs())
    start = np.asarray(module.initial_moments(), dtype=float).ravel()
    if language == "casadi":
        got = np.asarray(module.propagate(start, inputs=_inputs().T), dtype=float).T
    else:
        got = np.asarray(module.propagate(start, STEPS, _inputs()), dtype=float)
    assert_close(got, expected)


C_DRIVER = r"""
#include <stdio.h>
#include "{name}.h"
#define NM {P}_N_MOMENTS
#define STEPS {steps}
int main(void)
{{
    double u[STEPS * 2], m0[NM], traj[(STEPS + 1) * NM];
    size_t i;
    int code;
    for (i = 0; i < STEPS * 2; ++i) if (scanf("%lf", &u[i]) != 1) return 2;
    {name}_initial_moments_default(m0);
    code = {name}_propagate(m0, STEPS, u, traj);
    printf("code %d %s\n", code, code ? {name}_coefficient_text(code) : "-");
    for (i = 0; i < (STEPS + 1) * NM; ++i) printf("%.17g\n", traj[i]);
    return 0;
}}
"""

CXX_DRIVER = r"""
#include <cstdio>
#include "{name}.hpp"
constexpr std::size_t NM = {name}::kNumMoments, STEPS = {steps};
int main()
{{
    double u[STEPS * 2], m0[NM], traj[(STEPS + 1) * NM];
    for (std::size_t i = 0; i < STEPS * 2; ++i) if (std::scanf("%lf", &u[i]) != 1) return 2;
    {name}::initial_moments_default(m0);
    const int code = {name}::propagate(m0, STEPS, u, traj);
    std::printf("code %d %s\n", code, code ? {name}::coefficient_text(code) : "-");
    for (std::size_t i = 0; i < (STEPS + 1) * NM; ++i) std::printf("%.17g\n", traj[i]);
    return 0;
}}
"""


def _binary(system, language, directory):
    tool = compiler("gcc" if language == "c" else "g++")
    if tool is None:
        pytest.skip(f"no {language} compiler")
    for generated in render(system, language):
        (directory / generated.name).write_text(generated.content)
    driver = (C_DRIVER if language == "c" else CXX_DRIVER).format(name=system.name, P=system.name.upper(), steps=STEPS)
    if language == "c":
        (directory / "driver.c").write_text(driver)
        command = [tool, *C_FLAGS, "-O1", "-o", "driver", "driver.c", f"{system.name}.c", "-lm"]
    else:
        (directory / "driver.cpp").write_text(driver)
        command = [tool, *CXX_FLAGS, "-O1", "-o", "driver", "driver.cpp"]
    return compile_cached(command, cwd=directory)


def _run(binary, u):
    text = " ".join(repr(float(v)) for v in u.ravel())
    return subprocess.run([str(binary)], input=text, capture_output=True, text=True, check=True).stdout.splitlines()


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_and_cpp_equal_numpy(coordinates, language, tmp_path):
    system = _system(coordinates)
    numpy_module = import_generated(system, tmp_path)
    expected = numpy_module.propagate(numpy_module.initial_moments(), STEPS, _inputs())
    out = _run(_binary(system, language, tmp_path), _inputs())
    assert out[0] == "code 0 -"
    assert_close(np.array(out[1:], dtype=float).reshape(expected.shape), expected)


NEGATIVE_VARIANCE = """
treeringc: 1
name: lawvar
inputs: [v]
states:
  x: x + w
disturbances:
  w: {dist: normal, mean: 0, var: 0.01*v}
initial:
  x: 0
moments: [x, x^2]
"""


@pytest.mark.parametrize("language", ["python", "c", "cpp"])
def test_a_variance_that_turns_negative_is_an_error_naming_the_coefficient(language, tmp_path):
    system = system_of(NEGATIVE_VARIANCE, Options(central=False))
    u = np.full((STEPS, 1), 1.0)
    u[3, 0] = -1.0
    if language == "python":
        module = import_generated(system, tmp_path)
        module.propagate(module.initial_moments(), STEPS, np.abs(u))
        with pytest.raises(ValueError, match=r"sqrt\(v\)"), pytest.warns(RuntimeWarning):
            module.propagate(module.initial_moments(), STEPS, u)
        return
    driver = (C_DRIVER if language == "c" else CXX_DRIVER).replace("STEPS * 2", "STEPS")
    for generated in render(system, language):
        (tmp_path / generated.name).write_text(generated.content)
    tool = compiler("gcc" if language == "c" else "g++")
    source = "driver.c" if language == "c" else "driver.cpp"
    (tmp_path / source).write_text(driver.format(name="lawvar", P="LAWVAR", steps=STEPS))
    command = [tool, *(C_FLAGS if language == "c" else CXX_FLAGS), "-O1", "-o", "driver", source]
    binary = compile_cached(command + (["lawvar.c", "-lm"] if language == "c" else []), cwd=tmp_path)
    assert _run(binary, np.abs(u))[0] == "code 0 -"
    code = _run(binary, u)[0]
    assert code.startswith("code ") and not code.startswith("code 0") and "v" in code


def test_a_gamma_scale_reading_an_input_is_refused_at_the_key():
    text = NEGATIVE_VARIANCE.replace("{dist: normal, mean: 0, var: 0.01*v}", "{dist: gamma, shape: 2, scale: v}")
    with pytest.raises(SpecError, match="gamma parameter 'scale' of disturbance 'w' reads an input") as raised:
        load_spec_text(text.encode(), "bad.yaml")
    assert (raised.value.location.line, raised.value.location.col) == (8, 37)   # the text opens with a newline


def test_the_rewritten_spec_warns_of_nothing_and_names_the_standard_laws():
    spec = load_spec_text(SPEC.encode(), "lawin.yaml")
    assert spec.warnings == ()     # w_p leaves the updates (a point), steer and v enter them: all are used
    laws = dict(spec.disturbances)
    assert (laws["w_x"].family, dict(laws["w_x"].params)) == ("normal", {"mean": 0, "var": 1})
    assert dict(laws["w_th"].params) == {"low": -1, "high": 1}
