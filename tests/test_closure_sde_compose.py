"""An integrated closure (continuous time, `discretise: exact` with `closure:`: RK4 on the closed central moment
ODE, treeringc/algebra/closure_sde.py) composed with run-time parameters and chance constraints (issue 25).

The example specs/approximate/logistic_rate_sde.yaml is the logistic SDE dx = (r x - x^2) dt + s x dW with r and s
run-time parameters and two constraints (`overshoot`, Cantelli; `band`, `order: 4`). Checked: at its defaults
it is the non-parametric example with the numbers written in, and at other values the spec with those values
written in as constants; against an Euler-Maruyama Monte Carlo of the SDE (means, variances, the constraints'
E[g], Var[g] and band's third and fourth central moments: relative errors); every target (numpy scalar and
batched, JAX, CasADi, C, C++, both step styles) equal to numpy at non-default parameters and inputs; JAX
gradients with respect to the parameters, the inputs and the start, and C++ dual numbers with respect to a
parameter, against central differences; the constraint functions of C and C++ against Python; `verify --param
--constraint`; and the refusals that remain (raw coordinates; a positive closure whose drift at 0 reads a
parameter).

Every system here is built in central coordinates, stated explicitly: an approximate closure replaces central
moments, and raw coordinates are refused (tested below).
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from conftest import ROOT, _import_file, import_generated, system_of
from parametric_specs import substituted
from test_constraints import PARAMETRIC_WRAPPER, _compile_shared
from test_parameters_c import STEPS as DRIVER_STEPS, _compile, _floats, _run
from treeringc import render
from treeringc.errors import SpecError
from treeringc.options import Options

CENTRAL = Options(central=True)
EXAMPLE = ROOT / "specs" / "approximate" / "logistic_rate_sde.yaml"
PLAIN = ROOT / "specs" / "approximate" / "logistic_sde.yaml"
VALUES = {"r": 1.3, "s": 0.25}        # away from the defaults (1, 0.3)
BAND = {"target": 1.25, "tol": 0.01}
ORDER_TWO = ("cantelli", "vp", "gauss")     # the C/C++ risk codes 0, 1, 2
CAP = {"cap": 1.5}


def example() -> str:
    return EXAMPLE.read_text()


def harvested() -> str:
    """The example with a harvesting effort e as an input: dx = (r x - x^2 - e x) dt + s x dW."""
    return (example().replace("name: logistic_rate_sde", "name: logistic_harvest_sde")
            .replace("drift: r*x - x^2", "drift: r*x - x^2 - e*x").replace("\nstates:", "\ninputs: [e]\nstates:", 1))


EFFORT = 0.2 + 0.1 * np.sin(0.3 * np.arange(DRIVER_STEPS))[:, None]


def _module(text, directory, language="python", options=CENTRAL):
    directory.mkdir(parents=True, exist_ok=True)
    return import_generated(system_of(text, options), directory, language)


@pytest.fixture(scope="module")
def numpy_module(tmp_path_factory):
    return _module(example(), tmp_path_factory.mktemp("rate"))


def without_constraints(text: str) -> str:
    return text[:text.index("constraints:")]


def test_the_parameters_at_their_defaults_are_the_numbers_written_in(numpy_module, tmp_path):
    """Without its constraints the example at its defaults is specs/approximate/logistic_sde.yaml (r = 1 and
    s = 0.3 written in, 4 moments); with them, at VALUES, it is the example with VALUES as constants: the same
    closed ODE, coefficients folded instead of prepared."""
    plain = _module(PLAIN.read_text(), tmp_path / "plain")
    ours = _module(without_constraints(example()), tmp_path / "ours")
    assert ours.MOMENTS == plain.MOMENTS
    np.testing.assert_allclose(ours.propagate(ours.initial_moments(), 50), plain.propagate(plain.initial_moments(), 50),
                               rtol=1e-13, atol=1e-16)
    folded = _module(substituted(example(), VALUES), tmp_path / "folded")
    assert not folded.__dict__.get("PARAMETERS")
    np.testing.assert_allclose(numpy_module.propagate(numpy_module.initial_moments(params=VALUES), 50, params=VALUES),
                               folded.propagate(folded.initial_moments(), 50), rtol=1e-13, atol=1e-16)


def _euler_maruyama(r, s, steps, samples, substeps, seed):
    """Paths of x at t = 1..steps of the SDE, by Euler-Maruyama with dt / substeps (independent of treeringc:
    the drift and diffusion written out here), from the example's gamma start."""
    rng = np.random.default_rng(seed)
    x = rng.gamma(100, 0.005, samples)
    h = 0.1 / substeps
    for _ in range(steps):
        for _ in range(substeps):
            x = x + (r * x - x * x) * h + s * x * np.sqrt(h) * rng.standard_normal(samples)
        yield x


