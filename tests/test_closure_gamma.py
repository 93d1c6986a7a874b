"""The gamma closure (issue 25): its closed moments against the multivariate gamma law's own (the univariate
law's rising factorials, the construction's multinomial sum of rising factorials as MomentClosure.jl writes it,
and sampling of the construction), the closed step against Monte Carlo, every target equal, JAX gradients,
labels and refusals.

Every spec here states its coordinates (`central: true`) explicitly.
"""
from __future__ import annotations

import itertools
from math import factorial

import numpy as np
import pytest
import sympy

import c_harness as h
from closure_checks import (assert_every_target_agrees, assert_jax_gradient_matches_differences, predator_prey,
                            worst_variance_error)
from conftest import ROOT, import_generated, system_of
from treeringc import render
from treeringc.algebra.gamma import derived_key, derived_value
from treeringc.errors import SpecError
from treeringc.tools.basis_report import as_dict, as_text

EXAMPLE = ROOT / "specs" / "approximate" / "logistic_gamma.yaml"

PREDATOR_PREY = predator_prey("gamma", "predator_prey_gamma")


def example(order: int = 4) -> str:
    return EXAMPLE.read_text().replace("order: 4", f"order: {order}")


def closed(beta, values, independent=()):
    """C_Gamma[x^beta] at exact `values` {exponents: number}; pairs in `independent` structurally zero."""
    return derived_value(derived_key(beta), lambda e: None if e in independent else (e,), lambda e: values[e])


def unit(i, n):
    return tuple(int(k == i) for k in range(n))


def pair(i, j, n):
    return tuple((k == i) + (k == j) for k in range(n))


# --- the closed moments are the gamma law's ----------------------------------------------------------

def rising(a, k):
    out = sympy.Integer(1)
    for j in range(k):
        out *= a + j
    return out


@pytest.mark.parametrize("power", range(2, 11))
def test_univariate_closed_moments_are_the_gamma_law_s(power):
    """C_Gamma[x^p] against the central moment of Gamma(k, theta) from its raw moments theta^j k (k+1)...(k+j-1),
    k = mean^2/Var, theta = Var/mean, in exact rationals."""
    mean, variance = sympy.Rational(7, 5), sympy.Rational(3, 10)
    k, theta = mean ** 2 / variance, variance / mean
    raw = [theta ** j * rising(k, j) for j in range(power + 1)]
    central = sum(sympy.binomial(power, j) * raw[j] * (-mean) ** (power - j) for j in range(power + 1))
    assert sympy.simplify(closed((power,), {(1,): mean, (2,): variance}) - central) == 0


def construction_raw_moment(n, alpha, scale):
    """E[prod X_i^n_i] of X_i = scale_i sum_k Y_ik, Y_ik = Y_ki ~ Gamma(alpha_ik, 1): the multinomial expansion
    of each (sum_k Y_ik)^n_i and E[Y^m] = (alpha)_m, as MomentClosure.jl's gamma_closure writes it."""
    d = len(n)
    splits = [[k for k in itertools.product(range(n_i + 1), repeat=d) if sum(k) == n_i] for n_i in n]
    total = sympy.Integer(0)
    for ks in itertools.product(*splits):
        weight = sympy.Integer(1)
        for n_i, k in zip(n, ks):
            weight *= factorial(n_i)
            for e in k:
                weight /= factorial(e)
        for a in range(d):
            weight *= rising(alpha[a][a], ks[a][a])
            for b in range(a + 1, d):
                weight *= rising(alpha[a][b], ks[a][b] + ks[b][a])
        total += weight
    for n_i, s in zip(n, scale):
        total *= s ** n_i
    return total


def construction(mean, cov):
    """(alpha, scale) of the construction with these means and covariances (Lakatos et al. 2015)."""
    d = len(mean)
    scale = [cov[i][i] / mean[i] for i in range(d)]
    alpha = [[cov[i][j] / (scale[i] * scale[j]) for j in range(d)] for i in range(d)]
    for i in range(d):
        alpha[i][i] = mean[i] ** 2 / cov[i][i] - sum(alpha[i][k] for k in range(d) if k != i)
    return alpha, scale


def construction_central_moment(beta, mean, cov):
    alpha, scale = construction(mean, cov)
    total = sympy.Integer(0)
    for g in itertools.product(*(range(b + 1) for b in beta)):
        weight = sympy.Integer(1)
        for b, e, m in zip(beta, g, mean):
            weight *= sympy.binomial(b, e) * (-m) ** (b - e)
        total += weight * construction_raw_moment(g, alpha, scale)
    return total


