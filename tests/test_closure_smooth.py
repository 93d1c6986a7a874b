"""Smooth functions of random states under an approximate closure (issue 25): tan, exp, sqrt, log, atan, tanh of
a state expression, expanded as Taylor polynomials about the running mean whose coefficients are derived moments
computed from the means before each step (treeringc/algebra/smooth.py).

The expansion against mpmath's numerical Taylor coefficients, the closed step against Monte Carlo (errors falling
with the order), every target equal, JAX gradients against finite differences, labels, and refusals. Every spec
here states its coordinates (`central: true`) explicitly.
"""
from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy

from closure_checks import assert_every_target_agrees, assert_jax_gradient_matches_differences
from conftest import ROOT, import_generated, system_of
from treeringc import load_spec_text, render
from treeringc.algebra.smooth import SmoothExpander, mean_symbol
from treeringc.errors import SpecError
from treeringc.options import Budget, Options
from treeringc.tools.basis_report import as_text
from treeringc.tools.simulate import Scenario, sample_paths

TANK = (ROOT / "specs" / "approximate" / "tank_torricelli.yaml").read_text()
STEERING = (ROOT / "specs" / "approximate" / "bicycle_random_steering.yaml").read_text()

SATURATION = (ROOT / "specs" / "approximate" / "growth_saturation.yaml").read_text()


def with_order(text: str, order: int) -> str:
    for written in ("order: 2}", "order: 4}", "order: 4, taylor: 2}"):
        text = text.replace(written, f"order: {order}}}")
    return text


# --- the expansion is the Taylor series about the mean ------------------------------------------------

X = sympy.Symbol("x", real=True)


@pytest.mark.parametrize("call, function", [
    (sympy.tan(X), mpmath.tan),
    (sympy.exp(-X / 2), lambda y: mpmath.exp(-y / 2)),
    (sympy.sqrt(X), mpmath.sqrt),
    (sympy.log(X), mpmath.log),
    (sympy.atan(2 * X), lambda y: mpmath.atan(2 * y)),
    (sympy.tanh(X), mpmath.tanh),
    (sympy.exp(sympy.tan(X)), lambda y: mpmath.exp(mpmath.tan(y))),   # nested: the inner expansion first
])
def test_the_expansion_is_the_taylor_polynomial_about_the_running_mean(call, function):
    """f(x) as the lift writes it, its coefficients evaluated at a mean mu, against mpmath's numerical Taylor
    coefficients of f about mu, to the degree (terms of the nested call above it are the composition's)."""
    degree, mu = 4, 0.7
    expander = SmoothExpander(degree, {"x": X}, (), {"x"}, str)
    polynomial = expander.expand(call, None, "a test")
    numeric = polynomial.xreplace(expander.values).xreplace({mean_symbol("x"): sympy.Float(mu, 30)})
    d = sympy.Symbol("d")
    series = sympy.Poly(sympy.expand(numeric.xreplace({X: mu + d})), d)
    expected = mpmath.taylor(function, mu, degree)
    for k in range(degree + 1):
        assert float(series.coeff_monomial(d ** k)) == pytest.approx(float(expected[k]), rel=1e-9, abs=1e-12), k
    assert len(expander.labels) == (2 if call.func == sympy.exp and call.args[0].func == sympy.tan else 1)
    assert "Taylor about the running mean, degree 4" in expander.labels[-1]


# --- Monte Carlo --------------------------------------------------------------------------------------

SAMPLES = 40_000
STEPS = 50


def closure_errors(text: str, inputs: dict, tmp_path, seed: int = 3, options: Options = Options()):
    """(worst relative error of each output variance over t = 1..STEPS, worst mean error in Monte Carlo standard
    errors) of the closed step against SAMPLES paths of the spec as written."""
    system = system_of(text, options)
    module = import_generated(system, tmp_path)
    spec = load_spec_text(text.encode(), "spec.yaml")
    rows = np.array([[inputs[name] for name in spec.inputs]] * STEPS) if spec.inputs else None
    trajectory = module.propagate(module.initial_moments(), STEPS, rows)
    outputs = [item.text for item in spec.outputs.covariance]
    worst_variance, worst_mean = {name: 0.0 for name in outputs}, 0.0
    for t, state in sample_paths(spec, Scenario(STEPS, rows), SAMPLES, np.random.default_rng(seed)):
        if t == 0:
            continue
        for name in outputs:
            mc_mean, mc_variance = state[name].mean(), state[name].var(ddof=1)
            mean = trajectory[t, system.moments.index(f"mean({name})")]
            variance = trajectory[t, system.moments.index(f"C[{name}^2]")]
            worst_variance[name] = max(worst_variance[name], abs(variance / mc_variance - 1))
            worst_mean = max(worst_mean, abs(mean - mc_mean) / np.sqrt(mc_variance / SAMPLES))
    return worst_variance, worst_mean


def test_the_saturation_model_agrees_with_monte_carlo_and_its_error_falls_with_the_order(tmp_path):
    """exp(-x/2) about the running mean. Measured at 1e6 paths: K = 2 misses the variance by 6.7 %, K = 4 by
    0.36 %; the relative standard error of a variance at 4e4 paths is about 0.7 %
    per step (the worst over 50 correlated steps about 2 %). The same paths judge both orders."""
    k2, mean2 = closure_errors(with_order(SATURATION, 2), {}, tmp_path)
    k4, mean4 = closure_errors(with_order(SATURATION, 4), {}, tmp_path)
    assert 0.03 < k2["x"] < 0.10, k2            # K = 2 is measurably off: the test can tell the orders apart
    assert k4["x"] < 0.035, k4
    assert k4["x"] < k2["x"] / 2
    assert mean4 < 6, mean4                     # the means within Monte Carlo noise (z-scores, worst of 50)