def test_the_parameters_and_constraints_follow_monte_carlo_of_the_sde(numpy_module):
    """At r = 1.3, s = 0.25 over 40 steps. Measured against a 2e5-path Monte Carlo (40 substeps), worst over
    t = 1..40: relative errors mean 0.09 %, Var[x] 0.9 %, band's E[g] 1.1 %, Var[g] 2.5 %, fourth central moment
    31 %, and the third central moment within 0.23 Var[g]^1.5 (it crosses 0, so no relative error); g is
    strongly skewed near the target (kurtosis up to 26), where the order-4 closure's rows of C[x^5..8] and the
    Monte Carlo's own fourth moments are least accurate. Asserted on 4e4 paths: each within a bound a little
    above the measured error plus 4 of the Monte Carlo's standard errors (estimated from the samples)."""
    samples = 40000
    trajectory = numpy_module.propagate(numpy_module.initial_moments(params=VALUES), 40, params=VALUES)
    for t, x in enumerate(_euler_maruyama(VALUES["r"], VALUES["s"], 40, samples, 40, 5), start=1):
        m = trajectory[t]
        d = x - x.mean()
        noise = [4 * v.std() / np.sqrt(samples) for v in (x, d * d)]
        assert abs(m[0] - x.mean()) <= 0.002 * x.mean() + noise[0], t
        assert abs(m[1] - x.var()) <= 0.02 * x.var() + noise[1], t
        over_mean, over_var = numpy_module.constraint_moments(m, "overshoot", params=VALUES, **CAP)
        assert abs(over_mean - (x.mean() - CAP["cap"])) <= 0.002 * x.mean() + noise[0], t
        assert over_var == pytest.approx(m[1], rel=1e-14)
        g = (x - BAND["target"]) ** 2 - BAND["tol"]
        e = g - g.mean()
        ours = [float(v) for v in numpy_module.constraint_central_moments(m, "band", params=VALUES, **BAND)]
        scale = [abs(g.mean()), g.var(), g.var() ** 1.5, (e ** 4).mean()]
        for k, (bound, measured) in enumerate(zip((0.025, 0.05, 0.3, 0.4), (g, e * e, e ** 3, e ** 4))):
            error = 4 * measured.std() / np.sqrt(samples)
            assert abs(ours[k] - measured.mean()) <= bound * scale[k] + error, (t, k, ours[k], measured.mean())


def test_batched_parameters_are_each_trajectory_own(numpy_module, tmp_path):
    """A vector of r values is a batch: each row equals its own scalar run (numpy and JAX)."""
    rates = np.array([0.8, 1.0, 1.3])
    params = {"r": rates, "s": 0.25}
    m0 = numpy_module.initial_moments(params=params)
    batched = numpy_module.propagate(m0, 30, params=params)
    assert batched.shape == (31, 3, len(numpy_module.MOMENTS))
    for k, r in enumerate(rates):
        one = {"r": float(r), "s": 0.25}
        np.testing.assert_allclose(batched[:, k], numpy_module.propagate(numpy_module.initial_moments(params=one), 30,
                                                                         params=one), rtol=1e-13, atol=1e-16)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = _module(example(), tmp_path, "jax")
    np.testing.assert_allclose(np.asarray(jax_module.propagate(m0, 30, params=params)), batched, rtol=1e-12,
                               atol=1e-15)
    one_start = numpy_module.initial_moments()      # one start, a batch of parameters: the step broadcasts it
    np.testing.assert_allclose(np.asarray(jax_module.step(one_start, params=params)),
                               numpy_module.step(one_start, params=params), rtol=1e-12, atol=1e-15)
    assert numpy_module.step(one_start, params=params).shape == (3, len(numpy_module.MOMENTS))