MEAN3 = [sympy.Rational(3, 2), sympy.Rational(4, 5), sympy.Rational(2)]
COV3 = [[sympy.Rational(1, 5), sympy.Rational(1, 20), sympy.Rational(1, 25)],
        [sympy.Rational(1, 20), sympy.Rational(1, 10), sympy.Rational(1, 50)],
        [sympy.Rational(1, 25), sympy.Rational(1, 50), sympy.Rational(3, 10)]]


def values_of(mean, cov):
    d = len(mean)
    values = {unit(i, d): mean[i] for i in range(d)}
    values.update({pair(i, j, d): cov[i][j] for i in range(d) for j in range(i, d)})
    return values


@pytest.mark.parametrize("beta", [(2, 1, 0), (1, 2, 0), (3, 0, 1), (2, 2, 0), (1, 1, 1), (2, 1, 1), (3, 2, 0),
                                  (1, 2, 2), (2, 2, 1), (4, 1, 0), (3, 3, 0), (2, 2, 2)])
def test_mixed_closed_moments_are_the_construction_s(beta):
    """C_Gamma[x^a y^b z^c] (through cumulants) against the construction's raw moments (the multinomial sum of
    rising factorials) made central, in exact rationals."""
    expected = construction_central_moment(beta, MEAN3, COV3)
    assert sympy.simplify(closed(beta, values_of(MEAN3, COV3)) - expected) == 0


def test_mixed_closed_moments_agree_with_sampling_the_construction():
    """Draw the construction's Y_ik and check a few closed moments by z-score (independent of both formulas)."""
    mean = np.array([float(v) for v in MEAN3])
    cov = np.array([[float(v) for v in row] for row in COV3])
    alpha, scale = construction(list(mean), cov.tolist())
    rng = np.random.default_rng(11)
    samples = 2_000_000
    x = np.zeros((3, samples))
    for a in range(3):
        for b in range(a, 3):
            y = rng.gamma(alpha[a][b], 1.0, samples)
            x[a] += scale[a] * y
            if b != a:
                x[b] += scale[b] * y
    deviation = x - mean[:, None]
    assert np.allclose(np.cov(x), cov, rtol=0.02)
    values = values_of(list(mean), cov.tolist())
    for beta in [(2, 1, 0), (1, 1, 1), (2, 2, 0), (3, 1, 0), (1, 2, 1)]:
        product = np.prod([deviation[i] ** b for i, b in enumerate(beta)], axis=0)
        z = (product.mean() - float(closed(beta, values))) / (product.std() / np.sqrt(samples))
        assert abs(z) < 5, (beta, z)


def test_independent_states_have_no_pair_term():
    """C[x y] structurally zero (independent states): C_Gamma[x^2 y^2] = C[x^2] C[y^2], nothing of C[x y]."""
    values = {(1, 0): 1.5, (0, 1): 0.7, (2, 0): 0.02, (0, 2): 0.03}
    assert float(closed((2, 2), values, independent=((1, 1),))) == pytest.approx(0.02 * 0.03, rel=1e-13)
    assert float(closed((2, 1), values, independent=((1, 1),))) == 0.0


# --- Monte Carlo -------------------------------------------------------------------------------------

SAMPLES = 40_000
STEPS = 50


@pytest.mark.parametrize("order, tolerance", [
    # measured (bench/bench_closure.py --systems logistic_gamma, 1e6 paths): K = 2 within 0.55 %, K = 4 within
    # 0.24 % on the variance over 50 steps; the Monte Carlo's own relative standard error of a variance at 40 000
    # samples is about 0.7 %, so these bounds are its noise (worst of 50 correlated points) with the closure's
    (2, 0.03),
    (4, 0.03),
])
def test_the_gamma_closure_agrees_with_monte_carlo(tmp_path, order, tolerance):
    system = system_of(example(order))
    assert system.approximate and system.closure.method == "gamma" and system.derived_moments
    worst = worst_variance_error(example(order), "logistic_gamma.yaml", tmp_path, SAMPLES, STEPS)
    assert worst < tolerance, worst


# --- every target equal ----------------------------------------------------------------------------

def test_python_jax_casadi_c_and_cpp_agree_on_the_gamma_step(tmp_path):
    system = system_of(PREDATOR_PREY)
    assert system.derived_moments and all(name.startswith("C_Gamma[") for name in system.derived_moments)
    assert_every_target_agrees(system, tmp_path)


def test_jax_gradients_flow_through_the_gamma_derived_moments(tmp_path):
    assert_jax_gradient_matches_differences(system_of(example(2)), tmp_path)


