"""The JAX target (`--lang jax`) against the numpy module, itself checked against Monte Carlo and closed forms
elsewhere: every spec in specs/ and the backend test specs of tests/data, 100 steps, single and batched
(leading batch axes and jax.vmap), eagerly and under jax.jit, in float64 (jax_enable_x64). Gradients of a
covariance trace and of a Cantelli risk bound with respect to the inputs, the start moments and a point start
are checked against central finite differences of the numpy module. float32 runs in a subprocess (x64 is
process-wide) and its measured precision is what docs/jax.md states.

Agreement is relative to each moment's scale over the compared rows (as in test_c_backends.py)."""
from __future__ import annotations

import ast
import os
import py_compile
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, SPECS, import_generated, system_of
from treeringc import render
from treeringc.pipeline import Options

jax = pytest.importorskip("jax")   # CI installs the jax extra (.ci/run): there this never skips
jax.config.update("jax_enable_x64", True)
jnp = jax.numpy

DATA = Path(__file__).resolve().parent / "data"
# every spec that ships (specs/, examples/: parametric ones at their defaults here, test_jax_features.py varies
# them) and the backend test specs
SPEC_PATHS = (list(SPECS) + sorted(ROOT.glob("examples/*/*.yaml"))
              + [DATA / "unicycle_inputs.yaml", DATA / "edge_constant_updates.yaml"])
STEPS = 100
BATCH = 7
TOL = 1e-12
FD_TOL = 1e-6


def assert_close(actual, expected, tol, what):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = np.max(np.abs(expected.reshape(-1, expected.shape[-1])), axis=0) if expected.ndim else abs(expected)
    bad = np.abs(actual - expected) > tol * np.maximum(scale, np.finfo(float).tiny)
    assert not bad.any(), f"{what}: {bad.sum()} values differ by more than {tol:g} relative"


class Case:
    """One spec: its numpy and JAX modules and a random problem (start, inputs, batch)."""

    def __init__(self, path: Path, directory: Path):
        self.path = path
        self.system = system_of(path)
        self.numpy = import_generated(self.system, directory / "numpy")
        self.jax = import_generated(self.system, directory / "jax", "jax")
        rng = np.random.default_rng(20261215)
        self.n_inputs = len(self.system.inputs)
        x0 = rng.uniform(-1.0, 1.0, len(self.system.declared_states))
        self.point = {name: float(v) for name, v in zip(self.system.declared_states, x0)}
        self.lawless = {s.name: self.point[s.name] for s in self.system.initial_states
                        if s.law_values is None and s.needed}
        self.m0 = self.numpy.initial_moments(**self.lawless)
        self.u = rng.uniform(-1.0, 1.0, (STEPS, self.n_inputs)) if self.n_inputs else None
        self.batch_m0 = np.stack([self.numpy.initial_moments(**{**self.point, **{
            name: v + 0.1 * k for name, v in self.point.items()}}) for k in range(BATCH)])
        self.batch_u = rng.uniform(-1.0, 1.0, (STEPS, BATCH, self.n_inputs)) if self.n_inputs else None

    def propagate(self, module, m0, u):
        return module.propagate(m0, STEPS, u)


@pytest.fixture(scope="module", params=SPEC_PATHS,
                ids=lambda p: p.stem if p.parent.name in ("specs", "data") else f"{p.parent.name}_{p.stem}")
def case(request, tmp_path_factory) -> Case:
    directory = tmp_path_factory.mktemp(f"jax_{request.param.stem}")
    (directory / "numpy").mkdir()
    (directory / "jax").mkdir()
    return Case(request.param, directory)


# --- values --------------------------------------------------------------------------------------------------
def test_constants_are_the_numpy_modules(case):
    for name in ("COORDINATES", "STATES", "INPUTS", "DECLARED_STATES", "MOMENTS", "INDEX", "DISTURBANCE_MOMENTS",
                 "MEAN_VARIABLES", "COVARIANCE_VARIABLES", "PARAMETERS", "DEFAULT_PARAMETERS", "CONSTRAINTS",
                 "CONSTRAINT_ARGS", "DT"):
        assert getattr(case.jax, name, None) == getattr(case.numpy, name, None), name