def _harvest_reference(tmp_path):
    system = system_of(harvested(), CENTRAL)
    tmp_path.mkdir(parents=True, exist_ok=True)
    module = import_generated(system, tmp_path)
    m0 = module.initial_moments(params=VALUES)
    return system, module, m0, module.propagate(m0, DRIVER_STEPS, EFFORT, params=VALUES)


def test_every_target_equals_numpy_under_parameters_and_inputs(tmp_path):
    """numpy scalar and batched, JAX, CasADi, C and C++ (propagate, step, step_batch) at r = 1.3, s = 0.25 with a
    varying harvesting input, to 1e-12."""
    system, module, m0, expected = _harvest_reference(tmp_path)
    batched = module.propagate(np.tile(m0, (2, 1)), DRIVER_STEPS, np.repeat(EFFORT[:, None, :], 2, axis=1),
                               params=VALUES)
    np.testing.assert_allclose(batched[:, 1], expected, rtol=1e-13, atol=1e-16)
    stepped = [m0]
    for u in EFFORT:
        stepped.append(module.step(stepped[-1], u, params=VALUES))
    np.testing.assert_allclose(np.array(stepped), expected, rtol=1e-13, atol=1e-16)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = import_generated(system, tmp_path, "jax")
    np.testing.assert_allclose(np.asarray(jax_module.propagate(m0, DRIVER_STEPS, EFFORT, params=VALUES)), expected,
                               rtol=1e-12, atol=1e-15)
    pytest.importorskip("casadi")
    casadi_module = import_generated(system, tmp_path, "casadi")
    np.testing.assert_allclose(np.array(casadi_module.propagate(m0, DRIVER_STEPS, EFFORT.T, VALUES)).T, expected,
                               rtol=1e-12, atol=1e-15)
    numbers = [VALUES[p.name] for p in system.parameters]
    for language in ("c", "cpp"):
        if shutil.which("gcc" if language == "c" else "g++") is None:
            pytest.skip(f"no {language} compiler")
        rows = _run(_compile(tmp_path, system, language), numbers, m0, EFFORT)
        assert rows["code"][0] == ["0"]
        np.testing.assert_allclose(_floats(rows, "propagate"), expected, rtol=1e-12, atol=1e-15, err_msg=language)
        first = module.step(m0, EFFORT[0], params=VALUES)
        np.testing.assert_allclose(_floats(rows, "batch")[-1], first, rtol=1e-12, atol=1e-15, err_msg=language)
        if language == "c":
            np.testing.assert_allclose(_floats(rows, "step"), expected[1:], rtol=1e-12, atol=1e-15)


