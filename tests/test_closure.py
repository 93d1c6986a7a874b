"""Approximate closures (issue 25): labels, refusals, exact systems untouched, the normal closure against an
independent derivation, Monte Carlo agreement within stated relative errors, and every target equal.

Every spec here states its coordinates (`central: true` / `false`) explicitly: the default is changing.
"""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import sympy
import sympy.stats
from click.testing import CliRunner

import c_harness as h
from conftest import ROOT, import_generated, system_of
from treeringc import render
from treeringc.algebra.approximate import normal_closure
from treeringc.cli import main
from treeringc.errors import SpecError
from treeringc.pipeline import Options
from treeringc.tools.basis_report import as_dict, as_text
from treeringc.tools.simulate import Scenario, sample_paths

LOGISTIC = """treeringc: 1
name: logistic
central: true
closure: {method: METHOD, order: ORDER}
states:
  x: x + 0.1*x*(1 - x) + w
disturbances:
  w: {dist: normal, std: 0.02}
initial:
  x: {dist: normal, mean: 0.3, std: 0.03}
moments: [x, x^2]
"""

LINEAR = """treeringc: 1
name: linear
central: true
CLOSURE
states:
  x: 0.9*x + 0.1*y + w
  y: 0.8*y + w
disturbances:
  w: {dist: normal, std: 0.1}
initial:
  x: {dist: normal, mean: 1, std: 0.2}
  y: 0
moments: [x, y, x^2, x*y, y^2]
"""


def logistic(method: str = "normal", order: int = 2) -> str:
    return LOGISTIC.replace("METHOD", method).replace("ORDER", str(order))


# --- labels ------------------------------------------------------------------------------------------

def test_every_target_says_the_system_is_approximate():
    system = system_of(logistic())
    assert system.approximate and system.closure.method == "normal" and system.closure.order == 2
    assert dict(system.closure.closed) == {"C[x^3]": "0", "C[x^4]": "3*C[x^2]^2"}
    python, = render(system, "python")
    assert python.content.startswith('"""Approximate moment propagator')
    assert "CLOSURE = {" in python.content and "'C[x^4]': '3*C[x^2]^2'" in python.content
    jax, = render(system, "jax")
    assert jax.content.startswith('"""Approximate moment propagator') and "check_closure" in jax.content
    header, source = render(system, "c")
    assert '#define LOGISTIC_CLOSURE "normal"' in header.content
    assert "#define LOGISTIC_CLOSURE_ORDER 2" in header.content and "Approximate (see LOGISTIC_CLOSURE)" in header.content
    assert "int logistic_check_closure(" in source.content
    cpp, = render(system, "cpp")
    assert '#define LOGISTIC_CLOSURE "normal"' in cpp.content and "inline constexpr const char *kClosure" in cpp.content


