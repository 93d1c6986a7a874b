"""The JAX target's run-time parameters, normal starts, central form, SDE rhs and run-time exponential, against
the numpy module (which test_parameters*.py, test_gaussian_start.py, test_central.py and test_sde*.py check
against substituted constants, quadrature, Monte Carlo and Van Loan): 100 steps, single and batched (one
parameter set, normal start or input sequence per trajectory), float64. Gradients with respect to the
parameters, the inputs, the start (moments, point, normal mean and covariance) are checked against central
finite differences of the numpy module to 1e-6 relative. Invalid parameters and couplings give the numpy
module's ValueError on concrete values and NaN (only where invalid) inside jax.jit."""
from __future__ import annotations

import py_compile

import numpy as np
import pytest

from conftest import ROOT, import_generated, system_of
from parametric_specs import SPECS as PARAMETRIC
from test_gaussian_start import POSITION_ANGLE, TWO_ANGLES
from test_jax_backend import FD_TOL, STEPS, TOL, _check_gradient, assert_close, jax, jnp
from test_sde_runtime_expm import INPUTS as EXPM_INPUTS, UNICYCLE as SDE_UNICYCLE
from treeringc import render
from treeringc.pipeline import Options

BATCH = 5
# The parametric car with outputs and a chance constraint that reads a parameter, for the gradient losses.
CAR = PARAMETRIC["car"] + ("outputs: {mean: [x, y], covariance: [x, y]}\n"
                           "constraints:\n  wall: {violated_if: \"y - wall - v_max > 0\", args: [wall]}\n")


def modules(spec, tmp_path, options=Options()):
    system = system_of(spec, options)
    (tmp_path / "numpy").mkdir(exist_ok=True)
    (tmp_path / "jax").mkdir(exist_ok=True)
    return system, import_generated(system, tmp_path / "numpy"), import_generated(system, tmp_path / "jax", "jax")


def assert_close_in(actual, expected, trajectory, what):
    """actual == expected to TOL relative to the scale of each moment over `trajectory` (a single step's own
    value can be near zero where the moment passes through it)."""
    trajectory = np.asarray(trajectory)
    assert_close(np.concatenate([trajectory, np.asarray(actual)[None]]),
                 np.concatenate([trajectory, np.asarray(expected)[None]]), TOL, what)


def random_parameters(module, rng, shape=()):
    """Defaults scaled by factors in [0.9, 1.1], one set per entry of `shape` (valid for every spec here)."""
    return {name: value * rng.uniform(0.9, 1.1, shape) for name, value in module.DEFAULT_PARAMETERS.items()}


def lawless(module, rng, shape=(), **kw):
    """Point values for the declared states the spec gives no initial law (initial_moments needs them)."""
    point = {}
    for name in module.DECLARED_STATES:
        try:
            module.initial_moments(**point, **kw)
            return point
        except ValueError as error:
            if f"{name!r}" not in str(error):
                raise
            point[name] = rng.uniform(-1, 1, shape)
    return point


