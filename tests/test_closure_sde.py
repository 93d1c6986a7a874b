"""Approximate closures in continuous time (issue 25): `discretise: exact` with `closure:` on an SDE whose moment
ODE does not close. The step integrates the closed central moment ODE by RK4 (treeringc/algebra/closure_sde.py,
MomentSystem.integrator): checked against a fine Euler-Maruyama Monte Carlo of the SDE itself (and against the
closure of the Euler-Maruyama step, which it must beat), its RK4 error falling as h^4 with the substeps, every
target equal to numpy, JAX gradients against central differences, labels, the exact path kept where the moment ODE
closes, and refusals. Run-time parameters and chance constraints with an integrated closure:
tests/test_closure_sde_compose.py.

Every spec here states its coordinates (`central: true`) explicitly.
"""
from __future__ import annotations

import numpy as np
import pytest

from closure_checks import assert_every_target_agrees, assert_jax_gradient_matches_differences
from conftest import ROOT, import_generated, system_of
from treeringc import load_spec_text, render
from treeringc.errors import SpecError
from treeringc.options import Options
from treeringc.tools.basis_report import as_dict, as_text

CENTRAL = Options(central=True)
EXAMPLE = ROOT / "specs" / "approximate" / "logistic_sde.yaml"


def logistic(order: int = 4, substeps=None, discretise: str = "exact", name: str = "logistic_sde") -> str:
    """The example (dx = (x - x^2) dt + 0.3 x dW, normal closure) at another order, substep count or
    discretisation."""
    text = EXAMPLE.read_text().replace("order: 4", f"order: {order}").replace("name: logistic_sde", f"name: {name}")
    if substeps is not None:
        text = text.replace("closure: {", f"closure: {{substeps: {substeps}, ")
    return text.replace("discretise: exact", f"discretise: {discretise}")


def monte_carlo(steps: int, samples: int, substeps: int, seed: int = 3):
    """Mean and variance of x at t = 0..steps of the SDE, by Euler-Maruyama with dt / substeps (independent of
    treeringc: the drift and diffusion written out here), from the example's gamma start."""
    rng = np.random.default_rng(seed)
    x = rng.gamma(100, 0.005, samples)
    h = 0.1 / substeps
    means, variances = [x.mean()], [x.var(ddof=1)]
    for _ in range(steps):
        for _ in range(substeps):
            x = x + (x - x * x) * h + 0.3 * x * np.sqrt(h) * rng.standard_normal(samples)
        means.append(x.mean())
        variances.append(x.var(ddof=1))
    return np.array(means), np.array(variances)


@pytest.fixture(scope="module")
def reference():
    # 40000 paths: the variance's relative standard error is about sqrt(2 / 40000) = 0.7 % (x is nearly normal);
    # 50 Euler-Maruyama substeps per dt leave a bias of O(dt / 50), far below the closure's error
    return monte_carlo(50, 40000, 50)


def _module(text, directory):
    directory.mkdir(parents=True, exist_ok=True)
    return import_generated(system_of(text, CENTRAL), directory)


def _mean_variance(module, steps=50):
    trajectory = module.propagate(module.initial_moments(), steps=steps)
    return (trajectory[:, module.MOMENTS.index("mean(x)")], trajectory[:, module.MOMENTS.index("C[x^2]")])


def test_the_integrated_closure_follows_monte_carlo_of_the_sde(tmp_path, reference):
    """Order-4 normal closure, RK4 with the default substeps, 50 steps: measured worst relative errors 0.10 %
    (mean) and 1.3 % (variance) against a 2e5-path Monte Carlo (docs/spec-format.md). Asserted: mean within
    0.5 % + 4 standard errors, variance within 2.5 % + 4 standard errors, at every step."""
    mc_mean, mc_variance = reference
    mean, variance = _mean_variance(_module(logistic(), tmp_path))
    samples = 40000
    assert np.all(np.abs(mean - mc_mean) <= 0.005 * mc_mean + 4 * np.sqrt(mc_variance / samples))
    assert np.all(np.abs(variance - mc_variance) <= 0.025 * mc_variance + 4 * mc_variance * np.sqrt(2 / samples))


