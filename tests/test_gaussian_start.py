"""Correlated normal starts: joint initial laws in the spec and initial_moments_gaussian at run time.

Checked against what does not share the compiler's derivation: numerical integration against the normal
density (a Gauss-Legendre tensor rule on a box of the density itself, checked converged, and Gauss-Hermite tensor
rules in whitened coordinates for three and four dimensions), Monte Carlo
of the un-lifted car from numpy's multivariate normal samples, and the Kalman recursion.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import roots_hermitenorm, roots_legendre

from conftest import ROOT
from montecarlo import Z_LIMIT, lifted, moment_values, worst_z
from test_kalman import kalman

DUBINS = (ROOT / "specs" / "dubins.yaml").read_text()
CORRELATED_DUBINS = DUBINS + "dependent: [[x, y, theta]]\n"


def random_covariance(rng, k, scale=0.3):
    a = rng.normal(0, scale, (k, k))
    return a @ a.T + np.diag(rng.uniform(0.01, 0.1, k))


def gauss_hermite_moments(names, angles, mean, cov, points=40, fixed=None):
    """E[name] for (names) ~ N(mean, cov), as a function of the moment's name, by a tensor Gauss-Hermite rule
    in whitened coordinates (the nodes and their lifted values made once for all moments); `fixed` gives the
    values of other variables."""
    nodes, weights = roots_hermitenorm(points)
    weights = weights / weights.sum()
    k = len(names)
    grids = np.meshgrid(*([nodes] * k), indexing="ij")
    u = np.stack([g.ravel() for g in grids])
    w = np.prod(np.meshgrid(*([weights] * k), indexing="ij"), axis=0).ravel()
    z = np.asarray(mean)[:, None] + np.linalg.cholesky(cov) @ u
    variables = dict(zip(names, z))
    variables.update(fixed or {})
    variables = lifted(variables, angles)
    return lambda name: float(np.sum(w * moment_values(name, variables)))


# --- closed forms against numerical integration ---------------------------------------------------------
TWO_ANGLES = """
treeringc: 1
name: two_angles
states:
  x: x + cos(a) + sin(b)^2
  a: a + w
  b: b - w
disturbances:
  w: {dist: normal, mean: 0.1, std: 0.2}
dependent: [[x, a, b]]
moments: [x, x^2, x*cos(a)*sin(b), cos(a)^2*sin(b)^2, x*sin(a)^3]
"""


@pytest.mark.parametrize("seed", range(3))
def test_every_initial_moment_of_the_car_against_gauss_hermite(compile_python, seed):
    module = compile_python(CORRELATED_DUBINS)
    rng = np.random.default_rng(seed)
    names = ["x", "y", "theta"]
    mean = rng.normal(0, 1, 3)
    cov = random_covariance(rng, 3)
    m0 = module.initial_moments_gaussian(mean, cov, states=names, v=1.5)
    expectation = gauss_hermite_moments(names, ["theta"], mean, cov, 40, {"v": 1.5})
    for k, name in enumerate(module.MOMENTS):
        expected = expectation(name)
        assert m0[k] == pytest.approx(expected, rel=1e-10, abs=1e-12), name


@pytest.mark.parametrize("seed", range(3))
def test_moments_of_two_correlated_angles_and_a_position_against_gauss_hermite(compile_python, seed):
    module = compile_python(TWO_ANGLES)
    rng = np.random.default_rng(10 + seed)
    mean = rng.normal(0, 2, 3)
    cov = random_covariance(rng, 3, 0.5)
    m0 = module.initial_moments_gaussian(mean, cov)
    expectation = gauss_hermite_moments(["x", "a", "b"], ["a", "b"], mean, cov, 48)
    for k, name in enumerate(module.MOMENTS):
        expected = expectation(name)
        assert m0[k] == pytest.approx(expected, rel=1e-10, abs=1e-12), name


POSITION_ANGLE = """
treeringc: 1
name: position_angle
states:
  x: x + cos(theta)
  theta: theta + w
disturbances:
  w: {dist: normal, mean: 0.1, std: 0.2}
