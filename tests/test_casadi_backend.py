"""The CasADi target (`--lang casadi`) against the numpy module (itself checked against Monte Carlo and closed
forms elsewhere): 100 steps of raw and central coordinates, with and without run-time parameters and
constraints, through numbers (DM), SX and MX; Jacobians from CasADi's algorithmic differentiation against
JAX's gradients and central finite differences of the numpy module; the C that Function.generate writes,
compiled with gcc and run through casadi.external; the errors for wrong shapes, an unknown risk method and a
spec the target cannot express; a small chance-constrained solve under casadi.Opti with IPOPT.

Agreement is relative to each moment's scale over the compared steps (as in test_jax_backend.py)."""
from __future__ import annotations

import ast
import re
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

import c_harness
from conftest import ROOT, import_generated, system_of
from parametric_specs import CAR as PCAR
from treeringc import render
from treeringc.cli import main
from treeringc.errors import SpecError
from treeringc.pipeline import Options

ca = pytest.importorskip("casadi")   # CI installs the casadi extra: there this never skips

STEPS = 100
TOL = 1e-12
FD_TOL = 1e-6
CAR = ROOT / "examples" / "jax_trajopt" / "car.yaml"
DUBINS = ROOT / "specs" / "dubins.yaml"
DISCS = ROOT / "examples" / "dr_rrt" / "car_discs.yaml"
CURVATURE = ROOT / "specs" / "unicycle_curvature.yaml"
# (spec, central) of the comparisons: no inputs (dubins), inputs (car), parameters (pcar), constraints (discs),
# run-time coefficients computed from the inputs each step (curvature: dt*v*kappa inside cos/sin)
CASES = {"dubins-raw": (DUBINS, False), "dubins-central": (DUBINS, True), "car-raw": (CAR, False),
         "car-central": (CAR, True), "pcar-raw": (PCAR, False), "pcar-central": (PCAR, True),
         "discs-raw": (DISCS, False), "curvature-raw": (CURVATURE, False), "curvature-central": (CURVATURE, True)}
_modules: dict = {}


def modules(case, tmp_path_factory):
    """(casadi module, numpy module, system) of a case, made once per session."""
    if case not in _modules:
        spec, central = CASES[case]
        system = system_of(spec, Options(central=central))
        directory = tmp_path_factory.mktemp(f"casadi_{case}")
        _modules[case] = (import_generated(system, directory, "casadi"), import_generated(system, directory), system)
    return _modules[case]


def inputs_of(system, steps, seed=0):
    rng = np.random.default_rng(seed)
    return 0.4 * rng.standard_normal((steps, len(system.inputs)))


