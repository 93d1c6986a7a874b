"""Run-time parameters inside a joint (mvnormal) initial law (issue 24): its mean and covariance entries are
parameters like those of any law, in every target, raw and central.

Oracles, independent of the feature: the same spec with the parameter values written in as constants (its
joint law folded at 50 digits by the numeric recursion, not the run-time closed forms), to 1e-12 relative;
and a Monte Carlo of the initial law itself (numpy's multivariate normal) under non-default parameters.
The run-time check: a covariance that is not positive semi-definite under the given values is a ValueError
(numpy), an error code of prepare (C, C++).
"""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from c_harness import CXX_FLAGS, C_FLAGS, compile_cached, compiler
from conftest import import_generated, system_of
from montecarlo import Z_LIMIT, central_samples, lifted, moment_values
from parametric_specs import substituted

from treeringc import Options, load_spec_text, render
from treeringc.errors import SpecError
from treeringc.tools.simulate import initial_samples

# the group mixes a polynomial state and an angle, in an order that is not the declared one; r correlates them
SPEC = """
treeringc: 1
name: pjoint
parameters:
  s: 0.3
  r: 0.1
  m: 0.2
  dt: 0.1
inputs: [u]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*u
  theta: theta + dt*w
disturbances:
  w: {dist: normal, std: 1}
initial:
  v: 1
  pose: {dist: mvnormal, of: [x, theta, y], mean: [m, 0.1, 0], cov: [[s^2, r*s, 0], [r*s, 0.04, 0], [0, 0, s]]}
moments: [x, y, x^2, y^2, x*y]
"""
VALUES = [{"s": 0.3, "r": 0.1, "m": 0.2, "dt": 0.1},
          {"s": 0.55, "r": -0.18, "m": -0.7, "dt": 0.2},
          {"s": 0.05, "r": 0.04, "m": 3.0, "dt": 0.05}]
BAD = {"s": 0.3, "r": 0.5, "m": 0.0, "dt": 0.1}       # r s > sqrt(s^2 * 0.04): cov is not semi-definite
STEPS = 30
COORDINATES = {"central": True, "raw": False}

_made = {}