dependent: [[x, theta]]
moments: [{order: 3, of: [x, cos(theta), sin(theta)]}]
"""


def gauss_legendre_box(mean, cov, points, reach=12):
    """The nodes (x, theta) and weights times the normal density of a tensor Gauss-Legendre rule on the box of
    `reach` standard deviations about the mean: the density itself is integrated (no whitening, unlike the
    Gauss-Hermite rules), and the mass beyond 12 standard deviations is below 1e-32."""
    nodes, weights = roots_legendre(points)
    sd = np.sqrt(np.diag(cov))
    axes = [m + reach * s * nodes for m, s in zip(mean, sd)]
    x, theta = np.meshgrid(*axes, indexing="ij")
    d = np.stack([x.ravel(), theta.ravel()]) - np.asarray(mean)[:, None]
    density = np.exp(-0.5 * np.einsum("in,ij,jn->n", d, np.linalg.inv(cov), d)) / (
        2 * np.pi * np.sqrt(np.linalg.det(cov)))
    w = np.outer(reach * sd[0] * weights, reach * sd[1] * weights).ravel() * density
    return w, lifted({"x": x.ravel(), "theta": theta.ravel()}, ["theta"])


def test_mixed_moments_against_gauss_legendre_quadrature(compile_python):
    """Every moment up to order 3 in x, cos(theta), sin(theta), by a 200 x 200 Gauss-Legendre rule on the
    density, converged: the 160 x 160 rule agrees to 1e-13 (scipy's adaptive dblquad at 1e-11 relative, which
    this test used, agreed with it to 2e-14 on every moment, at a hundred times the cost)."""
    module = compile_python(POSITION_ANGLE)
    rng = np.random.default_rng(7)
    for _ in range(2):
        mean = np.array([rng.normal(0, 2), rng.uniform(-4, 4)])
        cov = random_covariance(rng, 2, 0.5)
        m0 = module.initial_moments_gaussian(mean, cov)
        (w, variables), (w_coarse, coarse) = gauss_legendre_box(mean, cov, 200), gauss_legendre_box(mean, cov, 160)
        for k, name in enumerate(module.MOMENTS):
            value = float(np.sum(w * moment_values(name, variables)))
            converged = float(np.sum(w_coarse * moment_values(name, coarse)))
            assert abs(value - converged) <= 1e-13 * max(1.0, abs(value)), (name, value, converged)
            assert m0[k] == pytest.approx(value, rel=1e-9, abs=1e-11), name


# --- Monte Carlo of the car from a correlated start ---------------------------------------------------
N = 40_000
STEPS = 15


def car_paths(rng, mean, cov):
    xy_theta = rng.multivariate_normal(mean, cov, N)
    x, y, theta = xy_theta.T
    v = np.ones(N)
    for t in range(STEPS + 1):
        yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
        x, y = x + v * np.cos(theta), y + v * np.sin(theta)
        v = v + rng.beta(10, 1000, N)
        theta = theta + rng.normal(0.04, np.sqrt(0.03), N)


SPEC_POSE_MEAN = np.array([0.0, 0.0, 0.1])
SPEC_POSE_COV = np.array([[0.04, 0.01, 0.005], [0.01, 0.02, -0.004], [0.005, -0.004, 0.01]])


def test_car_from_the_joint_law_of_the_spec_against_monte_carlo(compile_python):
    module = compile_python(ROOT / "specs" / "dubins_gaussian.yaml")
    trajectory = module.propagate(module.initial_moments(), STEPS)
    z, name, t = worst_z(module, trajectory, car_paths(np.random.default_rng(21), SPEC_POSE_MEAN, SPEC_POSE_COV))
    assert z < Z_LIMIT, f"moment {name} at step {t} is off by {z:.1f} standard errors"


def test_car_from_a_runtime_mean_and_covariance_against_monte_carlo(compile_python):
    """Far from the origin, strongly correlated, heading spread wide: every moment and step."""
    module = compile_python(CORRELATED_DUBINS)
    mean = np.array([250.0, -40.0, 2.5])
    corr = np.array([[1.0, 0.8, -0.6], [0.8, 1.0, -0.3], [-0.6, -0.3, 1.0]])
    sd = np.array([1.5, 0.7, 0.4])
    cov = corr * np.outer(sd, sd)
    m0 = module.initial_moments_gaussian(mean, cov, states=["x", "y", "theta"], v=1.0)
    trajectory = module.propagate(m0, STEPS)
    z, name, t = worst_z(module, trajectory, car_paths(np.random.default_rng(22), mean, cov))
    assert z < Z_LIMIT, f"moment {name} at step {t} is off by {z:.1f} standard errors"


def test_the_default_states_are_every_declared_state_in_order(compile_python):
    module = compile_python(ROOT / "specs" / "dubins_gaussian.yaml")
    mean = np.array([0.0, 0.0, 1.0, 0.1])          # x, y, v, theta
    cov = np.zeros((4, 4))
    cov[np.ix_([0, 1, 3], [0, 1, 3])] = SPEC_POSE_COV
    np.testing.assert_allclose(module.initial_moments_gaussian(mean, cov), module.initial_moments(),
                               rtol=1e-14, atol=1e-16)
    # the same start, given in another order, with v as a point
    np.testing.assert_allclose(
        module.initial_moments_gaussian(SPEC_POSE_MEAN[[2, 1, 0]], SPEC_POSE_COV[np.ix_([2, 1, 0], [2, 1, 0])],
                                        states=["theta", "y", "x"], v=1.0),
        module.initial_moments(), rtol=1e-14, atol=1e-16)


def test_batch_axes(compile_python):
    module = compile_python(ROOT / "specs" / "dubins_gaussian.yaml")
    rng = np.random.default_rng(5)
    means = rng.normal(0, 1, (4, 3, 3))
    covs = np.stack([random_covariance(rng, 3) for _ in range(3)])       # broadcasts over the first axis
    batch = module.initial_moments_gaussian(means, covs, states=["x", "y", "theta"])
    assert batch.shape == (4, 3, len(module.MOMENTS))
    for i in range(4):
        for j in range(3):
            one = module.initial_moments_gaussian(means[i, j], covs[j], states=["x", "y", "theta"])
            np.testing.assert_array_equal(batch[i, j], one)


# --- the linear system: the Kalman recursion from the same correlated start --------------------------
MU0 = np.array([1.0, -0.5])
P0 = np.array([[0.4, 0.15], [0.15, 0.2]])


def test_linear_system_from_a_runtime_covariance_follows_kalman(compile_python):
    module = compile_python(ROOT / "specs" / "linear_gaussian.yaml")
    inputs = np.cos(np.arange(40) / 3.0)[:, None]
    trajectory = module.propagate(module.initial_moments_gaussian(MU0, P0), inputs=inputs)
    means, covs = kalman(MU0, P0, inputs[:, 0])
    np.testing.assert_allclose(module.mean(trajectory), means, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(module.covariance(trajectory), covs, rtol=1e-9, atol=1e-12)


def test_linear_system_from_a_joint_law_in_the_spec_follows_kalman(compile_python):
    text = (ROOT / "specs" / "linear_gaussian.yaml").read_text()
    start = text.index("initial:")
    end = text.index("moments:")
    text = text[:start] + ("initial:\n  start: {dist: mvnormal, of: [vel, pos], mean: [-0.5, 1.0],\n"
                           "          cov: [[0.2, 0.15], [0.15, 0.4]]}\n") + text[end:]
    module = compile_python(text)
    inputs = np.cos(np.arange(40) / 3.0)[:, None]
    trajectory = module.propagate(module.initial_moments(), inputs=inputs)
    means, covs = kalman(MU0, P0, inputs[:, 0])
    np.testing.assert_allclose(module.mean(trajectory), means, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(module.covariance(trajectory), covs, rtol=1e-9, atol=1e-12)


# --- mixtures ------------------------------------------------------------------------------------
MIXTURE = DUBINS.replace("""initial:
  x: 0
  y: 0
  v: 1
  theta: {dist: normal, mean: 0, std: 0.01}