def test_the_tank_agrees_with_monte_carlo(tmp_path):
    """sqrt(h) about the running mean, with an input (the inflow): at 2e5 paths K = 2 is within 0.8 % and K = 4
    within 0.5 % on the variance, the Monte Carlo's noise."""
    k2, mean2 = closure_errors(with_order(TANK, 2), {"q": 2.0}, tmp_path)
    assert k2["h"] < 0.03, k2
    assert mean2 < 6, mean2


def test_the_bicycle_with_a_random_steering_angle_agrees_with_monte_carlo(tmp_path):
    """tan(delta) of the random steering angle inside the heading's random increment (whose cos/sin are expanded
    about its running mean). At 1e6 paths K = 2 misses the position variances by 3.3 % (x) and
    4.8 % (y) (bench/bench_closure.py)."""
    k2, mean2 = closure_errors(with_order(STEERING, 2), {"v_ref": 5.0, "delta_ref": 0.3}, tmp_path)
    assert k2["x"] < 0.05 and k2["y"] < 0.09 and k2["v"] < 0.03, k2
    assert mean2 < 8, mean2


@pytest.mark.slow
def test_the_bicycle_with_a_random_steering_angle_at_order_4(tmp_path):
    """K = 4 (taylor: 2, 93 moments, tens of seconds of CPU to compile): at 1e6 paths within 0.5 % on every
    variance (bench/bench_closure.py)."""
    k4, mean4 = closure_errors(STEERING, {"v_ref": 5.0, "delta_ref": 0.3}, tmp_path,
                               options=Options(budget=Budget(max_seconds=900)))
    assert max(k4.values()) < 0.03, k4
    assert mean4 < 6, mean4


# --- every target equal -----------------------------------------------------------------------------

def test_python_jax_casadi_c_and_cpp_agree_on_the_expanded_step(tmp_path):
    system = system_of(with_order(TANK, 2))
    assert len(system.derived_moments) == 3
    assert_every_target_agrees(system, tmp_path, u=np.linspace(1.5, 2.5, 20)[:, None])


def test_every_target_agrees_on_the_pendulum_about_the_running_mean(tmp_path):
    """The pendulum's increment about its running mean: cos/sin(mean(omega)/20) are derived moments."""
    system = system_of(with_order((ROOT / "specs" / "approximate" / "pendulum_noisy.yaml").read_text(), 2))
    # (the normal closure's closed moments of several products are derived too: C_N[...], tests/test_closure_normal_derived.py)
    assert sorted(name for name, _ in system.closure.derived
                  if not name.startswith("C_N[")) == ["cos(mean(omega)/20)", "sin(mean(omega)/20)"]
    assert_every_target_agrees(system, tmp_path)


def test_jax_gradients_flow_through_the_expansion_coefficients(tmp_path):
    gradient = assert_jax_gradient_matches_differences(system_of(with_order(SATURATION, 2)), tmp_path, steps=10,
                                                       step=1e-6, rel=1e-6, abs=1e-10)
    assert gradient[0] != 0       # the variance reads the mean through exp(-mean(x)/2)


# --- labels -------------------------------------------------------------------------------------------

def test_every_target_says_what_was_expanded_about_the_running_mean():
    system = system_of(with_order(SATURATION, 2))
    label, = system.closure.truncations
    assert label.startswith("exp(-x/2) in the update of 'x': Taylor about the running mean, degree 2, in the "
                            "deviation mean(x)/2 - x/2")
    assert "Taylor about the running mean, degree 2" in system.closure.summary
    assert any("Taylor about the running mean, degree 2" in note for note in system.compile_notes)
    names = [name for name, _ in system.closure.derived]
    # exp' is exp: one derived moment serves the orders 0 and 1
    assert sorted(names) == ["exp''(-mean(x)/2)/2!", "exp(-mean(x)/2)"], names
    text = as_text(system)
    assert "truncated: " + label in text and "derived moments (computed from the moments before each step):" in text
    for language in ("python", "jax", "casadi", "c", "cpp"):
        for generated in render(system, language):
            if generated.name.endswith((".py", ".h", ".hpp")):
                flat = " ".join(generated.content.replace("#", " ").replace("//", " ").split())
                assert "Taylor about the running mean, degree 2" in flat, (language, generated.name)


# --- refusals -------------------------------------------------------------------------------------------

def test_without_a_closure_a_smooth_function_of_a_state_is_refused_with_the_closure_as_a_way_out():
    text = "\n".join(line for line in TANK.splitlines() if not line.startswith("closure:"))
    with pytest.raises(SpecError, match=r"sqrt\(h\) depends on 'h', which is random") as caught:
        system_of(text)
    assert "opt in to an approximate closure" in caught.value.hint


def test_what_the_expansion_cannot_take_is_refused_with_the_reason():
    with pytest.raises(SpecError, match="depends on 'w', which is random"):      # a disturbance: not a state
        system_of(SATURATION.replace("exp(-0.5*x)", "exp(-0.5*w)"))
    inputs = SATURATION.replace("states:", "inputs: [u]\nstates:").replace("exp(-0.5*x)", "exp(-0.5*x*u)")
    with pytest.raises(SpecError, match=r"reads 'u' beside random states: the expansion about the running mean"):
        system_of(inputs)
    angle = SATURATION.replace("states:\n", "states:\n  theta: theta + 0.1*tan(theta) + w\n").replace(
        "exp(-0.5*x) + w", "exp(-0.5*x) + cos(theta) + w")      # elsewhere an angle may only be inside cos/sin
    with pytest.raises(SpecError, match="reads the angle 'theta', which is lifted to its cos and sin"):
        system_of(angle)