def close(actual, expected, tol=TOL):
    """Relative to each column's (moment's) scale over the rows compared."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = np.maximum(np.max(np.abs(expected), axis=0), 1e-300)
    np.testing.assert_array_less(np.abs(actual - expected) / scale, tol)


@pytest.mark.parametrize("case", sorted(CASES))
def test_propagate_equals_the_numpy_module_over_100_steps(case, tmp_path_factory):
    cm, nm, system = modules(case, tmp_path_factory)
    assert cm.COORDINATES == ("central" if CASES[case][1] else "raw")
    assert (cm.MOMENTS, cm.STATES, cm.INPUTS, cm.INDEX) == (nm.MOMENTS, nm.STATES, nm.INPUTS, nm.INDEX)
    u = inputs_of(system, STEPS)
    start = nm.initial_moments()
    np.testing.assert_array_equal(np.asarray(cm.initial_moments()).ravel(), start)
    expected = nm.propagate(start, steps=STEPS, inputs=u if system.inputs else None)
    trajectory = cm.propagate(start, steps=STEPS, inputs=u.T if system.inputs else None)
    assert isinstance(trajectory, ca.DM) and trajectory.shape == (system.n_moments, STEPS + 1)
    close(np.asarray(trajectory).T, expected)
    # one step of each kind of argument: numbers, SX (an expression, evaluated), MX (a call, evaluated)
    t = STEPS // 2
    u_t = u[t] if system.inputs else None
    close(np.asarray(cm.step(expected[t], u_t)).T, nm.step(expected[t], u_t)[None])
    for symbol in (ca.SX, ca.MX):
        m = symbol.sym("m", system.n_moments)
        value = ca.Function("f", [m], [cm.step(m, u_t)])(expected[t])
        close(np.asarray(value).T, nm.step(expected[t], u_t)[None])


@pytest.mark.parametrize("case", ["car-raw", "car-central", "discs-raw", "pcar-central"])
def test_outputs_equal_the_numpy_module(case, tmp_path_factory):
    cm, nm, system = modules(case, tmp_path_factory)
    u = inputs_of(system, 30, seed=1)
    trajectory = nm.propagate(nm.initial_moments(), inputs=u)
    m = trajectory[-1]
    if system.mean_vars:
        close(np.asarray(cm.mean(m)).T, nm.mean(m)[None])
    if system.covariance_vars:
        close(np.asarray(cm.covariance(m)), nm.covariance(m))
        a, b = np.array([0.3, 1.0]), -0.2 - float(nm.mean(m)[1])
        for violation in (">", "<="):
            np.testing.assert_allclose(float(cm.halfspace_risk(m, a, b, violation=violation)),
                                       nm.halfspace_risk(m, a, b, violation=violation), rtol=1e-12, atol=1e-15)
    if system.central:
        close(np.asarray(cm.to_raw(m)).T, nm.to_raw(m)[None])
        close(np.asarray(cm.from_raw(nm.to_raw(m))).T, nm.from_raw(nm.to_raw(m))[None])
    for name in getattr(nm, "CONSTRAINTS", ()):
        args = {"ox": float(nm.mean(m)[0]) + 0.3, "oy": float(nm.mean(m)[1]) - 0.2, "r": 0.2}
        expected = nm.constraint_moments(m, name, **args)
        np.testing.assert_allclose([float(v) for v in cm.constraint_moments(m, name, **args)], expected, rtol=1e-12)
        for method in nm.RISK_METHODS:
            np.testing.assert_allclose(float(cm.risk(m, name, method, **args)), nm.risk(m, name, method, **args),
                                       rtol=1e-12, atol=1e-15)
        risks = [nm.risk(row, name, **args) for row in trajectory]
        assert float(cm.boole_bound(ca.DM(risks))) == pytest.approx(float(nm.boole_bound(np.array(risks))), rel=1e-14)


@pytest.mark.parametrize("case", ["car-raw", "car-central", "discs-raw"])
def test_normal_starts_equal_the_numpy_module(case, tmp_path_factory):
    cm, nm, system = modules(case, tmp_path_factory)
    mean = np.array([0.5, -0.2, 1.1, 0.3])
    cov = np.array([[4e-4, 1e-4, 0, 2e-5], [1e-4, 3e-4, 0, 1e-5], [0, 0, 1e-4, 0], [2e-5, 1e-5, 0, 1e-4]])
    if "car_discs" not in str(CASES[case][0]):
        cov[:, 3] = cov[3, :] = 0     # car.yaml's states are independent at t = 0
        cov[3, 3] = 1e-4
        cov[0, 1] = cov[1, 0] = 0
        np.testing.assert_array_equal(np.asarray(cm.initial_moments(x=0.5, v=1.2)).ravel(),
                                      nm.initial_moments(x=0.5, v=1.2))
    else:
        cov[:, 2] = cov[2, :] = 0    # v is independent of the pose
        cov[2, 2] = 1e-4
    np.testing.assert_allclose(np.asarray(cm.initial_moments_gaussian(mean, cov)).ravel(),
                               nm.initial_moments_gaussian(mean, cov), rtol=1e-13, atol=1e-16)
    # symbolic: the start is an expression in the mean (an estimator's output inside an MPC problem)
    symbol = ca.SX.sym("mean", 4)
    start = ca.Function("start", [symbol], [cm.initial_moments_gaussian(symbol, cov)])
    np.testing.assert_allclose(np.asarray(start(mean)).ravel(), nm.initial_moments_gaussian(mean, cov),
                               rtol=1e-13, atol=1e-16)
    with pytest.raises(ValueError, match="negative variance"):
        cm.initial_moments_gaussian(mean, -cov)


@pytest.mark.parametrize("case", ["pcar-raw", "pcar-central"])
def test_parameters_as_numbers_mappings_and_symbols(case, tmp_path_factory):
    cm, nm, system = modules(case, tmp_path_factory)
    params = dict(nm.DEFAULT_PARAMETERS, dt=0.13, sigma_th=0.08, v_max=1.5, phi=-0.02)
    u = inputs_of(system, STEPS, seed=2)
    start = nm.initial_moments(params=params)
    close(np.asarray(cm.initial_moments(params=params)).T, start[None])
    expected = nm.propagate(start, inputs=u, params=params)
    column = [params[name] for name in cm.PARAMETERS]
    for p in (params, column, cm.parameter_vector(params)):
        close(np.asarray(cm.propagate(start, inputs=u.T, p=p)).T, expected)
    # p symbolic: the trajectory as a Function of the parameters, and its Jacobian against finite differences
    p = ca.SX.sym("p", cm.N_PARAMETERS)
    final = cm.propagate(cm.initial_moments(params=p), inputs=u[:20].T, p=p)[:, -1]
    function = ca.Function("final", [p], [final, ca.jacobian(final, p)])
    value, jacobian = function(column)
    close(np.asarray(value).T, nm.propagate(start, inputs=u[:20], params=params)[-1:])
    for i, name in enumerate(cm.PARAMETERS):
        h = 1e-6 * max(1.0, abs(params[name]))
        up, down = dict(params, **{name: params[name] + h}), dict(params, **{name: params[name] - h})
        fd = (nm.propagate(nm.initial_moments(params=up), inputs=u[:20], params=up)[-1]
              - nm.propagate(nm.initial_moments(params=down), inputs=u[:20], params=down)[-1]) / (2 * h)
        np.testing.assert_allclose(np.asarray(jacobian)[:, i], fd, rtol=FD_TOL, atol=FD_TOL)
    with pytest.raises(ValueError, match="sigma_v"):
        cm.step(start, u[0], dict(params, sigma_v=float("nan")))


def _wall_risk(module, trajectory_columns):
    return sum(module.halfspace_risk(trajectory_columns[:, t], [0.0, 1.0], -1.2) for t in range(1, 21))


def _numpy_objective(nm, m0, u):
    """The example's objective: the Boole sum of the wall's Cantelli bounds, plus the final covariance trace."""
    trajectory = nm.propagate(m0, inputs=u)
    return np.sum(nm.halfspace_risk(trajectory[1:], np.array([0.0, 1.0]), -1.2)) + np.trace(nm.covariance(trajectory[-1]))


def _casadi_gradient(cm, m0, u0):
    u = ca.MX.sym("u", 2, 20)
    trajectory = cm.propagate(m0, inputs=u)
    objective = _wall_risk(cm, trajectory) + ca.trace(cm.covariance(trajectory[:, -1]))
    value, gradient = ca.Function("objective", [u], [objective, ca.gradient(objective, u)])(u0.T)
    return float(value), np.asarray(gradient).T


def test_jacobians_equal_finite_differences(tmp_path_factory):
    cm, nm, system = modules("car-raw", tmp_path_factory)
    u0 = inputs_of(system, 20, seed=3) * 0.5
    m0 = nm.initial_moments()
    value, gradient = _casadi_gradient(cm, m0, u0)
    assert value == pytest.approx(_numpy_objective(nm, m0, u0), rel=1e-12)
    fd = np.zeros_like(u0)
    for index in np.ndindex(*u0.shape):
        h = 1e-6
        up, down = u0.copy(), u0.copy()
        up[index] += h
        down[index] -= h
        fd[index] = (_numpy_objective(nm, m0, up) - _numpy_objective(nm, m0, down)) / (2 * h)
    np.testing.assert_allclose(gradient, fd, rtol=FD_TOL, atol=FD_TOL * np.max(np.abs(fd)))
    # the Jacobian of one step in the moments and the inputs, column by column
    m, u = ca.SX.sym("m", system.n_moments), ca.SX.sym("u", 2)
    step = cm.step(m, u)
    jacobian_m, jacobian_u = ca.Function("J", [m, u], [ca.jacobian(step, m), ca.jacobian(step, u)])(m0, u0[0])
    h = 1e-6
    for j in range(2):
        e = h * np.eye(2)[j]
        fd = (nm.step(m0, u0[0] + e) - nm.step(m0, u0[0] - e)) / (2 * h)
        np.testing.assert_allclose(np.asarray(jacobian_u)[:, j], fd, rtol=FD_TOL, atol=FD_TOL)
    # the step is at most quadratic in the moments, so a central difference along any direction is its
    # Jacobian times the direction, to rounding
    direction = np.random.default_rng(5).standard_normal(system.n_moments)
    fd = (nm.step(m0 + h * direction, u0[0]) - nm.step(m0 - h * direction, u0[0])) / (2 * h)
    np.testing.assert_allclose(np.asarray(jacobian_m) @ direction, fd, rtol=1e-8, atol=1e-9)


@pytest.mark.slow   # JAX traces and compiles the gradient: tens of seconds on a loaded machine
def test_jacobians_equal_jax_gradients(tmp_path_factory):
    cm, nm, system = modules("car-raw", tmp_path_factory)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jm = import_generated(system, tmp_path_factory.mktemp("casadi_jax"), "jax")
    u0 = inputs_of(system, 20, seed=3) * 0.5
    m0 = nm.initial_moments()

    def jax_objective(u):
        trajectory = jm.propagate(m0, inputs=u)
        return (jax.numpy.sum(jm.halfspace_risk(trajectory[1:], jax.numpy.array([0.0, 1.0]), -1.2))
                + jax.numpy.trace(jm.covariance(trajectory[-1])))

    _, gradient = _casadi_gradient(cm, m0, u0)
    np.testing.assert_allclose(gradient, np.asarray(jax.jit(jax.grad(jax_objective))(u0)), rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("case", ["car-raw", "pcar-central"])
def test_generated_c_of_function_generate_equals_the_module(case, tmp_path_factory):
    """Function.generate's C, built as a shared library with the flags issue 27 states (gcc -std=c99 -Wall
    -Werror) and called through casadi.external, gives the module's step and trajectory. Under -Wextra
    -pedantic its only warnings are unused parameters of CasADi's own calling convention (iw, w, mem: the
    work arrays and memory every generated function takes), so -Wextra needs -Wno-unused-parameter."""
    cm, nm, system = modules(case, tmp_path_factory)
    directory = tmp_path_factory.mktemp(f"casadi_c_{case}")
    source = f"{system.name}_generated.c"
    generator = ca.CodeGenerator(source, {"with_header": True})
    generator.add(cm.step_function())
    generator.add(cm.propagate_function(20))
    generator.generate(str(directory) + "/")
    library = directory / f"lib{system.name}_generated.so"
    c_harness.compile_cached(["gcc", "-std=c99", "-Wall", "-Werror", "-O2", "-fPIC", "-shared",
                              str(directory / source), "-o", str(library), "-lm"])
    strict = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-fsyntax-only",
                             str(directory / source)], capture_output=True, text=True, check=True).stderr
    warnings = re.findall(r"warning: unused parameter .(\w+). \[-Wunused-parameter\]", strict)
    assert strict.count("warning:") == len(warnings) and set(warnings) <= {"arg", "res", "iw", "w", "mem"}, strict
    u = inputs_of(system, 20, seed=4)
    p = cm.parameter_vector()
    start = cm.initial_moments()
    step = ca.external(f"{system.name}_step", str(library))
    propagate = ca.external(f"{system.name}_propagate", str(library))
    np.testing.assert_array_equal(np.asarray(step(start, u[0], p)), np.asarray(cm.step(start, u[0], p)))
    close(np.asarray(propagate(start, u.T, p)).T, np.asarray(cm.propagate(start, inputs=u.T, p=p)).T, 1e-14)
    close(np.asarray(propagate(start, u.T, p)).T, nm.propagate(np.asarray(start).ravel(), inputs=u))


def test_the_printer_spells_every_function_casadi_evaluates():
    """Each function a run-time program or a step coefficient may call, printed for CasADi and evaluated on SX,
    equals SymPy's value (sinc at 0 included, where sin(x)/x is 0/0)."""
    import sympy
    from sympy.codegen.cfunctions import expm1, log1p

    from treeringc.backends.casadi.printer import CasadiPrinter

    x, y = sympy.symbols("u0 u1", real=True)
    expressions = [sympy.exp(x), expm1(x), log1p(x), sympy.log(x), sympy.cos(x), sympy.sin(x), sympy.atan(x),
                   sympy.sinc(x), sympy.Abs(x - 1), sympy.tan(x), sympy.atan2(x, y), sympy.Min(x, y, 0.3),
                   sympy.Max(x, y), sympy.tanh(x), x ** sympy.Rational(3, 2), x ** -2, sympy.sqrt(x),
                   sympy.Piecewise((x, x > 0.5), (y, True)), sympy.pi * x]
    u0, u1 = ca.SX.sym("u0"), ca.SX.sym("u1")
    for expression in expressions:
        text = CasadiPrinter().doprint(expression)
        function = ca.Function("f", [u0, u1], [eval(text, {"ca": ca, "u0": u0, "u1": u1})])  # noqa: S307 - our own text
        for a, b in ((0.7, -0.4), (0.2, 1.3)):
            assert float(function(a, b)) == pytest.approx(float(expression.subs({x: a, y: b})), rel=1e-14), text
    sinc = CasadiPrinter().doprint(sympy.sinc(x))
    assert float(ca.Function("s", [u0], [eval(sinc, {"ca": ca, "u0": u0})])(0.0)) == 1.0  # noqa: S307