def test_initial_moments_match(case):
    assert_close(case.jax.initial_moments(**case.lawless), case.m0, TOL, "initial_moments (laws)")
    assert_close(case.jax.initial_moments(**case.point), case.numpy.initial_moments(**case.point), TOL,
                 "initial_moments (point)")
    batched = {name: np.linspace(v, v + 1, BATCH) for name, v in case.point.items()}
    assert_close(case.jax.initial_moments(**batched), case.numpy.initial_moments(**batched), TOL,
                 "initial_moments (batched point)")


def test_propagate_and_step_match_over_100_steps(case):
    expected = case.propagate(case.numpy, case.m0, case.u)
    trajectory = case.propagate(case.jax, case.m0, case.u)
    assert trajectory.dtype == jnp.float64
    assert_close(trajectory, expected, TOL, "propagate")
    m, chained = jnp.asarray(case.m0), []
    for t in range(STEPS):
        m = case.jax.step(m, case.u[t]) if case.n_inputs else case.jax.step(m)
        chained.append(m)
    assert_close(np.stack(chained), expected[1:], TOL, "chained step")


def test_leading_batch_axes_match(case):
    expected = case.propagate(case.numpy, case.batch_m0, case.batch_u)
    assert expected.shape == (STEPS + 1, BATCH, case.system.n_moments)
    assert_close(case.propagate(case.jax, case.batch_m0, case.batch_u), expected, TOL, "batched propagate")
    rows = expected[STEPS // 2]
    step_args = (rows, case.batch_u[0]) if case.n_inputs else (rows,)
    assert_close(case.jax.step(*step_args), case.numpy.step(*step_args), TOL, "batched step")
    if case.n_inputs:   # one start, a batch of input sequences: the start broadcasts
        assert_close(case.jax.propagate(case.m0, inputs=case.batch_u),
                     case.numpy.propagate(case.m0, inputs=case.batch_u), TOL, "broadcast start")


def test_vmap_matches_the_batch(case):
    expected = case.propagate(case.numpy, case.batch_m0, case.batch_u)
    if case.n_inputs:
        mapped = jax.vmap(lambda m, u: case.jax.propagate(m, inputs=u), in_axes=(0, 1), out_axes=1)
        result = mapped(case.batch_m0, case.batch_u)
    else:
        result = jax.vmap(lambda m: case.jax.propagate(m, STEPS), out_axes=1)(case.batch_m0)
    assert_close(result, expected, TOL, "vmap propagate")


def test_outputs_match_eagerly_and_under_jit(case):
    for name in ("mean", "covariance", "halfspace_risk", "initial_moments_gaussian", "rhs", "to_raw", "from_raw",
                 "constraint_moments", "risk", "risk_bound", "boole_bound"):
        assert hasattr(case.jax, name) == hasattr(case.numpy, name), name
    if not case.system.covariance_vars:
        return   # nothing more to compare: the spec declares no outputs
    n = len(case.system.covariance_vars)
    a, b = np.linspace(1.0, -0.5, n), 0.7

    def outputs(module, trajectory):
        return (module.mean(trajectory), module.covariance(trajectory), module.halfspace_risk(trajectory, a, b))

    # on the same trajectory (the propagated ones agree to ~1e-15 of each moment's scale, above; a raw
    # covariance cancels digits of E[x^2], which a risk near its boundary amplifies past 1e-12)
    trajectory = case.propagate(case.numpy, case.batch_m0, case.batch_u)
    expected = outputs(case.numpy, trajectory)
    for label, function in (("eager", outputs), ("jit", jax.jit(outputs, static_argnums=0))):
        for name, got, want in zip(("mean", "covariance", "halfspace_risk"), function(case.jax, trajectory),
                                   expected):
            assert_close(got, want, TOL, f"{label} {name}")
    propagated = outputs(case.jax, case.propagate(case.jax, case.batch_m0, case.batch_u))
    # run-time coefficients (cos(v*tan(delta)/L)) come from XLA's transcendental functions in JAX and libm's in
    # numpy, one ulp apart at times; the raw covariance of the bicycle (E[x^2] ~ 100, Var[x] ~ 0.02) cancels
    # four digits of that
    tol = 1e-9 if case.system.computed_atoms else TOL
    assert_close(propagated[1], expected[1], tol, "covariance of the JAX trajectory")


# --- gradients against central finite differences of the numpy module ----------------------------------------
# The points x + s h d at which a central difference along d evaluates the function.
_DIFFERENCE_STEPS = (0.5, -0.5, 1.0, -1.0)


def _central_difference(function, x, direction, h):
    return _richardson([function(x + (s * h) * direction) for s in _DIFFERENCE_STEPS], h)


def _richardson(values, h):
    """Central differences at h and h/2 (from the values at _DIFFERENCE_STEPS) combined by Richardson
    extrapolation: truncation error O(h^4)."""
    plus_half, minus_half, plus, minus = values
    return (4 * ((plus_half - minus_half) / (2 * (h / 2))) - (plus - minus) / (2 * h)) / 3


def _check_gradient(gradient, numpy_loss, x, rng, what, h=1e-5, batched=False):
    """A gradient at x against central differences of numpy_loss: along every coordinate of a small x (at most
    8) and along three random directions, relative to the gradient's largest component. batched: numpy_loss
    takes a stack of points (k,) + x.shape and returns their k losses, so that all the differences' points
    are one batched numpy call (a slow step, such as the run-time exponential's many substeps, costs about
    the same for 44 trajectories as for one)."""
    gradient = np.asarray(gradient)
    assert np.all(np.isfinite(gradient)) and np.any(gradient != 0), f"{what}: gradient {gradient}"
    scale = np.max(np.abs(gradient))
    directions = [d for d in np.eye(x.size).reshape((x.size,) + x.shape)][:8]
    directions += [rng.normal(size=x.shape) for _ in range(3)]
    if batched:
        points = np.stack([x + (s * h) * direction for direction in directions for s in _DIFFERENCE_STEPS])
        values = np.asarray(numpy_loss(points)).reshape(len(directions), len(_DIFFERENCE_STEPS))
        expectations = [_richardson(row, h) for row in values]
    else:
        expectations = [_central_difference(numpy_loss, x, direction, h) for direction in directions]
    for direction, expected in zip(directions, expectations):
        got = float(np.sum(gradient * direction))
        tolerance = FD_TOL * scale * np.sqrt(np.sum(direction ** 2))
        assert abs(got - expected) <= tolerance, f"{what}: {got!r} vs finite difference {expected!r}"


def _losses(case, a, b):
    """Final covariance trace and the Boole sum of per-step Cantelli risk bounds, for numpy or JAX."""
    def trace(module, m0, u):
        return module.covariance(module.propagate(m0, STEPS, u)[-1]).trace(axis1=-2, axis2=-1)

    def risk(module, m0, u):
        return module.halfspace_risk(module.propagate(m0, STEPS, u)[1:], a, b).sum()

    return {"covariance trace": trace, "risk bound": risk}


def _risk_halfspace(case):
    """A half-space constraint, violated when a.p + b > 0, whose risk bound is strictly between 0 and 1 along
    the trajectory."""
    trajectory = case.propagate(case.numpy, case.m0, case.u)
    mu = case.numpy.mean(trajectory) if case.system.mean_vars == case.system.covariance_vars else \
        trajectory[..., list(case.system.covariance_mean_index)]
    a = np.zeros(len(case.system.covariance_vars))
    a[0] = 1.0
    b = -(float(np.max(mu[:, 0])) + 2.0 * float(np.sqrt(np.max(case.numpy.covariance(trajectory)[:, 0, 0]))) + 0.5)
    return a, b


@pytest.fixture(params=["car", "dubins"])
def gradient_case(request, tmp_path):
    path = {"car": ROOT / "specs" / "unicycle_inputs.yaml", "dubins": ROOT / "specs" / "dubins.yaml"}[request.param]
    (tmp_path / "numpy").mkdir()
    (tmp_path / "jax").mkdir()
    return Case(path, tmp_path)


def test_gradients_match_central_differences(gradient_case):
    """d/d inputs, d/d start moments and d/d a point start of each loss, from one jax.grad (one compile)."""
    case = gradient_case
    rng = np.random.default_rng(7)
    names = list(case.point)
    point = np.array([case.point[s] for s in names])
    # A mixture of the batch's point starts: a valid moment vector whose variances are all positive, so that
    # the finite differences stay clear of the clamp max(Var[g], 0) (a point start sits on it).
    mixture = case.batch_m0.mean(axis=0)
    u = case.u if case.n_inputs else np.zeros((STEPS, 0))
    losses = _losses(case, *_risk_halfspace(case))

    def total(module, loss, u, m0, x):
        u = u if case.n_inputs else None
        return loss(module, m0, u) + loss(module, module.initial_moments(**dict(zip(names, x))), u)

    # both losses' gradients from one jitted reverse pass (jacrev: one row per loss), so that XLA compiles the
    # forward trajectories once; jitted: eager, every small op outside propagate would be compiled on its own
    jacobians = jax.jit(jax.jacrev(lambda *args: jnp.stack([total(case.jax, loss, *args) for loss in losses.values()]),
                                   argnums=(0, 1, 2)))(jnp.asarray(u), jnp.asarray(mixture), jnp.asarray(point))
    for row, (name, loss) in enumerate(losses.items()):
        gradients = [jacobian[row] for jacobian in jacobians]
        if case.n_inputs:
            _check_gradient(gradients[0], lambda v: total(case.numpy, loss, v, mixture, point), u, rng,
                            f"d {name} / d inputs")
        _check_gradient(gradients[1], lambda m0: total(case.numpy, loss, u, m0, point), mixture, rng,
                        f"d {name} / d start moments")
        _check_gradient(gradients[2], lambda x: total(case.numpy, loss, u, mixture, x), point, rng,
                        f"d {name} / d point start")
        if name == "covariance trace":   # forward mode gives the same gradient
            forward = jax.jit(jax.jacfwd(lambda m0: total(case.jax, loss, jnp.asarray(u), m0, point)))(
                jnp.asarray(mixture))
            np.testing.assert_allclose(forward, gradients[1], rtol=1e-12, atol=1e-12 * float(np.max(np.abs(forward))))


def test_risk_bound_gradient_is_finite_where_the_mean_violates_or_the_variance_vanishes(tmp_path):
    module = import_generated(system_of(ROOT / "specs" / "dubins.yaml"), tmp_path, "jax")
    m0 = module.initial_moments(x=0.0, y=0.0, v=1.0, theta=0.0)   # a point: zero variance at t = 0
    for b in (-1.0, 0.0, 1.0):
        gradient = jax.grad(lambda m: module.halfspace_risk(m, jnp.array([1.0, 0.0]), b))(m0)
        assert np.all(np.isfinite(gradient))


# --- dtypes, errors, float32 ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def car(tmp_path_factory):
    return import_generated(system_of(ROOT / "specs" / "unicycle_inputs.yaml"), tmp_path_factory.mktemp("car"), "jax")


def test_dtypes_follow_the_arrays(car):
    m0 = car.initial_moments()
    assert m0.dtype == jnp.float64
    assert car.step(m0.astype(jnp.float32), np.zeros(2, np.float32)).dtype == jnp.float32
    assert car.step(m0, np.zeros(2, np.int32)).dtype == jnp.float64
    assert car.propagate(m0.astype(jnp.float32), inputs=np.zeros((3, 2))).dtype == jnp.float64   # promotion


def test_errors(car):
    m0 = car.initial_moments()
    with pytest.raises(ValueError, match="pass u"):
        car.step(m0)
    with pytest.raises(ValueError, match="length 20"):
        car.step(m0[:-1], np.zeros(2))
    with pytest.raises(ValueError, match="3 rows but steps is 4"):
        car.propagate(m0, 4, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="shape"):
        car.propagate(m0, inputs=np.zeros(3))
    with pytest.raises(TypeError, match="unknown states"):
        car.initial_moments(z=1.0)


def test_no_input_system_errors_and_zero_steps(tmp_path):
    module = import_generated(system_of(ROOT / "specs" / "dubins.yaml"), tmp_path, "jax")
    m0 = module.initial_moments()
    assert module.propagate(m0, 0).shape == (1, len(module.MOMENTS))
    with pytest.raises(ValueError, match="negative"):
        module.propagate(m0, -1)
    with pytest.raises(ValueError, match="pass steps"):
        module.propagate(m0)
    with pytest.raises(ValueError, match="no inputs"):
        module.step(m0, np.ones(1))


FLOAT32_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    import jax
    sys.path[:0] = sys.argv[1:3]
    assert not jax.config.jax_enable_x64
    results = {{}}
    for name in sys.argv[3:]:
        N, J = __import__(name + "_np"), __import__(name + "_jax")
        rng = np.random.default_rng(0)
        u = rng.uniform(-1, 1, ({steps}, len(N.INPUTS))) if N.INPUTS else None
        m0 = N.initial_moments()
        a, b = J.propagate(m0, {steps}, u), N.propagate(m0, {steps}, u)
        ca, cb = np.asarray(J.covariance(a), dtype=float)[1:], N.covariance(b)[1:]
        results[name] = {{"dtype": str(a.dtype),
            "moments": float(np.max(np.abs(np.asarray(a, dtype=float) - b) / np.max(np.abs(b), axis=0))),
            "covariance": float(np.max(np.abs(ca - cb) / np.max(np.abs(cb), axis=0)))}}
    print(json.dumps(results))
""")
FLOAT32_SPECS = ["dubins", "unicycle_inputs"]


@pytest.fixture(scope="module")
def float32_results(tmp_path_factory):
    """The float32 run of every FLOAT32_SPECS spec, by the spec's system name: one child interpreter for all
    (each child imports JAX afresh, seconds of CPU)."""
    import json

    directory = tmp_path_factory.mktemp("float32")
    names = []
    for spec in FLOAT32_SPECS:
        system = system_of(ROOT / "specs" / f"{spec}.yaml")
        names.append(system.name)
        for language, folder in (("python", "np"), ("jax", "jx")):
            (directory / folder).mkdir(exist_ok=True)
            (generated,) = render(system, language)
            suffix = "_np" if language == "python" else "_jax"
            (directory / folder / f"{system.name}{suffix}.py").write_text(generated.content)
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    script = FLOAT32_SCRIPT.format(steps=STEPS)
    done = subprocess.run([sys.executable, "-c", script, str(directory / "np"), str(directory / "jx"), *names],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.parametrize("spec", FLOAT32_SPECS)
def test_float32_precision_by_default(float32_results, spec):
    result = float32_results[system_of(ROOT / "specs" / f"{spec}.yaml").name]
    assert result["dtype"] == "float32"
    # measured (docs/jax.md): moments 3e-6 to 5e-6, covariance 9e-6 (dubins) to 1.5e-4 (car) relative
    assert result["moments"] < 3e-5
    assert result["covariance"] < 1.5e-3
    assert result["moments"] > 1e-8    # float32 arithmetic really happened


# --- the generated file --------------------------------------------------------------------------------------
def test_module_depends_on_jax_only_and_compiles(tmp_path):
    for path in SPEC_PATHS:
        (generated,) = render(system_of(path), "jax")
        target = tmp_path / generated.name
        target.write_text(generated.content)
        py_compile.compile(str(target), doraise=True)
        imported = set()
        for node in ast.walk(ast.parse(generated.content)):
            if isinstance(node, ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                imported.add(node.module.split(".")[0])
        # numpy (a dependency of jax itself) and base64 decode the tables of a step printed as data
        assert imported <= {"jax", "numpy", "base64", "functools", "operator", "warnings", "typing"}, imported
        assert "[...," not in generated.content.split("def step", 1)[1].split("def propagate")[0].replace(
            "u[..., ", ""), "step must not index-assign"


def test_treeringc_never_imports_jax(tmp_path):
    script = ("import sys; from treeringc.cli import run; "
              f"code = run(['compile', {str(ROOT / 'specs' / 'dubins.yaml')!r}, '--lang', 'jax', '-o', {str(tmp_path)!r}]); "
              "assert code == 0, code; assert 'jax' not in sys.modules, 'treeringc imported jax'")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "dubins_jax.py").read_text().startswith('"""Exact moment propagator')


# --- verify --module accepts the JAX module -------------------------------------------------------------------
def test_verify_checks_a_jax_module_and_catches_a_wrong_coefficient(tmp_path):
    import re

    from treeringc import load_spec

    from treeringc.tools import verify

    path = ROOT / "specs" / "unicycle_inputs.yaml"
    spec, system = load_spec(str(path)), system_of(path)
    (generated,) = render(system, "jax")
    inputs = np.column_stack([np.full(20, 0.5), np.linspace(-1.0, 1.0, 20)])
    scenario = verify.Scenario(20, inputs, ())
    module = verify.load_module(generated.content, system.name)
    assert verify.run(spec, system, scenario, 20_000, 1, module=module).passed
    block = re.search(r"        # \d+: v\^2\n        \(\n", generated.content)
    literal = re.compile(r"\d+\.\d+(?:e[-+]?\d+)?").search(generated.content, block.end())
    wrong = (generated.content[:literal.start()] + repr(float(literal.group()) * 3.0)
             + generated.content[literal.end():])
    report = verify.run(spec, system, scenario, 20_000, 1, module=verify.load_module(wrong, system.name))
    assert not report.passed and report.moments[report.worst[1]] == "v^2"


# --- chance constraints ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("central", [False, True], ids=["raw", "central"])
def test_constraint_api_matches_numpy_and_differentiates(tmp_path, central):
    # the car with inputs and a linear constraint with three run-time arguments: E[g^2] reads x^2, x*y, y^2,
    # already in the basis, so the system stays at 20 moments (XLA compiles a 143-moment gradient for minutes);
    # in central coordinates Var[g] reads C[x^2], C[x*y], C[y^2] about the means
    text = (ROOT / "specs" / "unicycle_inputs.yaml").read_text()
    text += 'constraints:\n  line: {violated_if: "ox*x + oy*y - r > 0", args: [ox, oy, r]}\n'
    system = system_of(text, Options(central=central))
    assert system.central == central
    (tmp_path / "numpy").mkdir()
    (tmp_path / "jax").mkdir()
    numpy_module = import_generated(system, tmp_path / "numpy")
    jax_module = import_generated(system, tmp_path / "jax", "jax")
    assert jax_module.CONSTRAINTS == numpy_module.CONSTRAINTS
    assert jax_module.CONSTRAINT_ARGS == numpy_module.CONSTRAINT_ARGS
    u = np.random.default_rng(1).uniform(-0.2, 0.2, (30, len(system.inputs)))
    trajectory = numpy_module.propagate(numpy_module.initial_moments(), 30, u)
    args = {"ox": np.array([0.0, 1.0, -0.5]), "oy": np.array([1.0, 0.2, 1.0]), "r": np.array([1.5, 2.5, 1.0])}
    expected = numpy_module.constraint_moments(trajectory[:, None], "line", **args)
    got = jax_module.constraint_moments(jnp.asarray(trajectory)[:, None], "line", **args)
    for a, b in zip(got, expected):
        assert_close(a, b, TOL, "constraint_moments")
    for method in ("cantelli", "vp", "gauss"):
        np.testing.assert_allclose(jax_module.risk(trajectory[:, None], "line", method, **args),
                                   numpy_module.risk(trajectory[:, None], "line", method, **args), rtol=1e-12,
                                   atol=1e-15)
    np.testing.assert_allclose(jax_module.boole_bound(jax_module.risk(trajectory[:, None], "line", **args)),
                               numpy_module.boole_bound(numpy_module.risk(trajectory[:, None], "line", **args)))

    def total_risk(module, inputs, method):
        path = module.propagate(module.initial_moments(), 30, inputs)
        return module.risk(path[:, None], "line", method, **args).sum()

    # the three methods' gradients from one jitted reverse pass (jacrev: one row per method): XLA compiles the
    # trajectory they share once
    methods = ("cantelli", "vp", "gauss")
    gradients = jax.jit(jax.jacrev(lambda v: jnp.stack([total_risk(jax_module, v, method) for method in methods])))(
        jnp.asarray(u))
    for method, gradient in zip(methods, gradients):
        _check_gradient(gradient, lambda v: total_risk(numpy_module, v, method), u, np.random.default_rng(2),
                        f"d {method} risk / d inputs")