def test_the_integrated_closure_beats_the_closed_euler_maruyama_step(tmp_path, reference):
    """The same closure of the Euler-Maruyama step (dt = 0.1) carries the discretisation's O(dt) bias too: its
    worst variance error (measured 6.3 %) is more than twice the integrated closure's (1.3 %)."""
    _, mc_variance = reference
    _, exact = _mean_variance(_module(logistic(), tmp_path / "exact"))
    _, euler = _mean_variance(_module(logistic(discretise="euler-maruyama", name="logistic_em"), tmp_path / "em"))
    worst_exact = np.max(np.abs(exact[1:] / mc_variance[1:] - 1))
    worst_euler = np.max(np.abs(euler[1:] / mc_variance[1:] - 1))
    assert worst_euler > 2 * worst_exact, (worst_euler, worst_exact)


def test_rk4_error_falls_sixteen_fold_per_halving_of_the_substep(tmp_path):
    """On the closed ODE itself: the error of 20 steps against 256 substeps per step, at 1, 2 and 4 substeps,
    falls by 2^4 per halving (between 12 and 20: the h^5 terms are still visible at h = dt)."""
    def final(substeps):
        module = _module(logistic(substeps=substeps, name=f"logistic_rk{substeps}"), tmp_path / str(substeps))
        return module.propagate(module.initial_moments(), steps=20)[-1]

    high = final(256)
    errors = [np.max(np.abs(final(n) - high) / np.abs(high)) for n in (1, 2, 4)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(12 < r < 20 for r in ratios), (errors, ratios)
    assert errors[2] > 1e-11        # well above rounding, so the ratios measure RK4's truncation


def test_every_target_equals_numpy(tmp_path):
    assert_every_target_agrees(system_of(logistic(), CENTRAL), tmp_path, steps=20)


def test_jax_gradient_matches_central_differences(tmp_path):
    gradient = assert_jax_gradient_matches_differences(system_of(logistic(), CENTRAL), tmp_path)
    assert np.all(np.isfinite(gradient)) and np.any(gradient != 0)


def test_every_file_says_it_integrates_an_approximate_closure():
    system = system_of(logistic(), CENTRAL)
    assert system.integrator.method == "rk4" and system.integrator.substeps == 4
    assert system.closure.approximate
    for language in ("python", "c", "cpp", "jax", "casadi"):
        text = "\n".join(f.content for f in render(system, language))
        assert "Runge-Kutta (RK4), 4 fixed substeps" in text, language
        assert "APPROXIMATE closure" in text.replace("\n", " ").replace(" * ", " "), language
    report = as_text(system)
    assert "closed moment ODE (Ito), integrated over dt = 0.1 by classical fourth-order Runge-Kutta" in report
    assert "d/dt mean(x) = mean(x) - mean(x)*mean(x) - C[x^2]" in report       # d mu/dt = E[x - x^2]
    assert as_dict(system)["integrator"] == {"method": "rk4", "substeps": 4}


def test_the_substep_key_is_read():
    assert system_of(logistic(substeps=3), CENTRAL).integrator.substeps == 3
    with pytest.raises(SpecError, match="RK4 substep count 0 is outside"):
        load_spec_text(logistic(substeps=0).encode(), "s.yaml")


def test_a_moment_ode_that_closes_keeps_the_exact_flow():
    """An Ornstein-Uhlenbeck process closes: the closure setting is unused and the step is the exponential."""
    text = ("treeringc: 1\nname: ou\ncentral: true\nclosure: {method: normal, order: 2}\n"
            "time: {continuous: true, dt: 0.1, discretise: exact}\nwiener: [W]\n"
            "states:\n  x: {drift: -x, diffusion: {W: 0.5}}\ninitial:\n  x: {dist: normal, mean: 1, std: 0.1}\n"
            "moments: [x, x^2]\n")
    system = system_of(text, CENTRAL)
    assert system.integrator is None and system.closure.exact
    assert any("closes exactly; the closure setting" in note for note in system.compile_notes)


# --- two states and an input: the Duffing oscillator, dx = v dt + 0.05 dW, dv = (-x - x^3 - 0.2 v + f) dt +
# 0.3 dW + 0.1 x dB (correlated noise on both states, and a diffusion that reads a state) ------------------

def duffing(discretise: str = "exact", dt: str = "0.1", name: str = "duffing_sde") -> str:
    return f"""treeringc: 1
name: {name}
central: true
closure: {{method: normal, order: 4}}
time: {{continuous: true, dt: {dt}, discretise: {discretise}}}
wiener: [W, B]
inputs: [f]
states:
  x: {{drift: v, diffusion: {{W: 0.05}}}}
  v: {{drift: -x - x^3 - 0.2*v + f, diffusion: {{W: 0.3, B: 0.1*x}}}}
initial:
  x: {{dist: normal, mean: 1, std: 0.1}}
  v: {{dist: normal, mean: 0, std: 0.1}}
moments: [x, v, x^2, v^2, x*v]
"""


FORCE = 0.5 * np.sin(0.3 * np.arange(20))[:, None]


def test_the_closed_euler_maruyama_step_converges_to_the_integrated_closure(tmp_path):
    """An independent check of the closed moment ODE: TreeRing's closure of the Euler-Maruyama step of dt (the
    discrete machinery) differs from the RK4-integrated closed ODE by O(dt), so halving dt (1e-3, 5e-4) halves
    the largest difference over 20 steps of 0.1 on every moment of the two-state, forced Duffing oscillator."""
    exact = _module(duffing(), tmp_path / "exact")
    reference = exact.propagate(exact.initial_moments(), inputs=FORCE)
    differences = []
    for repeat, dt in ((100, "0.001"), (200, "0.0005")):
        euler = _module(duffing("euler-maruyama", dt, f"duffing_em{repeat}"), tmp_path / str(repeat))
        assert sorted(euler.MOMENTS) == sorted(exact.MOMENTS)
        rows = euler.propagate(euler.initial_moments(), inputs=np.repeat(FORCE, repeat, axis=0))[::repeat]
        order = [euler.MOMENTS.index(name) for name in exact.MOMENTS]
        differences.append(np.max(np.abs(rows[:, order] - reference), axis=0))
    ratio = differences[0] / differences[1]
    assert np.all((1.8 < ratio) & (ratio < 2.2)), ratio
    assert np.max(differences[1]) < 5e-3


@pytest.mark.slow      # compiles C and C++ and traces JAX and CasADi once more (~15 s)
def test_every_target_equals_numpy_with_inputs(tmp_path):
    assert_every_target_agrees(system_of(duffing(), CENTRAL), tmp_path, u=FORCE)


# --- derived moments: the gamma and log-normal closures of the logistic SDE (a positive state) -------------

@pytest.mark.parametrize("method, bound", [("gamma", 0.025), ("lognormal", 0.06)])
def test_a_derived_moment_closure_follows_monte_carlo(tmp_path, reference, method, bound):
    """The closure program runs before each of RK4's evaluations. Measured worst variance errors against the
    2e5-path Monte Carlo: gamma 1.1 %, log-normal 4.0 % (normal: 1.3 %); asserted within `bound` + 4 standard
    errors at every step, and the means within 0.5 %."""
    mc_mean, mc_variance = reference
    text = logistic(name=f"logistic_{method}").replace("method: normal", f"method: {method}")
    system = system_of(text, CENTRAL)
    assert system.derived_moments and system.closure_program.outputs
    mean, variance = _mean_variance(_module(text, tmp_path))
    samples = 40000
    assert np.all(np.abs(mean - mc_mean) <= 0.005 * mc_mean + 4 * np.sqrt(mc_variance / samples))
    assert np.all(np.abs(variance - mc_variance) <= bound * mc_variance + 4 * mc_variance * np.sqrt(2 / samples))


@pytest.mark.slow      # compiles C and C++ and traces JAX and CasADi once more (~15 s)
def test_every_target_equals_numpy_with_derived_moments(tmp_path):
    text = logistic(name="logistic_gamma_sde").replace("method: normal", "method: gamma")
    assert_every_target_agrees(system_of(text, CENTRAL), tmp_path, steps=20)


def test_a_diffusion_that_does_not_vanish_at_zero_is_refused_by_the_positive_closures():
    text = logistic().replace("method: normal", "method: gamma").replace("0.3*x}", "0.3}")
    with pytest.raises(SpecError, match="the diffusion of state 'x' does not vanish at x = 0"):
        system_of(text, CENTRAL)


def test_verify_judges_the_integrated_closure_by_relative_errors():
    """`treeringc verify` simulates the SDE itself (Euler-Maruyama substeps) and judges the RK4-integrated closure
    by relative errors (threshold 5 %)."""
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario
    text = logistic()
    report = verify.run(load_spec_text(text.encode(), "logistic_sde.yaml"), system_of(text, CENTRAL), Scenario(20),
                        10_000, 5)
    assert report.closure is not None and report.passed, verify.format_report(report)
    assert [name for name, _, _ in report.closure.per_moment()] == ["mean(x)", "Var[x]"]


# --- an angle driven by a random state: the lifted cos/sin follow their own Ito SDE -------------------------

UNICYCLE = ROOT / "specs" / "approximate" / "unicycle_random_speed_sde.yaml"


def test_an_angle_driven_by_a_random_speed_follows_monte_carlo():
    """d cos(theta) = -0.3 v sin(theta) dt: no finite closure, closed at order 4 with no Taylor truncation.
    Measured with 5e4 paths over 30 steps: worst relative errors 0.08 % / 0.27 % (mean / Var of x), 0.41 % /
    0.40 % (y), within the Monte Carlo's noise (order 2: Var[x] 1.7 %). Asserted through `verify` (Euler-Maruyama
    substeps of the SDE, 2e4 paths): every output mean and variance within 3 %."""
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario
    text = UNICYCLE.read_text()
    system = system_of(text, CENTRAL)
    assert system.integrator is not None and "sin(theta)" in " ".join(system.states)
    report = verify.run(load_spec_text(text.encode(), "unicycle.yaml"), system, Scenario(30), 20_000, 5)
    assert report.closure is not None and report.passed, verify.format_report(report)
    assert max(error for _, error, _ in report.closure.per_moment()) < 0.03, verify.format_report(report)


def test_an_angle_with_a_constant_rate_still_closes_exactly():
    """The car of specs/car_sde.yaml (heading rate a constant): degree weights exist for the lifted SDE, so a
    `closure:` setting is unused and the step is the exact flow."""
    text = (ROOT / "specs" / "car_sde.yaml").read_text() + "closure: {method: normal, order: 2}\n"
    system = system_of(text, CENTRAL)
    assert system.integrator is None and system.closure.exact


@pytest.mark.slow      # compiles C and C++ and traces JAX and CasADi once more (~15 s)
def test_every_target_equals_numpy_with_an_angle(tmp_path):
    assert_every_target_agrees(system_of(UNICYCLE.read_text(), CENTRAL), tmp_path, steps=10)


@pytest.mark.parametrize("inputs, parameters", [((), ()), (("a",), ()), ((), ("r",)), (("a",), ("r",))],
                         ids=["plain", "inputs", "parameters", "both"])
def test_rk4_calls_are_decided_in_python(inputs, parameters):
    """The RK4 step's call arguments (python_family.rk4_calls, which module.py.jinja's rk4() and the JAX
    module print as they are): numpy's `_rate` takes the prepared coefficients only with parameters, JAX's
    always (`()` without)."""
    from types import SimpleNamespace

    from treeringc.backends.shared.python_family import rk4_calls

    system = SimpleNamespace(inputs=inputs, parameters=parameters)
    numpy_calls, jax_calls = rk4_calls(system, False), rk4_calls(system, True)
    prepared = ", prepared" if parameters else ""
    assert numpy_calls["rate"] == f"_rate(m, u{prepared})" and numpy_calls["stage"] == "u" + prepared
    assert numpy_calls["one"] == (", u" if inputs else "") + prepared
    assert numpy_calls["fast_step"] == ("np.array(_step_one(m.tolist()" + (", u.tolist()" if inputs else "")
                                        + (", [float(a) for a in prepared]" if parameters else "") + "))")
    assert numpy_calls["scalar_test"] == (" and not any(np.ndim(a) for a in prepared)" if parameters else "")
    assert jax_calls["stage"] == "u, prepared"
    assert jax_calls["rate"] == ("_rate(m, u, prepared)" if parameters else "_rate(m, u, ())")