""", """initial:
  v: 1
  pose:
    dist: mixture
    of: [theta, x, y]
    components:
      - {weight: 0.3, mean: [0.5, 1, 0], cov: [[0.01, 0, 0.002], [0, 0.04, 0.01], [0.002, 0.01, 0.02]]}
      - {weight: 0.7, mean: [-0.2, 0, 2], cov: [[0.02, 0.001, 0], [0.001, 0.01, 0], [0, 0, 0.03]]}
""")


def test_mixture_is_the_weighted_sum_of_its_normals_and_matches_monte_carlo(compile_python):
    module = compile_python(MIXTURE)
    components = [(0.3, [1, 0, 0.5], [[0.04, 0.01, 0], [0.01, 0.02, 0.002], [0, 0.002, 0.01]]),
                  (0.7, [0, 2, -0.2], [[0.01, 0, 0.001], [0, 0.03, 0], [0.001, 0, 0.02]])]
    expected = sum(w * module.initial_moments_gaussian(mean, cov, states=["x", "y", "theta"], v=1.0)
                   for w, mean, cov in components)
    np.testing.assert_allclose(module.initial_moments(), expected, rtol=1e-13, atol=1e-15)

    rng = np.random.default_rng(31)
    trajectory = module.propagate(module.initial_moments(), STEPS)

    def paths():
        pick = rng.random(N) < 0.3
        xy_theta = np.where(pick[:, None], rng.multivariate_normal(*components[0][1:], N),
                            rng.multivariate_normal(*components[1][1:], N))
        x, y, theta = xy_theta.T
        v = np.ones(N)
        for t in range(STEPS + 1):
            yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
            x, y = x + v * np.cos(theta), y + v * np.sin(theta)
            v = v + rng.beta(10, 1000, N)
            theta = theta + rng.normal(0.04, np.sqrt(0.03), N)

    z, name, t = worst_z(module, trajectory, paths())
    assert z < Z_LIMIT, f"moment {name} at step {t} is off by {z:.1f} standard errors"


# --- what is refused ------------------------------------------------------------------------------
def test_correlation_between_independent_states_is_an_error(compile_python):
    module = compile_python(ROOT / "specs" / "dubins.yaml")
    cov = np.diag([0.1, 0.1, 0.0, 0.01])
    module.initial_moments_gaussian(np.zeros(4), cov)       # independent: fine
    cov[0, 3] = cov[3, 0] = 0.01
    with pytest.raises(ValueError, match="correlates 'x' and 'theta'"):
        module.initial_moments_gaussian(np.zeros(4), cov)


def test_bad_calls(compile_python):
    module = compile_python(ROOT / "specs" / "dubins_gaussian.yaml")
    with pytest.raises(ValueError, match="length 3"):
        module.initial_moments_gaussian(np.zeros(4), np.eye(3), states=["x", "y", "theta"])
    with pytest.raises(ValueError, match="unknown states"):
        module.initial_moments_gaussian(np.zeros(1), np.eye(1), states=["z"])
    with pytest.raises(ValueError, match="twice"):
        module.initial_moments_gaussian(np.zeros(2), np.eye(2), states=["x", "x"])
    with pytest.raises(TypeError, match="both"):
        module.initial_moments_gaussian(np.zeros(3), np.eye(3), states=["x", "y", "theta"], x=1.0)
    with pytest.raises(ValueError, match="'pose' covers"):
        module.initial_moments_gaussian(np.zeros(2), np.eye(2), states=["x", "y"])
    with pytest.raises(ValueError, match="'pose' covers"):
        module.initial_moments(x=1.0)
    # all the states of the joint law as points: fine, and the same as a normal of covariance 0
    np.testing.assert_allclose(module.initial_moments(x=1.0, y=2.0, theta=0.5),
                               module.initial_moments_gaussian([1.0, 2.0, 0.5], np.zeros((3, 3)),
                                                               states=["x", "y", "theta"]), rtol=1e-15)


def test_a_non_normal_law_in_a_group_with_normal_states_needs_a_value(compile_python):
    text = DUBINS.replace("theta: {dist: normal, mean: 0, std: 0.01}", "theta: {dist: uniform, low: -0.1, high: 0.1}")
    module = compile_python(text + "dependent: [[x, theta]]\n")
    with pytest.raises(ValueError, match="not a normal one"):
        module.initial_moments_gaussian([0.0], [[1.0]], states=["x"])
    module.initial_moments_gaussian([0.0], [[1.0]], states=["x"], theta=0.1)
    # a normal law outside `states` enters the normal start with its mean and variance
    module = compile_python(CORRELATED_DUBINS)
    np.testing.assert_allclose(module.initial_moments_gaussian([0.0, 0.0], np.zeros((2, 2)), states=["x", "y"]),
                               module.initial_moments(), rtol=1e-14, atol=1e-17)


# --- floating point: how many digits survive where users run it -----------------------------------------
@pytest.mark.parametrize("mean, sd, rho, relative", [
    ((0.0, 0.0, 0.1), (0.2, 0.1, 0.1), 0.5, 1e-14),
    ((1e3, -1e3, 2.0), (1e-3, 1e-3, 1e-4), 0.9, 1e-14),      # far from the origin, tiny spreads
    ((1e5, 3e4, 50.0), (1.0, 2.0, 0.5), -0.7, 1e-14),         # very far, heading wound many times
])
def test_closed_forms_in_double_against_50_digits(compile_python, mean, sd, rho, relative):
    """The run-time closed forms, evaluated in double, against the same moments at 50 digits (mpmath) from
    the exact mean and covariance: relative errors of a few ulps, also far from the origin."""
    import sympy
    from treeringc.laws.gaussian import component_moment
    module = compile_python(CORRELATED_DUBINS)
    corr = np.array([[1, rho, rho / 2], [rho, 1, -rho / 3], [rho / 2, -rho / 3, 1]])
    cov = corr * np.outer(sd, sd)
    m = module.initial_moments_gaussian(np.array(mean), cov, states=["x", "y", "theta"], v=1.0)
    exact_mean = [sympy.Rational(repr(float(v))) for v in mean]
    exact_cov = [[sympy.Rational(repr(float(v))) for v in row] for row in cov]
    kinds = ("poly", "poly", "angle")
    for k, name in enumerate(module.MOMENTS):
        group, key = module._GROUP_FACTORS[k][0]       # (x, y, theta) is group 0, v (a point: 1) group 1
        if group != 0:
            continue
        exact = float(component_moment(kinds, key, exact_mean, exact_cov))
        assert m[k] == pytest.approx(exact, rel=relative, abs=1e-300), name


def test_tiny_heading_spread_keeps_absolute_accuracy(compile_python):
    """E[sin(theta)^2] = (1 - e^{-2 var} cos(2 mu)) / 2 at mu = 0 and var = 1e-18 cancels in double: the
    closed forms keep an absolute accuracy of about 1e-16 (the moment vector's own rounding: E[cos^2] = 1),
    not a relative one, for moments below 1e-16."""
    module = compile_python(CORRELATED_DUBINS)
    cov = np.diag([1e-16, 1e-16, 1e-18])
    m = module.initial_moments_gaussian(np.zeros(3), cov, states=["x", "y", "theta"], v=1.0)
    assert m[module.INDEX["sin(theta)^2"]] == pytest.approx(1e-18, abs=1e-16)
    assert m[module.INDEX["cos(theta)^2"]] == pytest.approx(1.0, abs=1e-16)
    assert m[module.INDEX["x^2"]] == pytest.approx(1e-16, rel=1e-15)


# --- with run-time parameters ---------------------------------------------------------------------
def test_normal_start_of_a_parametric_system_follows_kalman(compile_python):
    """The process noise depends on a parameter; the start is a correlated normal given at run time, and
    the other laws (none here) and `propagate` take the same params."""
    text = (ROOT / "specs" / "linear_gaussian.yaml").read_text().replace(
        "w_vel: {dist: normal, mean: 0.01, std: 0.05}", "w_vel: {dist: normal, mean: 0.01, std: sigma}")
    text = text.replace("constants: {dt: 0.1}", "constants: {dt: 0.1}\nparameters: {sigma: 0.05}")
    module = compile_python(text)
    inputs = np.cos(np.arange(40) / 3.0)[:, None]
    params = {"sigma": 0.2}
    m0 = module.initial_moments_gaussian(MU0, P0, params=params)
    trajectory = module.propagate(m0, inputs=inputs, params=params)
    from test_kalman import A, B, NOISE_MEAN
    mu, P, means, covs = MU0, P0, [MU0], [P0]
    for u in inputs[:, 0]:
        mu, P = A @ mu + B * u + NOISE_MEAN, A @ P @ A.T + np.diag([1e-4, 0.2**2])
        means.append(mu)
        covs.append(P)
    np.testing.assert_allclose(module.mean(trajectory), means, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(module.covariance(trajectory), covs, rtol=1e-9, atol=1e-12)


def test_a_parametric_law_in_a_group_with_normal_states(compile_python):
    """A state of the group outside `states` whose normal law depends on a parameter is not embedded in the
    normal start (its mean and variance are not numbers at compile time): it must be given as a point."""
    text = CORRELATED_DUBINS.replace("theta: {dist: normal, mean: 0, std: 0.01}",
                                     "theta: {dist: normal, mean: 0, std: s}")
    text = text.replace("disturbances:", "parameters: {s: 0.01}\ndisturbances:")
    module = compile_python(text)
    with pytest.raises(ValueError, match="not a normal one of fixed parameters"):
        module.initial_moments_gaussian([0.0, 0.0], np.eye(2), states=["x", "y"], params={"s": 0.1})
    point = module.initial_moments_gaussian([0.0, 0.0], np.eye(2), states=["x", "y"], theta=0.2,
                                            params={"s": 0.1})
    np.testing.assert_allclose(point[module.INDEX["cos(theta)"]], np.cos(0.2), rtol=1e-15)
    # the parametric law itself, for initial_moments: E[cos(theta)] = exp(-s^2 / 2)
    m0 = module.initial_moments(params={"s": 0.1})
    np.testing.assert_allclose(m0[module.INDEX["cos(theta)"]], np.exp(-0.005), rtol=1e-14)