def test_the_module_imports_casadi_only_and_renders_reproducibly(tmp_path_factory):
    system = modules("pcar-central", tmp_path_factory)[2]
    (first,), (second,) = render(system, "casadi"), render(system, "casadi")
    assert first.name == "pcar_casadi.py" and first.content == second.content
    imported = {alias.name.split(".")[0] for node in ast.walk(ast.parse(first.content))
                if isinstance(node, (ast.Import, ast.ImportFrom))
                for alias in (node.names if isinstance(node, ast.Import) else [ast.alias(node.module)])}
    assert imported == {"casadi", "functools", "math", "operator", "typing"}


@pytest.mark.parametrize("call, message", [
    (lambda cm: cm.step(np.zeros(19), [0.0, 0.0]), r"m must have shape \(20, 1\)"),
    (lambda cm: cm.step(np.zeros((1, 20)), [0.0, 0.0]), r"m must have shape \(20, 1\).*got \(1, 20\)"),
    (lambda cm: cm.step(np.zeros(20), [0.0, 0.0, 0.0]), r"u must have shape \(2, 1\)"),
    (lambda cm: cm.step(np.zeros(20)), r"pass u of shape \(2, 1\)"),
    (lambda cm: cm.step(ca.SX.sym("m", 21), [0.0, 0.0]), r"m must have shape \(20, 1\).*got \(21, 1\)"),
    (lambda cm: cm.step("moments", [0.0, 0.0]), r"m must be a CasADi matrix .* not str"),
    (lambda cm: cm.step(np.zeros(20), [0.0, 0.0], [1.0]), "this system has no parameters"),
    (lambda cm: cm.propagate(np.zeros(20), inputs=np.zeros((20, 2))), r"inputs must have shape \(2, steps\)"),
    (lambda cm: cm.propagate(np.zeros(20), steps=3, inputs=np.zeros((2, 4))), r"inputs must have shape \(2, 3\)"),
    (lambda cm: cm.halfspace_risk(np.zeros(20), [1.0, 0.0, 0.0], 0.0), r"a must have shape \(2, 1\)"),
    (lambda cm: cm.initial_moments_gaussian(np.zeros(3), np.eye(4)), r"mean must have shape \(4, 1\)"),
    (lambda cm: cm.initial_moments_gaussian(np.zeros(4), np.eye(3)), r"cov must have shape \(4, 4\)"),
])
def test_wrong_shapes_are_errors_naming_the_argument(call, message, tmp_path_factory):
    cm = modules("car-raw", tmp_path_factory)[0]
    with pytest.raises(ValueError, match=message):
        call(cm)