def test_the_table_step_style_gives_way_in_c_and_agrees_in_python_and_jax(tmp_path, monkeypatch):
    """C and C++ print an integrated closure straight-line even where the table step would be chosen (here for
    every size: c_table.TABLE_ABOVE = 0; a table step of the closed dm/dt printed the rate as the step, a wrong
    result, until this change); the Python and JAX table steps (RK4 over the table's rate; straight-line where
    the closure has derived moments) equal the straight-line numpy module."""
    from treeringc.backends.shared import c_table
    system, _, m0, expected = _harvest_reference(tmp_path / "straight")
    table = Options(central=True, step_style="table")
    monkeypatch.setattr(c_table, "TABLE_ABOVE", 0)
    numbers = [VALUES[p.name] for p in system.parameters]
    for language in ("c", "cpp"):
        if shutil.which("gcc" if language == "c" else "g++") is None:
            pytest.skip(f"no {language} compiler")
        content = "".join(f.content for f in render(system, language, options=table))
        assert ("_rate_(" if language == "c" else "rate<Scalar>(") in content, language
        rows = _run(_compile(tmp_path, system, language), numbers, m0, EFFORT)
        np.testing.assert_allclose(_floats(rows, "propagate"), expected, rtol=1e-12, atol=1e-15, err_msg=language)
    (tmp_path / "table").mkdir()

    def tabled(language):
        (generated,) = render(system, language, options=table)
        # a closure program (the normal closure's derived moments C_N[...], computed once per step) is printed
        # straight-line by the Python family (backends/shared/python_family.py): the table style gives way there
        has_table = "_table_sum" in generated.content or "_table_terms" in generated.content
        assert has_table == (not system.closure_program), language
        path = tmp_path / "table" / generated.name
        path.write_text(generated.content)
        return _import_file(path, f"tabled_{language}_{system.name}")

    np.testing.assert_allclose(tabled("python").propagate(m0, DRIVER_STEPS, EFFORT, params=VALUES), expected,
                               rtol=1e-13, atol=1e-16)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_table = tabled("jax")
    np.testing.assert_allclose(np.asarray(jax_table.propagate(m0, DRIVER_STEPS, EFFORT, params=VALUES)), expected,
                               rtol=1e-12, atol=1e-15)