# --- run-time parameters ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(PARAMETRIC))
def test_parameters_match_numpy_over_100_steps_single_and_per_trajectory(name, tmp_path):
    system, numpy_module, jax_module = modules(PARAMETRIC[name], tmp_path)
    assert jax_module.PARAMETERS == numpy_module.PARAMETERS
    assert jax_module.DEFAULT_PARAMETERS == numpy_module.DEFAULT_PARAMETERS
    rng = np.random.default_rng(3)
    n_inputs = len(system.inputs)
    for shape in ((), (BATCH,)):
        params = random_parameters(numpy_module, rng, shape)
        point = lawless(numpy_module, rng, shape, params=params)
        m0 = numpy_module.initial_moments(**point, params=params)
        assert_close(jax_module.initial_moments(**point, params=params), m0, TOL, f"initial_moments {shape}")
        u = rng.uniform(-1, 1, (STEPS,) + shape + (n_inputs,)) if n_inputs else None
        expected = numpy_module.propagate(m0, STEPS, u, params=params)
        assert expected.shape == (STEPS + 1,) + shape + (system.n_moments,)
        assert_close(jax_module.propagate(m0, STEPS, u, params=params), expected, TOL, f"propagate {shape}")
        row = expected[STEPS // 2]
        u_row = None if u is None else u[STEPS // 2]
        assert_close_in(jax_module.step(row, u_row, params=params), numpy_module.step(row, u_row, params=params),
                        expected, f"step {shape}")
    u3 = None if u is None else u[:3]
    assert_close(jax_module.propagate(m0, 3, u3), numpy_module.propagate(m0, 3, u3), TOL, "default parameters")


def test_parameter_errors_match_numpy_and_are_nan_under_jit(tmp_path):
    system, numpy_module, jax_module = modules(PARAMETRIC["car"], tmp_path)
    m0 = numpy_module.initial_moments()
    u = np.zeros(1)
    bad = [{"nope": 1.0}, {"dt": 0.1}, 0.1, {**numpy_module.DEFAULT_PARAMETERS, "sigma_th": -0.1},
           {**numpy_module.DEFAULT_PARAMETERS, "v_max": 0.5}, {**numpy_module.DEFAULT_PARAMETERS, "dt": np.inf}]
    for params in bad:
        with pytest.raises(ValueError) as expected:
            numpy_module.step(m0, u, params=params)
        for call in (lambda: jax_module.step(m0, u, params=params),
                     lambda: jax_module.propagate(m0, 2, np.zeros((2, 1)), params=params),
                     lambda: jax_module.initial_moments(params=params)):
            with pytest.raises(ValueError) as got:
                call()
            assert str(got.value) == str(expected.value)
    # inside jit nothing can raise: the moments that read the invalid value are NaN in its trajectory (there
    # E[v] does not), the other trajectories are exact
    params = {**numpy_module.DEFAULT_PARAMETERS, "sigma_th": np.array([0.05, -0.1, 0.07])}
    trajectory = jax.jit(lambda p: jax_module.propagate(m0, 4, np.zeros((4, 3, 1)), params=p))(params)
    assert np.all(np.isnan(trajectory[1:, 1, jax_module.INDEX["cos(theta)"]]))
    assert np.all(np.isfinite(trajectory[:, 1, jax_module.INDEX["v"]]))
    assert np.all(np.isfinite(trajectory[:, [0, 2]]))
    good = {**params, "sigma_th": params["sigma_th"][[0, 2]]}
    assert_close(trajectory[:, [0, 2]], numpy_module.propagate(m0, 4, np.zeros((4, 2, 1)), params=good), TOL,
                 "valid trajectories under jit")


def test_concrete_parameters_compile_their_test_once_per_dtype(tmp_path):
    """_checked tests concrete values flattened and padded (with their last entry) to a few sizes, strongly
    typed: their shapes and weak types do not compile _validity (which runs _prepare) again, and an invalid
    entry anywhere in a batch is still refused with the numpy module's message."""
    system, numpy_module, jax_module = modules(PARAMETRIC["car"], tmp_path)
    defaults = numpy_module.DEFAULT_PARAMETERS
    for sigma in (0.05, np.float64(0.05), jnp.float64(0.05), np.full(3, 0.05), np.full(5, 0.05), jnp.full((2, 3), 0.05)):
        jax_module.initial_moments(params={**defaults, "sigma_th": sigma})
    assert jax_module._validity._cache_size() == 1
    for bad in ([-0.1, 0.05, 0.05], [0.05, 0.05, -0.1], [[0.05], [-0.1]]):
        params = {**defaults, "sigma_th": np.array(bad)}
        with pytest.raises(ValueError) as expected:
            numpy_module.initial_moments(params=params)
        with pytest.raises(ValueError) as got:
            jax_module.initial_moments(params=params)
        assert str(got.value) == str(expected.value)


def test_gradients_with_respect_to_parameters_inputs_and_start(tmp_path):
    """Final covariance trace and a Boole sum of Cantelli bounds of a constraint that reads a parameter: one
    jax.grad with respect to (parameters, inputs, start moments) against central differences of numpy."""
    system, numpy_module, jax_module = modules(CAR, tmp_path)
    names = list(numpy_module.PARAMETERS)
    rng = np.random.default_rng(11)
    p = np.array([numpy_module.DEFAULT_PARAMETERS[n] for n in names]) * rng.uniform(0.9, 1.1, len(names))
    u = rng.uniform(-0.3, 0.3, (STEPS, 1))
    m0 = numpy_module.initial_moments(params=dict(zip(names, p)))

    def losses(module, p, u, m0):
        params = dict(zip(names, p)) if isinstance(p, np.ndarray) else p
        path = module.propagate(m0, STEPS, u, params=params)
        trace = module.covariance(path[-1]).trace()
        risk = module.risk(path[1:], "wall", wall=1.0, params=params).sum()
        return trace, risk

    # both losses' gradients from one jitted reverse pass (jacrev: one row per loss): the trajectory compiles once
    jacobians = jax.jit(jax.jacrev(lambda params, u, m0: jnp.stack(losses(jax_module, params, u, m0)),
                                   argnums=(0, 1, 2)))(dict(zip(names, jnp.asarray(p))), jnp.asarray(u),
                                                       jnp.asarray(m0))
    for which in (0, 1):
        def numpy_loss(p=p, u=u, m0=m0):
            return losses(numpy_module, p, u, m0)[which]
        gradients = ({n: jacobians[0][n][which] for n in names}, jacobians[1][which], jacobians[2][which])
        what = ("covariance trace", "risk bound")[which]
        _check_gradient(np.array([gradients[0][n] for n in names]), lambda v: numpy_loss(p=v), p, rng,
                        f"d {what} / d parameters")
        _check_gradient(gradients[1], lambda v: numpy_loss(u=v), u, rng, f"d {what} / d inputs")
        _check_gradient(gradients[2], lambda v: numpy_loss(m0=v), m0, rng, f"d {what} / d start moments")


def test_gradient_with_respect_to_parameters_of_every_law_family(tmp_path):
    """d E[final second moments] / d parameters, with parameters in every family's keys and the initial laws."""
    system, numpy_module, jax_module = modules(PARAMETRIC["families"], tmp_path)
    names = list(numpy_module.PARAMETERS)
    rng = np.random.default_rng(12)
    p = np.array([numpy_module.DEFAULT_PARAMETERS[n] for n in names]) * rng.uniform(0.9, 1.1, len(names))
    second = [numpy_module.INDEX["x^2"], numpy_module.INDEX["y^2"], numpy_module.INDEX["x*y"]]

    def loss(module, params):
        path = module.propagate(module.initial_moments(params=params), 20, params=params)
        return path[-1][jnp.array(second)].sum() if module is jax_module else path[-1][second].sum()

    gradient = jax.jit(jax.grad(lambda params: loss(jax_module, params)))(dict(zip(names, jnp.asarray(p))))
    _check_gradient(np.array([gradient[n] for n in names]), lambda v: loss(numpy_module, dict(zip(names, v))), p,
                    rng, "d second moments / d parameters")


# --- normal starts ---------------------------------------------------------------------------------------
def block_covariance(module, rng, names):
    """A random covariance of `names` that couples only states of one initial group."""
    group_of = {state: g for g, (members, _, _) in enumerate(module._GROUPS) for state in members}
    k = len(names)
    a = rng.normal(size=(k, k)) * 0.3
    cov = a @ a.T + 0.05 * np.eye(k)
    same = np.array([[group_of[x] == group_of[y] for y in names] for x in names])
    return np.where(same, cov, 0.0)


@pytest.mark.parametrize("spec", ["dubins_gaussian", "two_angles", "position_angle", "pcar"])
def test_initial_moments_gaussian_matches_numpy_and_differentiates(spec, tmp_path):
    text = {"dubins_gaussian": (ROOT / "specs" / "dubins_gaussian.yaml").read_text(), "two_angles": TWO_ANGLES,
            "position_angle": POSITION_ANGLE, "pcar": PARAMETRIC["car"]}[spec]
    system, numpy_module, jax_module = modules(text, tmp_path)
    rng = np.random.default_rng(5)
    kw = {"params": random_parameters(numpy_module, rng)} if system.parameters else {}
    everything = list(numpy_module.DECLARED_STATES)
    group_of = {state: g for g, (members, _, _) in enumerate(numpy_module._GROUPS) for state in members}
    first = [s for s in everything if group_of[s] == group_of[everything[0]]]
    cases = [(everything, {})]
    if len(first) < len(everything):   # the first state's group as points, the others normal
        cases.append(([s for s in everything if s not in first], {s: 0.3 for s in first}))
    for names, point in cases:
        mean = rng.uniform(-1, 1, (BATCH, len(names)))
        cov = np.stack([block_covariance(numpy_module, rng, names) for _ in range(BATCH)])
        expected = numpy_module.initial_moments_gaussian(mean, cov, names, **point, **kw)
        assert_close(jax_module.initial_moments_gaussian(mean, cov, names, **point, **kw), expected, TOL,
                     f"normal start of {names}")
        assert_close(jax_module.initial_moments_gaussian(mean[0], cov[0], names, **point, **kw), expected[0], TOL,
                     "single normal start")
    u = rng.uniform(-0.3, 0.3, (30, len(system.inputs))) if system.inputs else None

    def loss(module, mean, cov):
        m0 = module.initial_moments_gaussian(mean, cov, **kw)
        return module.propagate(m0, 30, u, **kw)[-1].sum()

    mean, cov = rng.uniform(-1, 1, len(everything)), block_covariance(numpy_module, rng, everything)
    gradients = jax.jit(jax.grad(lambda a, b: loss(jax_module, a, b), argnums=(0, 1)))(jnp.asarray(mean),
                                                                                    jnp.asarray(cov))
    _check_gradient(gradients[0], lambda v: loss(numpy_module, v, cov), mean, rng, "d moments / d mean")
    # the upper triangle is read: differentiate along the entries the groups allow, mirrored below
    upper = np.nonzero(np.triu(block_covariance(numpy_module, np.random.default_rng(0), everything)))

    def covariance_of(entries):
        full = np.zeros_like(cov)
        full[upper] = entries
        return full + np.triu(full, 1).T

    symmetric = gradients[1] + gradients[1].T - np.diag(np.diag(gradients[1]))
    _check_gradient(symmetric[upper], lambda v: loss(numpy_module, mean, covariance_of(v)), cov[upper], rng,
                    "d moments / d cov")


def test_a_normal_start_that_couples_independent_states_is_refused_or_nan(tmp_path):
    system, numpy_module, jax_module = modules((ROOT / "specs" / "dubins_gaussian.yaml").read_text(), tmp_path)
    mean, cov = np.zeros(4), np.eye(4) * 0.01
    cov[0, 2] = cov[2, 0] = 0.001      # x with v, which the spec keeps independent
    with pytest.raises(ValueError) as expected:
        numpy_module.initial_moments_gaussian(mean, cov)
    with pytest.raises(ValueError) as got:
        jax_module.initial_moments_gaussian(mean, cov)
    assert str(got.value) == str(expected.value)
    assert np.all(np.isnan(jax.jit(jax_module.initial_moments_gaussian)(mean, cov)))


# --- the central form -------------------------------------------------------------------------------------
CENTRAL = ["dubins", "linear_gaussian", "polynomial_chain", "unicycle_inputs"]


@pytest.mark.parametrize("spec", CENTRAL)
def test_central_form_matches_numpy_near_and_far_from_the_origin(spec, tmp_path):
    system, numpy_module, jax_module = modules(ROOT / "specs" / f"{spec}.yaml", tmp_path, Options(central=True))
    assert jax_module.COORDINATES == "central" and jax_module.RAW_MOMENTS == numpy_module.RAW_MOMENTS
    rng = np.random.default_rng(8)
    n_inputs = len(system.inputs)
    # positions started at 5e6, where the raw form keeps no digit of a covariance (the chain's p^2 would overflow)
    for offset in (0.0, 5e6) if spec != "polynomial_chain" else (0.0,):
        point = {s.name: rng.uniform(-1, 1, BATCH) + (offset if s.name in ("x", "y", "pos") else 0.0)
                 for s in system.initial_states if s.name in ("x", "y", "pos") or (s.law_values is None and s.needed)}
        m0 = numpy_module.initial_moments(**point)
        assert_close(jax_module.initial_moments(**point), m0, TOL, "initial_moments")
        u = rng.uniform(-1, 1, (STEPS, BATCH, n_inputs)) if n_inputs else None
        expected = numpy_module.propagate(m0, STEPS, u)
        got = jax_module.propagate(m0, STEPS, u)
        assert_close(got, expected, TOL, f"propagate at {offset:g}")
        if m0.ndim == 2:
            assert_close(jax_module.propagate(m0[0], STEPS, None if u is None else u[:, 0]), expected[:, 0], TOL,
                         "single trajectory")
        if system.covariance_vars:
            assert_close(jax_module.covariance(got), numpy_module.covariance(expected), TOL, "covariance")
            a, b = np.linspace(1.0, -0.5, len(system.covariance_vars)), 0.7 - offset
            np.testing.assert_allclose(jax_module.halfspace_risk(got, a, b), numpy_module.halfspace_risk(expected, a, b),
                                       rtol=1e-12, atol=1e-14)
        if offset == 0.0:
            raw = numpy_module.to_raw(expected)
            assert_close(jax_module.to_raw(got), raw, TOL, "to_raw")
            assert_close(jax_module.from_raw(raw), numpy_module.from_raw(raw), TOL, "from_raw")


def test_central_gradients_match_central_differences(tmp_path):
    """d (final covariance trace + a Cantelli bound on x at the end) / d (inputs, point start) of the central car
    started far from the origin."""
    system, numpy_module, jax_module = modules(ROOT / "specs" / "unicycle_inputs.yaml", tmp_path,
                                               Options(central=True))
    rng = np.random.default_rng(9)
    u = rng.uniform(-0.5, 0.5, (STEPS, 2))
    point = np.array([1e5, -2e5, 0.3])
    final = numpy_module.propagate(numpy_module.initial_moments(x=point[0], y=point[1], theta=point[2]), STEPS, u)[-1]
    wall = numpy_module.mean(final)[0] + 2.0 * np.sqrt(numpy_module.covariance(final)[0, 0])

    def loss(module, u, x):
        m = module.propagate(module.initial_moments(x=x[0], y=x[1], theta=x[2]), STEPS, u)[-1]
        return module.covariance(m).trace() + module.halfspace_risk(m, np.array([1.0, 0.0]), -wall)

    gradients = jax.jit(jax.grad(lambda u, x: loss(jax_module, u, x), argnums=(0, 1)))(jnp.asarray(u),
                                                                                     jnp.asarray(point))
    # E[g] = wall - E[x] cancels 5 digits (|E[x]| ~ 1e5): steps of 1e-3 keep the differences' rounding below
    # 1e-8 while Richardson's O(h^4) truncation stays near 1e-12
    _check_gradient(gradients[0], lambda v: loss(numpy_module, v, point), u, rng, "d loss / d inputs", h=1e-3)
    _check_gradient(gradients[1], lambda v: loss(numpy_module, u, v), point, rng, "d loss / d point start", h=1e-3)


# --- continuous-time SDEs ---------------------------------------------------------------------------------
def test_runtime_exponential_and_rhs_match_numpy(tmp_path):
    system, numpy_module, jax_module = modules(SDE_UNICYCLE, tmp_path)
    assert jax_module.DT == numpy_module.DT
    m = numpy_module.initial_moments(x=0.3, y=-0.2, theta=0.4)
    for u in EXPM_INPUTS:   # up to 900 rad/s: many squarings
        assert_close_in(jax_module.step(m, u), numpy_module.step(m, u), m[None], f"step at u = {u}")
        assert_close_in(jax_module.rhs(m, u), numpy_module.rhs(m, u), numpy_module.rhs(m, u)[None], f"rhs at u = {u}")
    assert_close(jax_module.step(np.stack([m] * 6), EXPM_INPUTS), numpy_module.step(np.stack([m] * 6), EXPM_INPUTS),
                 TOL, "batched step")
    # beyond the numpy module's substep limit both give NaN
    assert np.all(np.isnan(jax_module.step(m, np.array([1e8, 0.0])))) and np.all(np.isnan(numpy_module.step(m, np.array([1e8, 0.0]))))
    rng = np.random.default_rng(10)
    u = rng.uniform(-1, 1, (STEPS, BATCH, 2))
    m0 = numpy_module.initial_moments()
    assert_close(jax_module.propagate(m0, inputs=u), numpy_module.propagate(m0, inputs=u), TOL, "propagate")

    def variances(m):   # Var[x] + Var[y] at moments m (..., 14) (the spec declares no outputs)
        x, y, xx, yy = (m[..., jax_module.INDEX[name]] for name in ("x", "y", "x^2", "y^2"))
        return xx - x * x + yy - y * y

    def loss_and_trajectory(v):
        trajectory = jax_module.propagate(m0, inputs=v)
        return variances(trajectory[-1]), trajectory

    def numpy_losses(points):   # the finite differences' input sequences (k, STEPS, 2) as one numpy batch
        return variances(numpy_module.propagate(m0, inputs=np.moveaxis(points, 0, 1))[-1])

    # one compile for both input sequences: the gradient, and the single trajectory that propagate gives
    # (the forward pass of the same jitted program)
    gradient_and_trajectory = jax.jit(jax.grad(loss_and_trajectory, has_aux=True))
    # small inputs take the Taylor substeps (as numpy), turn rates near 100 rad/s the substep matrix raised to
    # its count (_powered_flow)
    slow = u[:, 0]
    gradient, trajectory = gradient_and_trajectory(jnp.asarray(slow))
    assert_close(trajectory, numpy_module.propagate(m0, inputs=slow), TOL, "Taylor propagate")
    _check_gradient(gradient, numpy_losses, slow, rng, "d trace / d inputs (Taylor)", batched=True)
    fast = np.column_stack([rng.uniform(-1, 1, STEPS), rng.uniform(90, 110, STEPS)])
    assert np.all(np.ceil(numpy_module.DT * numpy_module._norm_bound(fast.T)) > jax_module._FAST_SUBSTEPS)
    gradient, trajectory = gradient_and_trajectory(jnp.asarray(fast))
    assert_close(trajectory, numpy_module.propagate(m0, inputs=fast), TOL, "expm propagate")
    _check_gradient(gradient, numpy_losses, fast, rng, "d trace / d inputs (expm)", batched=True)


def test_runtime_exponential_is_one_taylor_loop_and_one_matrix_power(tmp_path):
    """The exponential's step is one Taylor loop of _FAST_SUBSTEPS masked substeps and one matrix power by
    squaring, under one cond: the lowered jit(grad) of propagate has fewer than 2200 StableHLO ops (1732; a
    branch per substep count of 1, 2, 4, 8 and jax.scipy.linalg.expm had 8638, which XLA took 12 CPU-s to
    compile; the generator stacked cell by cell, 2863), and a batch mixing counts 1 to 8 gives the numpy
    module's substeps to 1e-14 (each trajectory its own)."""
    import re
    system, numpy_module, jax_module = modules(SDE_UNICYCLE, tmp_path)
    m0 = jnp.asarray(numpy_module.initial_moments())
    lowered = jax.jit(jax.grad(lambda v: jnp.sum(jax_module.propagate(m0, inputs=v)[-1]))).lower(jnp.ones((3, 2)))
    assert len(re.findall(r"\bstablehlo\.[a-z_]+", lowered.as_text())) < 2200
    m = numpy_module.initial_moments(x=0.3, y=-0.2, theta=0.4)
    inputs = np.array([[0.0, 0.0], [1.0, 0.3], [-2.0, 4.0], [12.0, 7.0], [30.0, -5.0]])
    counts = np.ceil(numpy_module.DT * numpy_module._norm_bound(inputs.T))
    assert list(counts) == [1, 1, 2, 4, 8] and jax_module._FAST_SUBSTEPS == 8
    expected = numpy_module.step(np.stack([m] * len(inputs)), inputs)
    got = np.asarray(jax_module.step(np.stack([m] * len(inputs)), inputs))
    assert np.max(np.abs(got - expected) / np.max(np.abs(expected), axis=0)) <= 1e-14


def test_runtime_generator_is_the_numpy_modules_drift_matrix(tmp_path):
    """_generator gathers its cells from the non-zero entries: DT [[A(u), b(u)], [0, 0]] with A(u)'s columns the
    numpy module's A(u) e_j and b(u) its forcing, exactly, on a batch of inputs and under vmap."""
    system, numpy_module, jax_module = modules(SDE_UNICYCLE, tmp_path)
    n = len(numpy_module.MOMENTS)
    inputs = np.array([[0.0, 0.0], [1.0, 0.3], [-2.0, 4.0], [250.0, -90.0]])
    expected = np.zeros((len(inputs), n + 1, n + 1))
    for b, u in enumerate(inputs):
        atoms = numpy_module._atoms_one(u)
        expected[b, :n, :n] = np.array([numpy_module._linear(list(np.eye(n)[j]), atoms) for j in range(n)]).T
        expected[b, :n, n] = numpy_module._forcing(atoms)
    expected *= numpy_module.DT

    def generator(u):
        return jax_module._generator((u[..., 0], u[..., 1]), u.shape[:-1], u.dtype)

    np.testing.assert_array_equal(np.asarray(generator(jnp.asarray(inputs))), expected)
    np.testing.assert_array_equal(np.asarray(jax.vmap(generator)(jnp.asarray(inputs))), expected)


def test_rhs_of_the_shipped_sde_matches_numpy(tmp_path):
    system, numpy_module, jax_module = modules(ROOT / "specs" / "car_sde.yaml", tmp_path)
    trajectory = numpy_module.propagate(numpy_module.initial_moments(), 20)
    rates = numpy_module.rhs(trajectory)
    assert_close(jax_module.rhs(trajectory), rates, TOL, "rhs")
    assert_close(jax.vmap(jax_module.rhs)(trajectory), rates, TOL, "rhs under vmap")


# --- the generated files ------------------------------------------------------------------------------------
FEATURE_SPECS = [PARAMETRIC[name] for name in sorted(PARAMETRIC)] + [CAR, SDE_UNICYCLE, TWO_ANGLES]


@pytest.mark.parametrize("index", range(len(FEATURE_SPECS) + len(CENTRAL)))
def test_feature_modules_compile_and_are_reproducible(index, tmp_path):
    if index < len(FEATURE_SPECS):
        system = system_of(FEATURE_SPECS[index])
    else:
        system = system_of(ROOT / "specs" / f"{CENTRAL[index - len(FEATURE_SPECS)]}.yaml", Options(central=True))
    (first,) = render(system, "jax")
    (second,) = render(system_of(FEATURE_SPECS[index]) if index < len(FEATURE_SPECS) else system, "jax")
    assert first.content == second.content
    target = tmp_path / first.name
    target.write_text(first.content)
    py_compile.compile(str(target), doraise=True)


FLOAT32_FAR = """
import json, sys
import numpy as np
import jax
sys.path[:0] = sys.argv[1:3]
import {name}_raw as R, {name}_central as C
assert not jax.config.jax_enable_x64
u = np.random.default_rng(0).uniform(-1, 1, (100, 2))
errors = {{}}
for label, module in (("raw", R), ("central", C)):
    reference = np.load(sys.argv[3 if label == "raw" else 4])
    m = module.propagate(module.initial_moments(x=1e5, y=1e5), 100, u)
    assert m.dtype == np.float32
    errors[label] = float(np.max(np.abs(np.asarray(module.covariance(m), float)[1:] - reference[1:])
                                 / np.max(np.abs(reference[1:]), axis=0)))
print(json.dumps(errors))
"""


def test_float32_central_form_keeps_its_digits_far_from_the_origin(tmp_path):
    """docs/jax.md's table: at x = y = 1e5 a float32 raw covariance has no digit left, the central one ~5."""
    import json
    import os
    import subprocess
    import sys

    u = np.random.default_rng(0).uniform(-1, 1, (100, 2))
    for label, options in (("raw", Options(central=False)), ("central", Options(central=True))):
        system = system_of(ROOT / "specs" / "unicycle_inputs.yaml", options)
        numpy_module = import_generated(system, tmp_path)
        trajectory = numpy_module.propagate(numpy_module.initial_moments(x=1e5, y=1e5), 100, u)
        np.save(tmp_path / f"{label}.npy", numpy_module.covariance(trajectory))
        (generated,) = render(system, "jax")
        (tmp_path / f"{system.name}_{label}.py").write_text(generated.content)
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    done = subprocess.run([sys.executable, "-c", FLOAT32_FAR.format(name=system.name), str(tmp_path), str(tmp_path),
                           str(tmp_path / "raw.npy"), str(tmp_path / "central.npy")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    errors = json.loads(done.stdout)
    assert errors["raw"] > 1.0            # measured 7.7e2: cancellation leaves nothing
    assert errors["central"] < 3e-5       # measured 2.6e-6


def test_propagate_final_and_observe_match_the_trajectory(tmp_path):
    """`propagate(..., final=True)` is the trajectory's last row to the bit and `observe=f` is f of each of
    its rows to 1e-14 (a pytree: stacked leaf by leaf), with and without the checkpointed chunks; the gradients of a
    loss read either way are the trajectory's to 1e-14; a non-function observe or a non-bool final is a
    ValueError."""
    system, _, jax_module = modules((ROOT / "specs" / "unicycle_inputs.yaml").read_text(), tmp_path)
    rng = np.random.default_rng(17)
    m0 = np.broadcast_to(np.asarray(jax_module.initial_moments()), (BATCH, system.n_moments))
    u = rng.uniform(-0.5, 0.5, (STEPS, BATCH, 2))

    def spread(m):
        return jnp.trace(jax_module.covariance(m), axis1=-2, axis2=-1)

    def summary(m):
        return {"mean": jax_module.mean(m), "spread": spread(m)}

    for nested in (1 << 29, 0):   # the flat scan, then the chunks forced
        jax_module._NESTED_STEPS_ABOVE = nested
        trajectory = np.asarray(jax_module.propagate(m0, inputs=u))
        assert np.array_equal(jax_module.propagate(m0, inputs=u, final=True), trajectory[-1])
        observed = jax_module.propagate(m0, inputs=u, observe=summary)
        assert np.array_equal(observed["mean"], jax_module.mean(trajectory))
        # XLA fuses the observation into the scan (E[p p] - E[p] E[p] as a multiply-add): a rounding apart
        assert_close(observed["spread"], spread(trajectory), 1e-14, "observed spread")
        assert_close(jax_module.propagate(m0, inputs=u, observe=spread, final=True), spread(trajectory[-1]), 1e-14,
                     "observed final spread")
        full = jax.grad(lambda v: spread(jax_module.propagate(m0, inputs=v)[-1]).sum())(u)
        last = jax.grad(lambda v: spread(jax_module.propagate(m0, inputs=v, final=True)).sum())(u)
        every = jax.grad(lambda v: spread(jax_module.propagate(m0, inputs=v)).sum())(u)
        each = jax.grad(lambda v: jax_module.propagate(m0, inputs=v, observe=spread).sum())(u)
        for got, want in ((last, full), (each, every)):
            assert np.max(np.abs(np.asarray(got) - want)) <= 1e-14 * np.max(np.abs(want))
    for bad, message in ((dict(observe="trace"), "observe must be a function"), (dict(final=1), "final must be")):
        with pytest.raises(ValueError, match=message):
            jax_module.propagate(m0, inputs=u, **bad)