def test_parameter_and_risk_errors(tmp_path_factory):
    pcar = modules("pcar-raw", tmp_path_factory)[0]
    m = pcar.initial_moments()
    with pytest.raises(ValueError, match=r"p must have shape \(5, 1\)"):
        pcar.step(m, [0.0], [0.1, 0.2])
    with pytest.raises(ValueError, match=r"unknown parameters \['speed'\]"):
        pcar.step(m, [0.0], dict(pcar.DEFAULT_PARAMETERS, speed=1.0))
    discs = modules("discs-raw", tmp_path_factory)[0]
    m = discs.initial_moments()
    with pytest.raises(ValueError, match="unknown risk method 'chebyshev'"):
        discs.risk(m, "disc", "chebyshev", ox=1.0, oy=1.0, r=0.1)
    with pytest.raises(ValueError, match="unknown risk method"):
        discs.risk_bound(-1.0, 0.1, "markov")
    with pytest.raises(ValueError, match="missing"):
        discs.risk(m, "disc", ox=1.0, oy=1.0)
    with pytest.raises(ValueError, match="unknown constraint"):
        discs.risk(m, "wall", ox=1.0)


@pytest.mark.parametrize("central", [False, True])
def test_the_moment_ode_of_a_continuous_time_spec(central, tmp_path):
    """specs/car_sde.yaml (discretise: exact, the exponential taken at compile time): `step` and, in raw
    coordinates, `rhs` equal the numpy module's, and zero steps give the start back."""
    system = system_of(ROOT / "specs" / "car_sde.yaml", Options(central=central))
    cm, nm = import_generated(system, tmp_path, "casadi"), import_generated(system, tmp_path)
    assert cm.DT == nm.DT
    assert not system.inputs
    m = nm.propagate(nm.initial_moments(), steps=10)[-1]
    if system.rhs is not None:     # central coordinates compose the flow at compile time: no ODE to expose
        close(np.asarray(cm.rhs(m)).T, nm.rhs(m)[None])
    assert hasattr(cm, "rhs") == hasattr(nm, "rhs") == (system.rhs is not None)
    close(np.asarray(cm.step(m)).T, nm.step(m)[None])
    np.testing.assert_array_equal(np.asarray(cm.propagate(m, steps=0)).ravel(), m)
    with pytest.raises(ValueError, match="this system has no inputs"):
        cm.step(m, [0.5])