@pytest.mark.slow      # reverse mode through the scan of RK4 steps: ~40 s of XLA compile on a loaded machine
def test_jax_gradients_match_central_differences(tmp_path):
    """d Var[x](20) through JAX's RK4 with respect to r, s, every input row and the start, against central
    differences of the same function."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    module = _module(harvested(), tmp_path, "jax")
    m0 = jnp.asarray(module.initial_moments(params=VALUES))
    effort = jnp.asarray(EFFORT[:20])

    @jax.jit     # traced once: the differences below reuse the compiled program
    def final_variance(r, s, u, start):
        return module.propagate(start, 20, u, params={"r": r, "s": s})[-1, 1]

    r, s = jnp.asarray(VALUES["r"]), jnp.asarray(VALUES["s"])     # arrays throughout: one trace
    gradient = jax.grad(final_variance, argnums=(0, 1, 2, 3))(r, s, effort, m0)
    h = 1e-6

    def difference(k, shift):
        args = [np.asarray(a, dtype=float) for a in (r, s, effort, m0)]
        up, down = list(args), list(args)
        up[k], down[k] = args[k] + shift, args[k] - shift
        up, down = [jnp.asarray(a) for a in up], [jnp.asarray(a) for a in down]
        return (float(final_variance(*up)) - float(final_variance(*down))) / (2 * h)

    for k in (0, 1):
        assert float(gradient[k]) == pytest.approx(difference(k, h), rel=1e-5, abs=1e-10), k
    for k, count in ((2, effort.size), (3, m0.size)):
        flat = np.asarray(gradient[k]).ravel()
        shape = np.shape(np.asarray([effort, m0][k - 2]))
        for j in range(count):
            unit = np.zeros(count)
            unit[j] = h
            assert flat[j] == pytest.approx(difference(k, unit.reshape(shape)), rel=1e-5, abs=1e-10), (k, j)
    assert abs(float(gradient[0])) > 1e-3 and np.any(np.asarray(gradient[2]) != 0)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_cpp_dual_numbers_differentiate_through_a_parameter(tmp_path):
    """C++ propagate on dual numbers seeded on s: d moments / d s over 100 steps against central differences of
    the double path."""
    system, module, m0, _ = _harvest_reference(tmp_path)
    seed = [p.name for p in system.parameters].index("s")
    binary = _compile(tmp_path, system, "cpp", seed=seed)
    numbers = [VALUES[p.name] for p in system.parameters]
    derivative = _floats(_run(binary, numbers, m0, EFFORT), "dpropagate")
    h = 1e-6
    up = _floats(_run(binary, [v + h * (k == seed) for k, v in enumerate(numbers)], m0, EFFORT), "propagate")
    down = _floats(_run(binary, [v - h * (k == seed) for k, v in enumerate(numbers)], m0, EFFORT), "propagate")
    central = (up - down) / (2 * h)
    scale = np.abs(central).max()
    assert scale > 1e-3
    np.testing.assert_allclose(derivative, central, atol=1e-6 * scale, rtol=1e-5)


CENTRAL_WRAPPER = {"c": """#include "logistic_rate_sde.h"
int wrap_central_band(const double *params, const double *m, const double *args, double *out)
{
    logistic_rate_sde_coeffs c;
    int code = logistic_rate_sde_prepare(params, &c);
    if (code) return code;
    logistic_rate_sde_constraint_central_moments_band(&c, m, args, out);
    return 0;
}
""", "cpp": """#include "logistic_rate_sde.hpp"
extern "C" int wrap_central_band(const double *params, const double *m, const double *args, double *out)
{
    logistic_rate_sde::coeffs<double> c;
    int code = logistic_rate_sde::prepare(params, &c);
    if (code) return code;
    logistic_rate_sde::constraint_central_moments_band(&c, m, args, out);
    return 0;
}
"""}


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
def test_constraint_functions_of_every_target_equal_python(numpy_module, tmp_path):
    """E[g], Var[g] and the order-2 bounds of both constraints, and band's four central moments, from C and C++
    (-Wall -Wextra -Werror -pedantic), JAX and CasADi, at three times of a trajectory under VALUES, to 1e-12."""
    import ctypes
    system = system_of(example(), CENTRAL)
    for generated in render(system, "c", options=CENTRAL) + render(system, "cpp", options=CENTRAL):
        (tmp_path / generated.name).write_text(generated.content)
    for language in ("c", "cpp"):
        wrapper = "".join(PARAMETRIC_WRAPPER[language].replace("pcar", "logistic_rate_sde").format(name=n)
                          for n in ("overshoot", "band"))
        (tmp_path / f"wrap.{language}").write_text(wrapper + CENTRAL_WRAPPER[language].split("\n", 1)[1])
    flags = ["-Wall", "-Wextra", "-Werror", "-pedantic"]
    libraries = {"c": _compile_shared(tmp_path, [tmp_path / "logistic_rate_sde.c", tmp_path / "wrap.c"], "gcc",
                                      ["-std=c99", *flags]),
                 "cpp": _compile_shared(tmp_path, [tmp_path / "wrap.cpp"], "g++", ["-std=c++17", *flags])}
    params = np.array([VALUES[name] for name in numpy_module.PARAMETERS])
    trajectory = numpy_module.propagate(numpy_module.initial_moments(params=VALUES), 30, params=VALUES)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = _module(example(), tmp_path / "jax", "jax")
    pytest.importorskip("casadi")
    casadi_module = _module(example(), tmp_path / "casadi", "casadi")
    doubles = ctypes.POINTER(ctypes.c_double)
    checked = 0
    for t in (1, 12, 30):
        m = np.ascontiguousarray(trajectory[t])
        for name, given in (("overshoot", CAP), ("band", BAND)):
            want = np.array(numpy_module.constraint_moments(m, name, params=VALUES, **given), dtype=float)
            bounds = [numpy_module.risk(m, name, method, params=VALUES, **given) for method in ORDER_TWO]
            args = np.array(list(given.values()))
            for language, library in libraries.items():      # PARAMETRIC_WRAPPER: E[g], Var[g], three bounds
                out = np.zeros(5)
                assert getattr(library, f"wrap_{name}")(params.ctypes.data_as(doubles), m.ctypes.data_as(doubles),
                                                        args.ctypes.data_as(doubles), out.ctypes.data_as(doubles)) == 0
                np.testing.assert_allclose(out, np.concatenate([want, bounds]), rtol=1e-12, atol=1e-15,
                                           err_msg=f"{language} {name}")
                checked += 1
            np.testing.assert_allclose(np.array(jax_module.constraint_moments(m, name, params=VALUES, **given),
                                                dtype=float), want, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(np.array([float(v) for v in casadi_module.constraint_moments(
                m, name, params=VALUES, **given)]), want, rtol=1e-12, atol=1e-15)
        want = np.array(numpy_module.constraint_central_moments(m, "band", params=VALUES, **BAND), dtype=float)
        args = np.array([BAND["target"], BAND["tol"]])
        for language, library in libraries.items():
            out = np.zeros(4)
            assert library.wrap_central_band(params.ctypes.data_as(doubles), m.ctypes.data_as(doubles),
                                             args.ctypes.data_as(doubles), out.ctypes.data_as(doubles)) == 0
            np.testing.assert_allclose(out, want, rtol=1e-12, atol=1e-15, err_msg=language)
    assert checked == 3 * 2 * 2


def test_verify_takes_parameters_and_constraints(tmp_path):
    """`treeringc verify --param --constraint` on the example: Monte Carlo of the SDE under the given values,
    the closure judged by relative errors, both constraints' E[g] and Var[g] by z-scores and their bounds."""
    from click.testing import CliRunner

    from treeringc.cli import main
    result = CliRunner().invoke(main, ["verify", str(EXAMPLE), "--steps", "10", "--samples", "20000",
                                       "--param", "r=1.3", "--param", "s=0.25", "--constraint", "overshoot:cap=1.5",
                                       "--constraint", "band:target=1.25,tol=0.01", "--central"])
    assert result.exit_code == 0, result.output
    assert "PASS: approximate closure" in result.output
    assert "constraint overshoot (cap=1.5)" in result.output and "constraint band (target=1.25, tol=0.01)" in \
        result.output


