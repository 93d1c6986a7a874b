"""The log-normal closure (issue 25): its closed moments against the law's own (Gauss-Hermite quadrature), the
closed step against Monte Carlo, every target equal (the derived moments of the IR's closure program), labels,
composition with parameters and JAX gradients, and a breakdown named by step and moment.

Every spec here states its coordinates (`central: true`) explicitly.
"""
from __future__ import annotations

import numpy as np
import pytest

from closure_checks import (assert_every_target_agrees, assert_jax_gradient_matches_differences, predator_prey,
                            worst_variance_error)
from conftest import ROOT, import_generated, system_of
from treeringc import render
from treeringc.algebra.lognormal import derived_key, derived_value
from treeringc.errors import SpecError
from treeringc.tools.basis_report import as_dict, as_text

EXAMPLE = ROOT / "specs" / "approximate" / "logistic_lognormal.yaml"

PREDATOR_PREY = predator_prey("lognormal", "predator_prey")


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
    system = system_of(example(order))
    assert system.approximate and system.closure.method == "lognormal" and system.derived_moments
    worst = worst_variance_error(example(order), "logistic_lognormal.yaml", tmp_path, SAMPLES, STEPS)
    assert worst < tolerance, worst


# --- every target equal ----------------------------------------------------------------------------

def test_python_jax_casadi_c_and_cpp_agree_on_the_log_normal_step(tmp_path):
    system = system_of(PREDATOR_PREY)
    assert len(system.derived_moments) == 6
    assert_every_target_agrees(system, tmp_path)


def test_jax_gradients_flow_through_the_derived_moments(tmp_path):
    assert_jax_gradient_matches_differences(system_of(example(2)), tmp_path)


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