def assert_close(actual, expected, rtol=1e-12):
    """As test_parameters.assert_close (relative to max(|value|, 1% of that moment's largest magnitude over the
    horizon)), with a moment that is 0 over the whole horizon (an entry the joint law's zeros keep 0) asked
    to be exactly 0."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = np.maximum(np.abs(expected), np.abs(expected).max(axis=0, keepdims=True) * 1e-2)
    zero = scale == 0
    np.testing.assert_array_equal(actual[zero], 0.0)
    error = np.abs(actual - expected)[~zero] / scale[~zero]
    assert error.max() <= rtol, f"relative error {error.max():.2e}"


def _systems(coordinates):
    if coordinates not in _made:
        options = Options(central=COORDINATES[coordinates])
        _made[coordinates] = (system_of(SPEC, options),
                              [system_of(substituted(SPEC, values), options) for values in VALUES])
    return _made[coordinates]


def _inputs(steps=STEPS):
    return np.linspace(-1.0, 1.0, steps)[:, None]


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
@pytest.mark.parametrize("language", ["python", "jax", "casadi"])
def test_python_family_equals_the_folded_spec(coordinates, language, tmp_path):
    if language != "python":
        pytest.importorskip(language).config.update("jax_enable_x64", True) if language == "jax" \
            else pytest.importorskip(language)
    system, folded = _systems(coordinates)
    module = import_generated(system, tmp_path, language)
    for values, folded_system in zip(VALUES, folded):
        reference = import_generated(folded_system, tmp_path)
        start = reference.initial_moments()
        expected = reference.propagate(start, STEPS, _inputs())
        got = np.asarray(module.initial_moments(params=values), dtype=float).ravel()
        np.testing.assert_allclose(got, start, rtol=1e-12, atol=1e-15)
        if language == "casadi":
            trajectory = np.asarray(module.propagate(got, inputs=_inputs().T, p=values), dtype=float).T
        else:
            trajectory = np.asarray(module.propagate(got, STEPS, _inputs(), params=values), dtype=float)
        assert_close(trajectory, expected)
    if language == "python":
        with pytest.raises(ValueError, match="positive semi-definite"):
            module.initial_moments(params=BAD)


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
def test_initial_moments_match_monte_carlo(coordinates, tmp_path):
    """z-scores of every entry at t = 0 under the law sampled with the parameters written in."""
    system, folded = _systems(coordinates)
    module = import_generated(system, tmp_path)
    rng = np.random.default_rng(24)
    for values in VALUES[1:]:
        spec = load_spec_text(substituted(SPEC, values).encode(), "mc.yaml")
        samples = lifted(initial_samples(spec, {}, 200_000, rng), ("theta",))
        moments = module.initial_moments(params=values)
        means = {name: samples[name].mean() for name in samples}
        for k, name in enumerate(module.MOMENTS):
            if coordinates == "central":
                per_sample = central_samples(name, samples, means)
            else:
                per_sample = moment_values(name, samples)
            spread = per_sample.std() / np.sqrt(per_sample.size)
            if spread == 0.0:
                assert moments[k] == pytest.approx(per_sample.mean(), abs=1e-12)
                continue
            z = (per_sample.mean() - moments[k]) / spread
            assert abs(z) < Z_LIMIT, f"{name}: z = {z:.2f} at {values}"


def test_jax_gradient_through_the_joint_law(tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system, _ = _systems("central")
    jax_module, numpy_module = import_generated(system, tmp_path, "jax"), import_generated(system, tmp_path)
    k = list(numpy_module.MOMENTS).index("C[x^2]")

    def final(params):
        return jax_module.propagate(jax_module.initial_moments(params=params), 10, _inputs(10), params=params)[-1, k]

    values = dict(VALUES[1])
    gradient = jax.grad(final)({name: float(v) for name, v in values.items()})
    for name in ("s", "r", "m"):
        h = 1e-6
        up, down = dict(values, **{name: values[name] + h}), dict(values, **{name: values[name] - h})
        fd = [numpy_module.propagate(numpy_module.initial_moments(params=p), 10, _inputs(10), params=p)[-1, k]
              for p in (up, down)]
        assert float(gradient[name]) == pytest.approx((fd[0] - fd[1]) / (2 * h), rel=1e-6, abs=1e-9)


C_DRIVER = r"""
#include <stdio.h>
#include "pjoint.h"
#define NM PJOINT_N_MOMENTS
#define STEPS {steps}
int main(void)
{{
    double p[PJOINT_N_PARAMS], u[STEPS], m0[NM], traj[(STEPS + 1) * NM];
    size_t i;
    pjoint_coeffs c;
    int code;
    for (i = 0; i < PJOINT_N_PARAMS; ++i) if (scanf("%lf", &p[i]) != 1) return 2;
    for (i = 0; i < STEPS; ++i) if (scanf("%lf", &u[i]) != 1) return 2;
    code = pjoint_prepare(p, &c);
    printf("code %d\n", code);
    if (code) return 0;
    pjoint_initial_moments_default(&c, m0);
    pjoint_propagate(&c, m0, STEPS, u, traj);
    for (i = 0; i < (STEPS + 1) * NM; ++i) printf("%.17g\n", traj[i]);
    return 0;
}}
"""

CXX_DRIVER = r"""
#include <cstdio>
#include "pjoint.hpp"
constexpr std::size_t NM = pjoint::kNumMoments, NP = pjoint::kNumParams, STEPS = {steps};
int main()
{{
    double p[NP], u[STEPS], m0[NM], traj[(STEPS + 1) * NM];
    for (std::size_t i = 0; i < NP; ++i) if (std::scanf("%lf", &p[i]) != 1) return 2;
    for (std::size_t i = 0; i < STEPS; ++i) if (std::scanf("%lf", &u[i]) != 1) return 2;
    pjoint::coeffs<double> c;
    const int code = pjoint::prepare(p, &c);
    std::printf("code %d\n", code);
    if (code) return 0;
    pjoint::initial_moments_default(&c, m0);
    pjoint::propagate(&c, m0, STEPS, u, traj);
    for (std::size_t i = 0; i < (STEPS + 1) * NM; ++i) std::printf("%.17g\n", traj[i]);
    return 0;
}}
"""


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_and_cpp_default_start_equals_the_folded_spec(coordinates, language, tmp_path):
    tool = compiler("gcc" if language == "c" else "g++")
    if tool is None:
        pytest.skip(f"no {language} compiler")
    system, folded = _systems(coordinates)
    for generated in render(system, language):
        (tmp_path / generated.name).write_text(generated.content)
    if language == "c":
        (tmp_path / "driver.c").write_text(C_DRIVER.format(steps=STEPS))
        command = [tool, *C_FLAGS, "-O1", "-o", "driver", "driver.c", "pjoint.c", "-lm"]
    else:
        (tmp_path / "driver.cpp").write_text(CXX_DRIVER.format(steps=STEPS))
        command = [tool, *CXX_FLAGS, "-O1", "-o", "driver", "driver.cpp"]
    binary = compile_cached(command, cwd=tmp_path)
    names = [p.name for p in system.parameters]

    def run(values):
        text = " ".join(repr(float(v)) for v in [*(values[n] for n in names), *_inputs().ravel()])
        return subprocess.run([str(binary)], input=text, capture_output=True, text=True, check=True).stdout.split()

    for values, folded_system in zip(VALUES, folded):
        reference = import_generated(folded_system, tmp_path)
        expected = reference.propagate(reference.initial_moments(), STEPS, _inputs())
        out = run(values)
        assert out[:2] == ["code", "0"]
        assert_close(np.array(out[2:], dtype=float).reshape(expected.shape), expected)
    out = run(BAD)
    assert out[0] == "code" and out[1] != "0"


@pytest.mark.parametrize("entry, message", [
    ("cov: [[s, 0], [0, -s]]", "cov is not positive semi-definite at the parameters' defaults"),
    ("cov: [[s, r], [2*r, s]]", "cov is not symmetric"),
])
def test_compile_time_errors(entry, message):
    text = SPEC.replace("pose: {dist: mvnormal, of: [x, theta, y], mean: [m, 0.1, 0], cov: [[s^2, r*s, 0], "
                        "[r*s, 0.04, 0], [0, 0, s]]}", "pose: {dist: mvnormal, of: [x, y], mean: [m, 0], " + entry + "}")
    with pytest.raises(SpecError, match=message):
        load_spec_text(text.encode(), "bad.yaml")


def test_a_mixture_with_parameters_is_refused_at_the_entry():
    text = SPEC.replace("pose: {dist: mvnormal, of: [x, theta, y], mean: [m, 0.1, 0], cov: [[s^2, r*s, 0], "
                        "[r*s, 0.04, 0], [0, 0, s]]}",
                        "pose: {dist: mixture, of: [x, y], components: [{weight: 1, mean: [m, 0], "
                        "cov: [[1, 0], [0, 1]]}]}")
    with pytest.raises(SpecError, match="mixture initial law depends on a parameter") as raised:
        load_spec_text(text.encode(), "bad.yaml")
    assert raised.value.location.col > 1


def test_basis_report_names_the_parametric_joint_law():
    from treeringc.tools.basis_report import as_dict, as_text
    system, _ = _systems("raw")
    (law,) = as_dict(system)["initial_law_parameters"]
    assert law["parameters"] == ["m", "r", "s"] and law["law"].startswith("pose: (x, y, theta) ~ N(")
    assert "initial laws depending on parameters" in as_text(system)


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
def test_verify_with_params_passes(coordinates):
    """verify --param's simulation samples the joint law with the values given (substitute_parameters)."""
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario
    system, _ = _systems(coordinates)
    spec = load_spec_text(SPEC.encode(), "pjoint.yaml")
    values = VALUES[1]
    scenario = Scenario(12, _inputs(12), (),
                        tuple((p.name, values[p.name]) for p in spec.parameters))
    report = verify.run(spec, system, scenario, 20_000, 3)
    assert report.passed, verify.format_report(report)


def test_a_parametric_covariance_over_ten_states_is_refused():
    names = [f"x{i}" for i in range(10)]
    rows = [[("s" if i == j == 0 else "1") if i == j else "0" for j in range(10)] for i in range(10)]
    text = ("treeringc: 1\nname: big\nparameters: {s: 1}\nstates:\n" + "".join(f"  {n}: {n}\n" for n in names)
            + f"initial:\n  all: {{dist: mvnormal, of: [{', '.join(names)}], mean: [{', '.join(['0'] * 10)}], "
            + "cov: [" + ", ".join("[" + ", ".join(r) + "]" for r in rows) + "]}\nmoments: [x0]\n")
    with pytest.raises(SpecError, match="depends on parameters over 10 states, more than the 9"):
        load_spec_text(text.encode(), "big.yaml")
