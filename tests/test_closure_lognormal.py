"""The log-normal closure (issue 25): its closed moments against the law's own (Gauss-Hermite quadrature), the
closed step against Monte Carlo, every target equal (the derived moments of the IR's closure program), labels,
composition with parameters and JAX gradients, and a breakdown named by step and moment.

Every spec here states its coordinates (`central: true`) explicitly.
"""
from __future__ import annotations

import numpy as np
import pytest

import c_harness as h
from conftest import ROOT, import_generated, system_of
from treeringc import render
from treeringc.algebra.lognormal import derived_key, derived_value
from treeringc.errors import SpecError
from treeringc.tools.basis_report import as_dict, as_text
from treeringc.tools.simulate import Scenario, sample_paths

EXAMPLE = ROOT / "specs" / "approximate" / "logistic_lognormal.yaml"

PREDATOR_PREY = """treeringc: 1
name: predator_prey
central: true
closure: {method: lognormal, order: 3}
states:
  x: x*(1.1 - 0.1*y)*w
  y: y*(0.9 + 0.1*x)
disturbances:
  w: {dist: gamma, shape: 400, scale: 0.0025}
initial:
  x: {dist: gamma, shape: 100, scale: 0.01}
  y: {dist: gamma, shape: 100, scale: 0.01}
moments: [x, y, x^2, y^2, x*y]
"""


def example(order: int = 4) -> str:
    return EXAMPLE.read_text().replace("order: 4", f"order: {order}")


# --- the closed moments are the log-normal law's ---------------------------------------------------

@pytest.mark.parametrize("beta", [(3, 0), (2, 1), (1, 2), (4, 0), (2, 2), (3, 2), (1, 4), (3, 3)])
def test_closed_moments_are_the_central_moments_of_the_log_normal_law(beta):
    """C_LN[x^a y^b] from the means and covariances against E[(X - mu)^beta] of X = exp(Y), Y ~ N(m, S), by
    Gauss-Hermite quadrature over Y (independent of the closed form through R_ij)."""
    m = np.array([0.1, -0.2])
    s = np.array([[0.04, 0.015], [0.015, 0.09]])
    mu = np.exp(m + np.diag(s) / 2)
    cov = np.outer(mu, mu) * np.expm1(s)
    values = {(1, 0): mu[0], (0, 1): mu[1], (2, 0): cov[0, 0], (1, 1): cov[0, 1], (0, 2): cov[1, 1]}
    closed = float(derived_value(derived_key(beta), lambda e: (e,), lambda e: values[e]))
    nodes, weights = np.polynomial.hermite_e.hermegauss(60)       # probabilists' Hermite: weight exp(-z^2/2)
    z1, z2 = np.meshgrid(nodes, nodes, indexing="ij")
    w = np.outer(weights, weights) / (2 * np.pi)
    chol = np.linalg.cholesky(s)
    y1 = m[0] + chol[0, 0] * z1
    y2 = m[1] + chol[1, 0] * z1 + chol[1, 1] * z2
    quadrature = float(np.sum(w * (np.exp(y1) - mu[0]) ** beta[0] * (np.exp(y2) - mu[1]) ** beta[1]))
    assert closed == pytest.approx(quadrature, rel=1e-9, abs=1e-15)


def test_independent_states_have_no_cross_ratio():
    """C[x y] structurally zero (independent states): C_LN[x^2 y^2] = C[x^2] C[y^2], nothing of C[x y]."""
    values = {(1, 0): 1.5, (0, 1): 0.7, (2, 0): 0.02, (0, 2): 0.03}
    split = derived_value(derived_key((2, 2)), lambda e: None if e == (1, 1) else (e,), lambda e: values[e])
    assert float(split) == pytest.approx(0.02 * 0.03, rel=1e-13)


# --- Monte Carlo -------------------------------------------------------------------------------------

SAMPLES = 40_000
STEPS = 50


@pytest.mark.parametrize("order, tolerance", [
    # measured (bench/bench_closure.py, 1e6 paths): K = 2 within 2.6 %, K = 4 within 1.0 % on the variance;
    # the Monte Carlo's own relative standard error of a variance at 40 000 samples is about 0.7 %
    (2, 0.05),
    (4, 0.03),
])
def test_the_log_normal_closure_agrees_with_monte_carlo(tmp_path, order, tolerance):
    from treeringc import load_spec_text
    text = example(order)
    system = system_of(text)
    assert system.approximate and system.closure.method == "lognormal" and system.derived_moments
    module = import_generated(system, tmp_path)
    trajectory = module.propagate(module.initial_moments(), steps=STEPS)
    spec = load_spec_text(text.encode(), "logistic_lognormal.yaml")
    sampled = [(t, state["x"].mean(), state["x"].var(ddof=1))
               for t, state in sample_paths(spec, Scenario(STEPS), SAMPLES, np.random.default_rng(5)) if t > 0]
    worst = 0.0
    for t, mc_mean, mc_variance in sampled:
        mean, variance = trajectory[t, 0], trajectory[t, 1]
        worst = max(worst, abs(variance / mc_variance - 1))
        assert abs(mean - mc_mean) < 5 * np.sqrt(mc_variance / SAMPLES) + 0.01 * np.sqrt(mc_variance), t
    assert worst < tolerance, worst


# --- every target equal ----------------------------------------------------------------------------