RUNTIME_EXPONENTIAL = """treeringc: 1
name: unicycle
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
inputs: [u_v, u_w]
states:
  x: {drift: u_v*cos(theta)}
  y: {drift: u_v*sin(theta), diffusion: {W: 0.05}}
  theta: {drift: u_w + 0.1, diffusion: {W: 0.3}}
initial:
  x: 0
  y: 0
  theta: {dist: normal, mean: 0.2, std: 0.1}
moments: [x, y]
"""


def test_a_spec_the_target_cannot_express_is_refused_at_compile_time(tmp_path):
    system = system_of(RUNTIME_EXPONENTIAL, Options(central=False))
    with pytest.raises(SpecError, match="--lang casadi cannot express .* matrix exponential taken at run time"):
        render(system, "casadi")
    spec = tmp_path / "unicycle.yaml"
    spec.write_text(RUNTIME_EXPONENTIAL)
    result = CliRunner().invoke(main, ["compile", "--raw", "--lang", "casadi", str(spec), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    # at the `discretise: exact` that asks for the run-time exponential (line 3, column 47)
    assert "unicycle.yaml:3:47: error: --lang casadi cannot express" in result.output
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_chance_constrained_solve_under_opti_and_ipopt(tmp_path_factory):
    """Ten steps of the car towards (2, 1) below the wall y = 1.1: IPOPT meets the Boole-Cantelli bound (an
    inequality, not a penalty) to 1e-8, and the bound re-evaluated by the numpy module is the same."""
    cm, nm, system = modules("car-raw", tmp_path_factory)
    opti = ca.Opti()
    u = opti.variable(2, 10)
    trajectory = cm.propagate(cm.initial_moments(), inputs=u)
    bound = sum(cm.halfspace_risk(trajectory[:, t], [0.0, 1.0], -1.1) for t in range(1, 11))
    opti.minimize(ca.sumsqr(cm.mean(trajectory[:, -1]) - ca.DM([2.0, 1.0])) + 0.02 * ca.sumsqr(u) / 20)
    opti.subject_to(bound <= 0.05)
    opti.subject_to(opti.bounded(-3, ca.vec(u), 3))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    solution = opti.solve()
    plan = np.asarray(solution.value(u)).T
    moments = nm.propagate(nm.initial_moments(), inputs=plan)
    risk = float(np.sum(nm.halfspace_risk(moments[1:], np.array([0.0, 1.0]), -1.1)))
    assert risk <= 0.05 + 1e-8
    assert risk == pytest.approx(solution.value(bound), rel=1e-10)
    assert risk > 0.04     # the wall is active: without it the car would reach the goal