THREE_STATES = """treeringc: 1
name: three_gamma
central: true
closure: {method: gamma, order: 2}
parameters: {r: 1.05}
inputs: [u]
states:
  x: x*(r - 0.05*y)*w
  y: y*(0.95 + 0.05*z)
  z: z*(1.0 + 0.02*x - 0.02*z) + 0.01*u
disturbances:
  w: {dist: gamma, shape: 400, scale: 0.0025}
initial:
  x: {dist: gamma, shape: 100, scale: 0.01}
  y: {dist: gamma, shape: 100, scale: 0.01}
  z: {dist: gamma, shape: 100, scale: 0.01}
moments: [x, y, z, x^2, y^2, z^2, x*y, y*z, x*z]
"""


def test_three_states_compose_with_parameters_and_inputs_in_every_target(tmp_path):
    """Mixed derived moments of three states (C_Gamma[x*y*z] among them), a run-time parameter (against the
    same spec with it folded) and an input, equal in numpy, JAX, CasADi, C and C++."""
    folded = THREE_STATES.replace("parameters: {r: 1.05}\n", "").replace("(r - 0.05", "(1.05 - 0.05")
    system, parametric = system_of(folded), system_of(THREE_STATES)
    assert "C_Gamma[x*y*z]" in system.derived_moments
    module = import_generated(system, tmp_path)
    (tmp_path / "parametric").mkdir()
    with_parameters = import_generated(parametric, tmp_path / "parametric")
    m0, u = module.initial_moments(), np.linspace(0, 1, 20)[:, None]
    expected = module.propagate(m0, inputs=u)
    assert np.allclose(with_parameters.propagate(m0, inputs=u, params={"r": 1.05}), expected, rtol=1e-13, atol=0)
    assert not np.allclose(with_parameters.propagate(m0, inputs=u, params={"r": 1.07}), expected, rtol=1e-3)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    assert np.allclose(np.asarray(import_generated(system, tmp_path, "jax").propagate(m0, inputs=u)), expected,
                       rtol=1e-12, atol=1e-16)
    pytest.importorskip("casadi")
    casadi_module = import_generated(system, tmp_path, "casadi")
    assert np.allclose(np.array(casadi_module.propagate(m0, 20, u.T)).T, expected, rtol=1e-12, atol=1e-16)
    problem = h.Problem(np.zeros(3), m0, u, np.tile(m0, (2, 1)), np.zeros((2, 1)))
    for kind, build in (("cc", h.build_c), ("c++", h.build_cpp)):
        if h.compiler(kind) is None:
            pytest.skip(f"no {kind}")
        out = h.run(build(system, problem, tmp_path / kind.replace("+", "p"), h.compiler(kind)), problem)
        assert np.allclose(out["propagate"], expected, rtol=1e-12, atol=1e-16), kind


# --- labels and refusals -------------------------------------------------------------------------------

def test_every_target_says_which_moments_are_derived_from_the_gamma_law():
    system = system_of(example(2))
    assert system.closure.closed == (("C[x^3]", "C_Gamma[x^3]"), ("C[x^4]", "C_Gamma[x^4]"))
    assert dict(system.closure.derived) == {"C_Gamma[x^3]": "2*C[x^2]^2/mean(x)",
                                            "C_Gamma[x^4]": "6*C[x^2]^3/mean(x)^2 + 3*C[x^2]^2"}
    assert "multivariate gamma law (Lakatos et al. 2015)" in system.closure.summary
    assert "derived moments (computed from the moments before each step):" in as_text(system)
    assert [d["moment"] for d in as_dict(system)["closure"]["derived"]] == [n for n, _ in system.closure.derived]
    for language in ("python", "jax", "c", "cpp", "casadi"):
        for generated in render(system, language):
            if generated.name.endswith((".py", ".h", ".hpp")):
                assert "C_Gamma[x^3] = " in generated.content, (language, generated.name)
                assert "gamma" in generated.content.split("C_Gamma[x^3] = ")[0], (language, generated.name)
    header = next(f for f in render(system, "c") if f.name.endswith(".h"))
    assert '#define LOGISTIC_GAMMA_CLOSURE "gamma"' in header.content


def test_a_state_that_can_be_negative_is_refused_by_the_gamma_closure():
    with pytest.raises(SpecError, match="the gamma closure needs positive states: the update of state 'x' "
                                        "reads the disturbance 'w'"):
        system_of(example().replace("{dist: gamma, shape: 400, scale: 0.0025}", "{dist: normal, mean: 1, std: 0.05}"))


def test_a_mean_of_zero_is_a_breakdown_named_by_step_and_moment(tmp_path):
    system = system_of(example(2))
    module = import_generated(system, tmp_path)
    start = np.array(module.initial_moments())
    start[0] = 0.0
    with np.errstate(all="ignore"):
        with pytest.raises(ValueError, match=r"broke down at step 1: C\[x\^[0-9]\] is (nan|inf|-inf)"):
            module.propagate(start, steps=3)
