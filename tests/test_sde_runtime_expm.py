"""discretise: exact with inputs inside A: the run-time exponential (ir.RuntimeExponential) in every target,
against scipy.linalg.expm of the augmented matrix probed from the generated `rhs`, against a closed form, and
against a fine Euler-Maruyama Monte Carlo."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import system_of
from montecarlo import Z_LIMIT, lifted, worst_z

scipy_linalg = pytest.importorskip("scipy.linalg")

# A unicycle: speed u_v multiplies cos/sin(theta), the turn rate u_w rotates (cos, sin): both inside A.
UNICYCLE = """treeringc: 1
name: unicycle
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
inputs: [u_v, u_w]
states:
  x: {drift: u_v*cos(theta)}
  y: {drift: u_v*sin(theta), diffusion: {W: 0.05}}
  theta: {drift: u_w + 0.1, diffusion: {W: 0.3}}
initial:
  x: {dist: normal, mean: 1, std: 0.1}
  y: 0
  theta: {dist: normal, mean: 0.2, std: 0.1}
moments: [{order: 2, of: [x, y]}]
"""

# small, moderate and large inputs: the large ones need many substeps (s = ceil(dt * bound))
INPUTS = np.array([[0.0, 0.0], [1.0, 0.3], [-2.0, 4.0], [30.0, -5.0], [300.0, 40.0], [-5.0, 900.0]])


def augmented_reference(module, m, u):
    """expm(dt [[A, b], [0, 0]]) [m; 1] with A(u), b(u) probed from the generated rhs."""
    n = len(module.MOMENTS)
    b = module.rhs(np.zeros(n), u)
    a = np.stack([module.rhs(np.eye(n)[j], u) - b for j in range(n)], axis=1)
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n], augmented[:n, n] = a, b
    return (scipy_linalg.expm(augmented * module.DT) @ np.append(m, 1.0))[:n], a


@pytest.fixture(scope="module")
def unicycle(tmp_path_factory):
    from conftest import import_generated
    return import_generated(system_of(UNICYCLE), tmp_path_factory.mktemp("unicycle"))


def test_the_step_is_the_exponential_of_the_augmented_system(unicycle):
    m = unicycle.initial_moments(x=0.3, y=-0.2, theta=0.4)
    substeps = []
    for u in INPUTS:
        reference, a = augmented_reference(unicycle, m, u)
        # the bound of the generated code holds and is the substep count
        norm = np.max(np.sum(np.abs(a), axis=1))
        assert norm <= unicycle._norm_bound(u) * (1 + 1e-15)
        substeps.append(max(1, int(np.ceil(unicycle.DT * unicycle._norm_bound(u)))))
        np.testing.assert_allclose(unicycle.step(m, u), reference, rtol=1e-12, atol=1e-12 * np.max(np.abs(reference)))
    assert max(substeps) > 100 and min(substeps) == 1, substeps


def test_a_trajectory_in_a_batch_is_bitwise_the_trajectory_alone(unicycle):
    rng = np.random.default_rng(7)
    m = unicycle.initial_moments(x=rng.normal(size=6), y=rng.normal(size=6), theta=rng.normal(size=6))
    batch = unicycle.step(m, INPUTS)
    single = np.array([unicycle.step(m[j], INPUTS[j]) for j in range(len(INPUTS))])
    assert np.array_equal(batch, single)
    trajectory = unicycle.propagate(m, inputs=np.broadcast_to(INPUTS, (3,) + INPUTS.shape))
    assert np.array_equal(trajectory[1], batch)


def test_inputs_beyond_the_substep_limit_or_not_finite_give_nan(unicycle):
    m = unicycle.initial_moments()
    for u in ([np.inf, 0.0], [np.nan, 1.0], [1e9, 0.0]):
        assert np.all(np.isnan(unicycle.step(m, u)))
        assert np.all(np.isnan(unicycle.step(m[None], np.array([u]))))
    assert np.all(np.isfinite(unicycle.step(m, [1.0, 2.0])))


def test_an_input_rate_has_the_closed_form(compile_python):
    """dx = -u x dt + sigma dW: E[x]' = e^(-u dt) E[x], Var' = e^(-2 u dt) Var + sigma^2 (1 - e^(-2 u dt)) / 2u."""
    text = ("treeringc: 1\nname: rate\ntime: {continuous: true, dt: 0.3, discretise: exact}\nwiener: [W]\n"
            "inputs: [u]\nstates:\n  x: {drift: -u*x, diffusion: {W: 0.5}}\nmoments: [x, x^2]\n")
    module = compile_python(text)
    mean, var = 2.0, 0.3
    for u in (0.1, 1.0, 40.0, -2.0):
        decay = np.exp(-u * 0.3)
        new_var = decay ** 2 * var + 0.25 * (1 - decay ** 2) / (2 * u)
        out = module.step(np.array([mean, var + mean ** 2]), np.array([u]))
        np.testing.assert_allclose(out, [decay * mean, new_var + (decay * mean) ** 2], rtol=1e-13)


def test_the_unicycle_matches_a_fine_euler_maruyama_monte_carlo(unicycle):
    """1e5 paths, dt/500 substeps, inputs changing every step: every moment at every step within sampling error."""
    controls = np.array([[1.0, 0.5], [3.0, -2.0], [-1.0, 6.0]])
    steps, substeps, samples = len(controls), 500, 100_000
    trajectory = unicycle.propagate(unicycle.initial_moments(), inputs=controls)
    rng = np.random.default_rng(20261216)
    h = unicycle.DT / substeps

    def paths():
        x = rng.normal(1.0, 0.1, samples)
        y = np.zeros(samples)
        theta = rng.normal(0.2, 0.1, samples)
        yield 0, lifted({"x": x, "y": y, "theta": theta}, ("theta",))
        for t, (speed, turn) in enumerate(controls):
            for _ in range(substeps):
                dw = rng.standard_normal(samples) * np.sqrt(h)
                x, y, theta = (x + speed * np.cos(theta) * h, y + speed * np.sin(theta) * h + 0.05 * dw,
                               theta + (turn + 0.1) * h + 0.3 * dw)
            yield t + 1, lifted({"x": x, "y": y, "theta": theta}, ("theta",))

    z, name, t = worst_z(unicycle, trajectory, paths())
    assert z < Z_LIMIT, f"{name} at t={t}: z={z:.2f}"


@pytest.mark.parametrize("target", ["c", "c-float", "cpp"])
def test_c_and_cpp_equal_python(target, tmp_path, unicycle):
    from c_harness import Problem, build_c, build_cpp, compiler, run

    system = system_of(UNICYCLE)
    rng = np.random.default_rng(11)
    x0 = np.array([0.3, -0.2, 0.4])
    m0 = unicycle.initial_moments(x=0.3, y=-0.2, theta=0.4)
    batch_m = unicycle.initial_moments(x=rng.normal(size=len(INPUTS)), y=rng.normal(size=len(INPUTS)),
                                       theta=rng.normal(size=len(INPUTS)))
    problem = Problem(x0, m0, INPUTS, batch_m, INPUTS[::-1].copy(), seed=2)
    expected_traj = unicycle.propagate(m0, inputs=INPUTS)
    expected_batch = unicycle.step(batch_m, problem.batch_u)
    if target == "cpp":
        tool = compiler("g++")
        if tool is None:
            pytest.skip("no C++ compiler")
        executable = build_cpp(system, problem, tmp_path, tool)
        runs = {scalar: run(executable, problem, scalar) for scalar in ("double", "long", "dual", "float")}
        tolerance = {"double": 1e-12, "long": 1e-12, "dual": 1e-12, "float": 2e-4}
    else:
        tool = compiler("gcc")
        if tool is None:
            pytest.skip("no C compiler")
        precision = "float" if target == "c-float" else "double"
        runs = {precision: run(build_c(system, problem, tmp_path, tool, precision), problem)}
        tolerance = {"double": 1e-12, "float": 2e-4}
    scale = np.max(np.abs(expected_traj))
    for scalar, out in runs.items():
        tol = tolerance[scalar] * scale
        np.testing.assert_allclose(out["propagate"], expected_traj, rtol=0, atol=tol, err_msg=scalar)
        np.testing.assert_allclose(out["step"], expected_traj[1:], rtol=0, atol=tol, err_msg=scalar)
        np.testing.assert_allclose(out["inplace"], expected_traj[1:], rtol=0, atol=tol, err_msg=scalar)
        np.testing.assert_allclose(out["batch"], expected_batch, rtol=0, atol=tol * 10, err_msg=scalar)
        np.testing.assert_allclose(out["batch_inplace"], expected_batch, rtol=0, atol=tol * 10, err_msg=scalar)
    if "dual" in runs:
        # d trajectory / d theta0 from the point start, against a central difference of the Python module
        step = 1e-6

        def traj(theta):
            return unicycle.propagate(unicycle.initial_moments(x=0.3, y=-0.2, theta=theta), inputs=INPUTS)

        numeric = (traj(0.4 + step) - traj(0.4 - step)) / (2 * step)
        np.testing.assert_allclose(runs["dual"]["dpropagate"], numeric, rtol=0, atol=1e-6 * np.max(np.abs(numeric)))