def test_python_jax_casadi_c_and_cpp_agree_on_the_log_normal_step(tmp_path):
    system = system_of(PREDATOR_PREY)
    assert len(system.derived_moments) == 6
    module = import_generated(system, tmp_path)
    m0 = module.initial_moments()
    expected = module.propagate(m0, steps=20)
    batched = module.propagate(np.tile(m0, (3, 1)), steps=20)       # the numpy path (not the scalar one)
    assert np.allclose(batched[:, 1], expected, rtol=1e-13, atol=1e-16)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = import_generated(system, tmp_path, "jax")
    assert np.allclose(np.asarray(jax_module.propagate(m0, steps=20)), expected, rtol=1e-12, atol=1e-15)
    casadi = pytest.importorskip("casadi")
    assert casadi is not None
    casadi_module = import_generated(system, tmp_path, "casadi")
    assert casadi_module.CLOSURE == module.CLOSURE
    assert np.allclose(np.array(casadi_module.propagate(m0, 20)).T, expected, rtol=1e-12, atol=1e-16)
    problem = h.Problem(np.zeros(2), m0, np.zeros((20, 0)), np.tile(m0, (2, 1)), np.zeros((2, 0)))
    for kind, build in (("cc", h.build_c), ("c++", h.build_cpp)):
        if h.compiler(kind) is None:
            pytest.skip(f"no {kind}")
        out = h.run(build(system, problem, tmp_path / kind.replace("+", "p"), h.compiler(kind)), problem)
        assert np.allclose(out["propagate"], expected, rtol=1e-12, atol=1e-15), kind
        batch = module.step(np.tile(m0, (2, 1)))          # step_batch reads the derived moments too
        assert np.allclose(out["batch"], batch, rtol=1e-12, atol=1e-15), kind
        assert np.allclose(out["batch_inplace"], batch, rtol=1e-12, atol=1e-15), kind


def test_jax_gradients_flow_through_the_derived_moments(tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(example(2))
    jax_module = import_generated(system, tmp_path, "jax")
    m0 = np.asarray(jax_module.initial_moments())

    def final_variance(start):
        return jax_module.propagate(start, steps=10)[-1, 1]

    gradient = np.asarray(jax.grad(final_variance)(jax.numpy.asarray(m0)))
    step = 1e-7
    for k in range(system.n_moments):
        shifted = m0.copy()
        shifted[k] += step
        lowered = m0.copy()
        lowered[k] -= step
        numeric = (float(final_variance(shifted)) - float(final_variance(lowered))) / (2 * step)
        assert gradient[k] == pytest.approx(numeric, rel=1e-5, abs=1e-9), k


# --- labels -------------------------------------------------------------------------------------------

def test_every_target_says_which_moments_are_derived_and_how():
    system = system_of(example(2))
    assert system.closure.closed == (("C[x^3]", "C_LN[x^3]"), ("C[x^4]", "C_LN[x^4]"))
    names = [name for name, _ in system.closure.derived]
    assert names == ["C_LN[x^4]", "C_LN[x^3]"] or names == ["C_LN[x^3]", "C_LN[x^4]"]
    assert "log-normal law of the current means and covariances" in system.closure.summary
    text = as_text(system)
    assert "derived moments (computed from the moments before each step):" in text
    assert [d["moment"] for d in as_dict(system)["closure"]["derived"]] == names
    for language in ("python", "jax", "c", "cpp"):
        for generated in render(system, language):
            if generated.name.endswith((".py", ".h", ".hpp")):
                assert "C_LN[x^3] = " in generated.content and "derived: computed before each step" in \
                    generated.content, (language, generated.name)
    python, = render(system, "python")
    assert '"method": \'lognormal\'' in python.content or "\"method\": 'lognormal'" in python.content
    header = next(f for f in render(system, "c") if f.name.endswith(".h"))
    assert '#define LOGISTIC_LOGNORMAL_CLOSURE "lognormal"' in header.content


def test_the_table_step_style_gives_way_to_the_straight_step():
    """Derived moments are read by the straight-line step alone: --step-style table prints it straight."""
    from treeringc.pipeline import Options
    system = system_of(example(2))
    for language, table_marker in (("python", "_STEP"), ("c", "_row_order_")):
        straight = [f.content for f in render(system, language, options=Options(step_style="straight"))]
        table = [f.content for f in render(system, language, options=Options(step_style="table"))]
        assert [c.count("m2 = ") for c in table] == [c.count("m2 = ") for c in straight] != [0] * len(table)
        assert not any(table_marker in c for c in table), language


# --- refusals and breakdowns -------------------------------------------------------------------------

def test_a_state_that_can_be_negative_is_refused():
    with pytest.raises(SpecError, match="the lognormal closure needs positive states: the update of state 'x' "
                                        "reads the disturbance 'w'"):
        system_of(example().replace("{dist: gamma, shape: 400, scale: 0.0025}", "{dist: normal, mean: 1, std: 0.05}"))


def test_a_mean_of_zero_is_a_breakdown_named_by_step_and_moment(tmp_path):
    system = system_of(example(2))
    module = import_generated(system, tmp_path)
    start = np.array(module.initial_moments())
    start[0] = 0.0
    with np.errstate(all="ignore"):
        with pytest.raises(ValueError, match=r"broke down at step 1: C\[x\^[0-9]\] is nan"):
            module.propagate(start, steps=3)