def test_basis_lists_the_closed_moments_and_compile_notes_it(tmp_path):
    system = system_of(logistic())
    text = as_text(system)
    assert "approximate: the normal closure at order 2" in text
    assert "  C[x^4] = 3*C[x^2]^2" in text and "  C[x^3] = 0" in text
    assert as_dict(system)["closure"]["closed"] == [{"moment": "C[x^3]", "replaced_by": "0"},
                                                   {"moment": "C[x^4]", "replaced_by": "3*C[x^2]^2"}]
    spec = tmp_path / "logistic.yaml"
    spec.write_text(logistic())
    result = CliRunner().invoke(main, ["compile", str(spec), "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    notes = [line for line in result.output.splitlines() if ": note: " in line]
    assert notes == [f"{spec}:4:10: note: {system.closure.summary}"]


# --- refusals --------------------------------------------------------------------------------------------

def test_raw_coordinates_are_refused_with_the_reason():
    with pytest.raises(SpecError, match="works in central coordinates"):
        system_of(logistic().replace("central: true", "central: false"))
    with pytest.raises(SpecError, match="works in central coordinates"):
        system_of(logistic(), Options(central=False))


def test_positive_closures_need_positive_states():
    text = logistic("gamma").replace("{dist: normal, std: 0.02}", "{dist: uniform, low: 0, high: 0.01}")
    text = text.replace("{dist: normal, mean: 0.3, std: 0.03}", "{dist: uniform, low: 0.2, high: 0.4}")
    assert system_of(text).closure.method == "gamma"        # positive states: built (tests/test_closure_gamma.py)
    with pytest.raises(SpecError, match="the gamma closure needs positive states: the update of state 'x' reads"):
        system_of(logistic("gamma").replace("{dist: normal, mean: 0.3, std: 0.03}",
                                            "{dist: uniform, low: 0.2, high: 0.4}"))
    with pytest.raises(SpecError, match="needs positive states: the update of state 'x' reads the disturbance"):
        system_of(logistic("lognormal").replace("{dist: normal, mean: 0.3, std: 0.03}",
                                                "{dist: uniform, low: 0.2, high: 0.4}"))


# --- exact systems untouched ------------------------------------------------------------------------

@pytest.mark.parametrize("central", [True, False])
def test_a_system_that_closes_exactly_keeps_its_exact_output(central):
    plain = LINEAR.replace("CLOSURE\n", "").replace("central: true", f"central: {str(central).lower()}")
    closed = LINEAR.replace("CLOSURE", "closure: {method: normal, order: 2}").replace(
        "central: true", f"central: {str(central).lower()}")
    exact, labelled = system_of(plain), system_of(closed)
    assert labelled.closure.exact and not labelled.approximate
    assert labelled.closure.summary.startswith("closes exactly; the closure setting (normal, order 2) is unused")
    def body(system, language):    # the stamp names the spec's own hash, which differs by the closure line
        return [[line for line in f.content.splitlines() if "sha256" not in line] for f in render(system, language)]
    for language in ("python", "jax", "c", "cpp"):
        assert body(exact, language) == body(labelled, language)


def test_method_exact_is_the_default():
    assert system_of(LINEAR.replace("CLOSURE", "closure: {method: exact}")).closure is None


# --- the closure against an independent derivation ------------------------------------------------

def test_normal_closure_at_order_2_is_the_gaussian_step_of_the_logistic_map(tmp_path):
    """E[f(x)] and Var[f(x)] for x ~ N(mu, s), f the logistic update, from the normal law's moment generating
    function exp(mu t + s t^2 / 2) (E[x^k] = k! [t^k]): the normal closure at order 2 is this Gaussian map."""
    mu, s, t, x = sympy.Symbol("mu"), sympy.Symbol("s"), sympy.Symbol("t"), sympy.Symbol("x")
    generating = sympy.series(sympy.exp(mu * t + s * t ** 2 / 2), t, 0, 5).removeO()

    def expectation(polynomial):
        poly = sympy.Poly(sympy.expand(polynomial), x)
        return sum(c * sympy.factorial(k) * generating.coeff(t, k) for (k,), c in poly.terms())

    f = x + sympy.Rational(1, 10) * x * (1 - x)
    mean = expectation(f)
    variance = expectation(f ** 2) - mean ** 2 + sympy.Rational(1, 50) ** 2
    module = import_generated(system_of(logistic()), tmp_path)
    rng = np.random.default_rng(3)
    for m, v in zip(rng.uniform(-2, 2, 5), rng.uniform(0, 0.5, 5)):
        expected = [float(mean.subs({mu: m, s: v})), float(variance.subs({mu: m, s: v}))]
        assert np.allclose(module.step([m, v]), expected, rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("order", [2, 3, 4, 5])
def test_cumulant_neglect_matches_the_cumulant_series(order):
    """C[x^n] with cumulants above `order` zero, from sympy's series of exp(sum k_j t^j / j!), with the kept
    cumulants k_j written through the central moments (themselves from the same series inverted)."""
    t = sympy.Symbol("t")
    C = {j: sympy.Symbol(f"C{j}") for j in range(2, order + 1)}
    k = {j: sympy.Symbol(f"k{j}") for j in range(2, order + 1)}
    series = sympy.series(sympy.exp(sum(k[j] * t ** j / sympy.factorial(j) for j in k)), t, 0, 2 * order + 3).removeO()
    moment = {n: sympy.expand(series.coeff(t, n) * sympy.factorial(n)) for n in range(2, 2 * order + 3)}
    solved = sympy.solve([moment[j] - C[j] for j in k], list(k.values()), dict=True)[0]
    for n in range(order + 1, 2 * order + 3):
        expected = sympy.expand(moment[n].subs(solved))
        found = sum(sympy.Integer(c) * sympy.Mul(*[C[sum(a)] for a in product])
                    for product, c in normal_closure((n,), order).items())
        assert sympy.expand(found - expected) == 0, n


def test_bivariate_isserlis():
    """C[x^2*y^2] = C[x^2] C[y^2] + 2 C[x*y]^2 under a normal law (sympy.stats, a bivariate normal)."""
    a, b, r = sympy.symbols("a b r", positive=True)
    z1, z2 = sympy.stats.Normal("z1", 0, 1), sympy.stats.Normal("z2", 0, 1)
    x, y = a * z1, b * (r * z1 + sympy.sqrt(1 - r ** 2) * z2)
    expected = sympy.expand(sympy.stats.E(x ** 2 * y ** 2))
    cov = {(2, 0): a ** 2, (0, 2): b ** 2, (1, 1): a * b * r}
    found = sum(sympy.Integer(c) * sympy.Mul(*[cov[f] for f in product])
                for product, c in normal_closure((2, 2), 2).items())
    assert sympy.simplify(found - expected) == 0


# --- Monte Carlo ------------------------------------------------------------------------------------------

SAMPLES = 40_000
STEPS = 50


def _monte_carlo(spec_path, states):
    from treeringc import load_spec
    spec = load_spec(str(spec_path))
    for _, final in sample_paths(spec, Scenario(STEPS), SAMPLES, np.random.default_rng(11)):
        pass
    return {name: (final[name].mean(), final[name].var(ddof=1)) for name in states}


@pytest.mark.parametrize("name, states, tolerance", [
    # order 4: relative errors measured below 1 % (bench/bench_closure.py); the Monte Carlo's own relative
    # standard error of a variance at 40 000 samples is sqrt(2 / 40 000) = 0.7 %, so 3 % is > 4 sigma away
    ("logistic_growth", ("x",), 0.03),
    ("duffing", ("x", "v"), 0.03),
])
def test_order_4_closure_agrees_with_monte_carlo(tmp_path, name, states, tolerance):
    path = ROOT / "specs" / "approximate" / f"{name}.yaml"
    system = system_of(path)
    assert system.approximate and system.closure.order == 4
    module = import_generated(system, tmp_path)
    final = module.propagate(module.initial_moments(), steps=STEPS)[-1]
    sampled = _monte_carlo(path, states)
    for state in states:
        mean, variance = final[system.moments.index(f"mean({state})")], final[system.moments.index(f"C[{state}^2]")]
        mc_mean, mc_variance = sampled[state]
        assert abs(variance / mc_variance - 1) < tolerance, (state, variance, mc_variance)
        # the mean's sampling error is sqrt(variance / SAMPLES): allow 5 of those plus 1 % of the spread
        assert abs(mean - mc_mean) < 5 * np.sqrt(mc_variance / SAMPLES) + 0.01 * np.sqrt(mc_variance), state


# --- run-time breakdown ----------------------------------------------------------------------------

def test_a_negative_variance_names_the_step_and_moment(tmp_path):
    module = import_generated(system_of(logistic()), tmp_path)
    with pytest.raises(ValueError, match=r"broke down at step 0: C\[x\^2\] is -0.1 \(a negative variance\)"):
        module.propagate([0.3, -0.1], steps=2)
    with pytest.raises(ValueError, match=r"broke down at step \d+: (mean\(x\)|C\[x\^2\]) is (-?inf|nan)"):
        module.propagate([30.0, 0.01], steps=40)      # the logistic map diverges from far above 1
    assert module.propagate([0.3, 0.001], steps=3).shape == (4, 2)


# --- every target equal ---------------------------------------------------------------------------

def test_python_jax_c_and_cpp_agree_on_the_closed_step(tmp_path):
    system = system_of(logistic(order=4))
    module = import_generated(system, tmp_path)
    m0 = module.initial_moments()
    expected = module.propagate(m0, steps=20)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = import_generated(system, tmp_path, "jax")
    assert np.allclose(np.asarray(jax_module.propagate(m0, steps=20)), expected, rtol=1e-12, atol=1e-15)
    problem = h.Problem(np.zeros(1), m0, np.zeros((20, 0)), np.tile(m0, (2, 1)), np.zeros((2, 0)))
    for kind, build in (("cc", h.build_c), ("c++", h.build_cpp)):
        if h.compiler(kind) is None:
            pytest.skip(f"no {kind}")
        out = h.run(build(system, problem, tmp_path / kind.replace("+", "p"), h.compiler(kind)), problem)
        assert np.allclose(out["propagate"], expected, rtol=1e-12, atol=1e-15), kind


def test_the_casadi_module_is_labelled_and_equal_to_the_numpy_module(tmp_path):
    pytest.importorskip("casadi")
    system = system_of(logistic(order=4))
    module = import_generated(system, tmp_path)
    casadi_module = import_generated(system, tmp_path, "casadi")
    assert casadi_module.__doc__.startswith("Approximate moment propagator")
    assert casadi_module.CLOSURE == module.CLOSURE and "CLOSURE" in casadi_module.__all__
    m0 = module.initial_moments()
    trajectory = np.array(casadi_module.propagate(m0, 20)).T
    assert np.allclose(trajectory, module.propagate(m0, steps=20), rtol=1e-13, atol=1e-16)


CHECK_DRIVER_C = """#include <stdio.h>
#include "logistic.h"
int main(void)
{
    double traj[6] = {0.3, 0.001, 0.31, 0.002, 0.32, -0.5};
    size_t step = 99;
    int good = logistic_check_closure(traj, 2, &step);
    int bad = logistic_check_closure(traj, 3, &step);
    printf("%d %d %zu\\n", good, bad, step);
    return 0;
}
"""


def test_c_and_cpp_check_closure_return_the_moment_and_step(tmp_path):
    system = system_of(logistic())
    if h.compiler("cc") is None or h.compiler("c++") is None:
        pytest.skip("no C or C++ compiler")
    h.write_generated(system, "c", tmp_path)
    (tmp_path / "check.c").write_text(CHECK_DRIVER_C)
    c = h.compile_cached([h.compiler("cc"), *h.C_FLAGS, "-I", str(tmp_path), str(tmp_path / "logistic.c"),
                          str(tmp_path / "check.c"), "-o", str(tmp_path / "check_c")])
    h.write_generated(system, "cpp", tmp_path)
    (tmp_path / "check.cpp").write_text(CHECK_DRIVER_C.replace('"logistic.h"', '"logistic.hpp"').replace(
        "logistic_check_closure", "logistic::check_closure").replace("#include <stdio.h>", "#include <cstdio>"))
    cpp = h.compile_cached([h.compiler("c++"), *h.CXX_FLAGS, "-I", str(tmp_path), str(tmp_path / "check.cpp"),
                            "-o", str(tmp_path / "check_cpp")])
    for program in (c, cpp):
        assert subprocess.run([str(program)], capture_output=True, text=True, check=True).stdout.split() == \
            ["0", "2", "2"]


PROPAGATE_DRIVER_C = """#include <math.h>
#include <stdio.h>
#include "logistic.h"
int main(void)
{
    const double good[2] = {0.3, 0.001}, bad[2] = {0.3, -0.5};
    double traj[4 * 2];
    long held = logistic_propagate(good, 3, NULL, traj);
    long broke = logistic_propagate(bad, 3, NULL, traj);
    printf("%ld %ld %zu %d %d %d\\n", held, broke, LOGISTIC_CLOSURE_ROW(broke), LOGISTIC_CLOSURE_MOMENT(broke),
           traj[3] < 0, isnan(traj[2 * 2]) && isnan(traj[3 * 2 + 1]));
    return 0;
}
"""


def test_c_and_cpp_propagate_return_the_step_and_moment_where_the_closure_broke_down(tmp_path):
    """From a negative variance the first written row (t = 1) breaks down in C[x^2]: -(1 + 1 + 2 * 1), the rows
    after it NaN; a start that holds returns 0."""
    system = system_of(logistic())
    if h.compiler("cc") is None or h.compiler("c++") is None:
        pytest.skip("no C or C++ compiler")
    h.write_generated(system, "c", tmp_path)
    (tmp_path / "propagate.c").write_text(PROPAGATE_DRIVER_C)
    c = h.compile_cached([h.compiler("cc"), *h.C_FLAGS, "-I", str(tmp_path), str(tmp_path / "logistic.c"),
                          str(tmp_path / "propagate.c"), "-o", str(tmp_path / "propagate_c"), "-lm"])
    h.write_generated(system, "cpp", tmp_path)
    cxx = (PROPAGATE_DRIVER_C.replace('"logistic.h"', '"logistic.hpp"').replace("#include <math.h>", "#include <cmath>")
           .replace("#include <stdio.h>", "#include <cstdio>").replace("logistic_propagate", "logistic::propagate")
           .replace("LOGISTIC_CLOSURE_ROW(broke)", "logistic::closure_row(broke)")
           .replace("LOGISTIC_CLOSURE_MOMENT(broke)", "logistic::closure_moment(broke)")
           .replace("isnan(", "std::isnan("))
    (tmp_path / "propagate.cpp").write_text(cxx)
    cpp = h.compile_cached([h.compiler("c++"), *h.CXX_FLAGS, "-I", str(tmp_path), str(tmp_path / "propagate.cpp"),
                            "-o", str(tmp_path / "propagate_cpp")])
    for program in (c, cpp):
        assert subprocess.run([str(program)], capture_output=True, text=True, check=True).stdout.split() == \
            ["0", "-4", "1", "1", "1", "1"]


# --- the examples -----------------------------------------------------------------------------------

APPROXIMATE_SPECS = sorted((ROOT / "specs" / "approximate").glob("*.yaml"))


@pytest.mark.parametrize("path", APPROXIMATE_SPECS, ids=[p.stem for p in APPROXIMATE_SPECS])
def test_every_example_validates_and_says_what_it_approximates(path):
    from schema_validator import schema_errors, yaml12_data
    from treeringc.frontend.schema import spec_schema
    from treeringc.frontend.yamltree import parse_yaml
    data = path.read_bytes()
    assert schema_errors(spec_schema(), yaml12_data(parse_yaml(data, path.name))) == []
    text = data.decode().replace("order: 4", "order: 2")      # order 2 keeps this test fast
    system = system_of(text)
    assert system.approximate and system.closure.closed
    angles_driven_by_states = ("pendulum_noisy", "bicycle_random_speed", "planar_quadrotor", "bicycle_random_steering")
    smooth_functions_of_states = ("bicycle_random_steering", "tank_torricelli", "growth_saturation")     # tests/test_closure_smooth.py
    assert bool(system.closure.truncations) == (path.stem in angles_driven_by_states + smooth_functions_of_states)
    # an increment of states alone is expanded about its running mean; one reading an input (the commanded
    # steering angle) about 0
    centred_increments = ("pendulum_noisy", "planar_quadrotor", "bicycle_random_steering")
    for truncation in system.closure.truncations:
        if not truncation.startswith("cos/sin("):
            assert path.stem in smooth_functions_of_states and "Taylor about the running mean, degree 2" in truncation
            continue
        if path.stem in centred_increments:
            assert "Taylor about the running mean, degree 2: cos/sin of the mean increment" in truncation
        else:
            assert "Taylor polynomials of degree 2 in the random increment about 0" in truncation
        assert truncation in as_text(system)
        python, = render(system, "python")
        assert "truncated: cos/sin(" in python.content


def test_a_random_angle_increment_is_refused_without_a_closure():
    text = (ROOT / "specs" / "approximate" / "pendulum_noisy.yaml").read_text()
    with pytest.raises(SpecError, match="'omega' is a polynomial state inside the update of angle state 'theta'"):
        system_of("\n".join(line for line in text.splitlines() if not line.startswith("closure:")))


def test_the_taylor_truncation_is_the_series_of_cos_and_sin():
    """The pendulum's increment r = dt*omega about its running mean: one step of cos(theta') from a point start
    (the deviation 0) is cos(theta + r) exactly; with omega ~ N(0, s^2) it is cos(theta) E[1 - (r - r(mu))^2/2],
    the series of degree 2, within (dt s)^4/8 of the exact cos(theta) exp(-(dt s)^2/2)."""
    text = (ROOT / "specs" / "approximate" / "pendulum_noisy.yaml").read_text().replace("order: 4", "order: 2")
    system = system_of(text)
    from treeringc.tools.verify import generated_source, load_module
    module = load_module(generated_source(system), "pendulum_taylor")
    theta, omega = 0.7, 1.3
    after = module.step(module.initial_moments(theta=theta, omega=omega))
    assert after[system.moments.index("mean(cos(theta))")] == pytest.approx(np.cos(theta + 0.05 * omega), rel=1e-14)
    spread = 0.05 * 0.1                          # the spec's omega: normal, mean 0, std 0.1
    after = module.step(module.initial_moments(theta=theta))
    assert after[system.moments.index("mean(cos(theta))")] == pytest.approx(
        np.cos(theta) * (1 - spread ** 2 / 2), rel=1e-14)
    assert abs(after[system.moments.index("mean(cos(theta))")] - np.cos(theta) * np.exp(-spread ** 2 / 2)) < spread ** 4 / 8


def test_an_increment_that_reads_an_input_is_truncated_about_zero():
    """The random-speed bicycle's heading increment dt*v*tan(delta)/L reads the commanded steering angle, so its
    cos/sin are Taylor polynomials about 0: from a point start, one step of cos(theta') is the series of
    cos(theta + r) of degree 2, within r^3/6 of it."""
    text = (ROOT / "specs" / "approximate" / "bicycle_random_speed.yaml").read_text().replace("order: 4", "order: 2")
    system = system_of(text.replace("closure: {method: normal, order: 2}", "closure: {method: normal, order: 2, taylor: 2}"))
    from treeringc.tools.verify import generated_source, load_module
    module = load_module(generated_source(system), "bicycle_taylor")
    theta, v, delta = 0.3, 5.0, 0.4
    after = module.step(module.initial_moments(x=0.0, y=0.0, theta=theta, v=v), [5.0, delta])
    r = 0.1 * v * np.tan(delta) / 2.7
    cos_r, sin_r = 1 - r ** 2 / 2, r
    assert after[system.moments.index("mean(cos(theta))")] == pytest.approx(
        np.cos(theta) * cos_r - np.sin(theta) * sin_r, rel=1e-13)
    assert abs(after[system.moments.index("mean(cos(theta))")] - np.cos(theta + r)) < r ** 3 / 6


# --- verify --------------------------------------------------------------------------------------------

def test_verify_reports_relative_errors_and_flags_a_breakdown():
    from treeringc import load_spec_text
    from treeringc.tools import verify
    text = logistic(order=4)
    spec = load_spec_text(text.encode(), "logistic.yaml")
    report = verify.run(spec, system_of(text), Scenario(30), 20_000, 5)
    assert report.closure is not None and report.passed, verify.format_report(report)
    assert [name for name, _, _ in report.closure.per_moment()] == ["mean(x)", "Var[x]"]
    assert "relative error against Monte Carlo" in verify.format_report(report)
    assert "cost: approximate propagation (" in verify.format_report(report)
    assert "exact propagation" not in verify.format_report(report)
    # no line calls the closed moments exact: the table's column and the z-score's definition say "closed"
    assert "exact" not in verify.format_report(report).lower().replace("closes exactly", ""), \
        verify.format_report(report)
    assert verify.format_report(report).rstrip().splitlines()[-1].startswith("PASS: approximate closure, worst")
    # a closed step that breaks down: the generated module, started from a negative variance
    system = system_of(text)
    module = verify.load_module(verify.generated_source(system), "logistic_broken")
    start = module.initial_moments()
    start[system.moments.index("C[x^2]")] = -1e-4
    module.initial_moments = lambda **_: start
    broken = verify.run(spec, system, Scenario(30), 2_000, 5, module=module)
    assert not broken.passed and "broke down at step 0: C[x^2] is -0.0001" in broken.closure.breakdown
    assert "FAIL: the approximate closure broke down" in verify.format_report(broken)


# --- composition -----------------------------------------------------------------------------------------

def test_parameters_constraints_and_gaussian_starts_compose(tmp_path):
    """Run-time parameters give the folded system's numbers; a constraint and the normal start read the closed
    moments like any others."""
    parametric = (logistic(order=4).replace("x: x + 0.1*x*(1 - x) + w", "x: x + r*x*(1 - x) + w")
                  .replace("{dist: normal, std: 0.02}", "{dist: normal, std: s}")
                  .replace("central: true\n", "central: true\nparameters: {r: 0.1, s: 0.02}\n")
                  + "constraints:\n  high: {violated_if: \"x - 1.1 > 0\"}\n")
    folded = import_generated(system_of(logistic(order=4)), tmp_path)
    module = import_generated(system_of(parametric), tmp_path)
    expected = folded.propagate(folded.initial_moments(), 20)
    assert np.allclose(module.propagate(module.initial_moments(), 20), expected, rtol=1e-13, atol=1e-17)
    wider = module.propagate(module.initial_moments(), 20, params={"r": 0.1, "s": 0.04})
    assert wider[-1, 1] > expected[-1, 1]
    assert np.allclose(module.initial_moments_gaussian([0.3], [[0.03 ** 2]]), folded.initial_moments())
    mean, variance = module.constraint_moments(expected[-1], "high")
    assert mean == pytest.approx(expected[-1, 0] - 1.1) and variance == pytest.approx(expected[-1, 1])