def test_the_parameters_are_read_not_refused():
    """The spec tests/test_closure_sde.py once expected refused (a parameter in the drift) compiles to the
    integrated closure with the parameter prepared."""
    text = (PLAIN.read_text().replace("x - x^2", "a*x - x^2")
            .replace("\nclosure:", "\nparameters: {a: 1}\nclosure:", 1))
    system = system_of(text, CENTRAL)
    assert system.integrator is not None and [p.name for p in system.parameters] == ["a"]
    assert system.closure.approximate


def test_the_basis_report_shows_the_parameters_in_the_closed_rows():
    """`treeringc basis` prints each d/dt row with its prepared coefficients as written (10*s^2, once printed
    as 1*s^2: the integer 10 lost its zero to a strip of trailing zeros, ir/parameters.py)."""
    from treeringc.tools.basis_report import as_text
    report = as_text(system_of(example(), CENTRAL))
    assert "d/dt mean(x) = -mean(x)*mean(x) - C[x^2] + r*mean(x)" in report
    assert "d/dt C[x^5] = -10*mean(x)*C[x^5] + 5*C[x^2]*C[x^4] - 5*C[x^6] + 10*s^2*mean(x)*mean(x)*C[x^3]" in report
    assert " 1*s^2" not in report and "(1*s^2" not in report
    assert "run-time coefficients (computed once per call from the parameters)" in report


def test_raw_coordinates_are_refused_at_the_closure():
    with pytest.raises(SpecError, match="an approximate closure works in central coordinates") as caught:
        system_of(example(), Options(central=False))
    line = next(k for k, text in enumerate(example().splitlines(), start=1) if text.startswith("closure:"))
    assert caught.value.location.line == line


def test_a_positive_closure_refuses_a_drift_at_zero_that_reads_a_parameter():
    """gamma needs the paths to stay positive: a drift whose value at x = 0 is a parameter (of unknown sign at
    compile time) is refused at the drift (tests/error_catalog.py closure-sde-parameter-at-zero)."""
    text = example().replace("method: normal", "method: gamma").replace("drift: r*x - x^2", "drift: r*x - x^2 + s")
    with pytest.raises(SpecError, match="the drift of state 'x' at x = 0 is s, not a number >= 0"):
        system_of(text, CENTRAL)
