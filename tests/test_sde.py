"""Continuous-time specs (Ito SDEs): the exact step against closed forms (Van Loan's method, written here
with scipy), against a fine Euler-Maruyama Monte Carlo, and the Euler-Maruyama step's O(dt) bias."""
from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import ROOT, system_of
from montecarlo import Z_LIMIT, lifted, worst_z
from treeringc import NoClosureError, TreeringcError
from treeringc.cli import main
from treeringc.pipeline import Options
from treeringc.algebra.treering import Budget

scipy_linalg = pytest.importorskip("scipy.linalg")
scipy_integrate = pytest.importorskip("scipy.integrate")


def sde_spec(states: str, moments: str, dt: float = 0.1, discretise: str = "exact", wiener: str = "[W]",
             extra: str = "") -> str:
    return (f"treeringc: 1\nname: sde\ntime: {{continuous: true, dt: {dt}, discretise: {discretise}}}\n"
            f"wiener: {wiener}\nstates:\n{states}moments: {moments}\n{extra}")


def van_loan(F: np.ndarray, G: np.ndarray, dt: float):
    """Phi = expm(F dt) and Q = int_0^dt expm(F s) G G^T expm(F s)^T ds (Van Loan, 1978)."""
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -F
    M[:n, n:] = G @ G.T
    M[n:, n:] = F.T
    E = scipy_linalg.expm(M * dt)
    phi = E[n:, n:].T
    return phi, phi @ E[:n, n:]


def raw_moments(module, mean: np.ndarray, second: np.ndarray, names) -> np.ndarray:
    """The module's moment vector from E[z] and E[z z^T] of the variables `names`."""
    m = np.empty(len(module.MOMENTS))
    for k, moment in enumerate(module.MOMENTS):
        parts = []
        for part in moment.split("*"):
            base, _, power = part.partition("^")
            parts += [names.index(base)] * int(power or 1)
        m[k] = mean[parts[0]] if len(parts) == 1 else second[parts[0], parts[1]]
    return m


def check_linear_gaussian(module, F, G, dt, names, mean, cov, steps):
    """`steps` exact steps of the module against the Van Loan recursion of mean and second moments."""
    phi, Q = van_loan(F, G, dt)
    second = cov + np.outer(mean, mean)
    m = raw_moments(module, mean, second, names)
    trajectory = module.propagate(m, steps)
    worst = 0.0
    for t in range(steps + 1):
        expected = raw_moments(module, mean, second, names)
        scale = np.maximum(1.0, np.abs(expected))
        worst = max(worst, float(np.max(np.abs(trajectory[t] - expected) / scale)))
        mean, second = phi @ mean, phi @ second @ phi.T + Q
    return worst


OU = sde_spec("  x: {drift: 0.5 - 0.7*x, diffusion: {W: 0.3}}\n", "[x, x^2]", dt=0.25)


def test_ornstein_uhlenbeck_is_van_loan(compile_python):
    module = compile_python(OU)
    # the affine drift as a linear system in z = (x, 1)
    F = np.array([[-0.7, 0.5], [0.0, 0.0]])
    G = np.array([[0.3], [0.0]])
    phi, Q = van_loan(F, G, 0.25)
    for mean, var in ((0.0, 1.0), (3.0, 0.01), (-2.0, 4.0)):
        z_mean, z_second = np.array([mean, 1.0]), np.array([[var + mean ** 2, mean], [mean, 1.0]])
        m = np.array([mean, var + mean ** 2])
        out = module.step(m)
        assert abs(out[0] - (phi @ z_mean)[0]) < 1e-12
        assert abs(out[1] - (phi @ z_second @ phi.T + Q)[0, 0]) < 1e-12
    # and the textbook closed form of the OU process
    a, mu, sigma, dt = 0.7, 0.5 / 0.7, 0.3, 0.25
    out = module.step(np.array([2.0, 4.0 + 0.5]))
    mean = mu + (2.0 - mu) * np.exp(-a * dt)
    var = 0.5 * np.exp(-2 * a * dt) + sigma ** 2 / (2 * a) * (1 - np.exp(-2 * a * dt))
    assert abs(out[0] - mean) < 1e-12 and abs(out[1] - (var + mean ** 2)) < 1e-12


DOUBLE_INTEGRATOR = sde_spec("  p: {drift: v}\n  v: {diffusion: {W: 0.5}}\n", "[{order: 2, of: [p, v]}]",
                             dt=0.2)


def test_double_integrator_with_white_acceleration_is_van_loan(compile_python):
    module = compile_python(DOUBLE_INTEGRATOR)
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    G = np.array([[0.0], [0.5]])
    worst = check_linear_gaussian(module, F, G, 0.2, ["p", "v"], np.array([1.0, -0.5]),
                                  np.array([[0.2, 0.05], [0.05, 0.1]]), 50)
    assert worst < 1e-12
    # the closed form of the discrete white-noise-acceleration model
    phi, Q = van_loan(F, G, 0.2)
    dt, q = 0.2, 0.25
    np.testing.assert_allclose(Q, q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]]), rtol=1e-14)


def test_van_loan_over_a_long_horizon(compile_python):
    """1000 steps of the OU process: the exact step stays on the Van Loan recursion to ~1e-13."""
    module = compile_python(OU)
    F = np.array([[-0.7, 0.5], [0.0, 0.0]])
    G = np.array([[0.3], [0.0]])
    worst = check_linear_gaussian(module, F, G, 0.25, ["x", "1"], np.array([3.0, 1.0]),
                                  np.array([[0.5, 0.0], [0.0, 0.0]]), 1000)
    assert worst < 1e-12


def test_heading_diffusion_has_the_ito_terms(compile_python):
    """dtheta = sigma dW: E[cos theta_t] = e^(-sigma^2 t/2) cos theta_0 and
    E[cos^2 theta_t] = (1 + e^(-2 sigma^2 t) cos 2 theta_0) / 2, the Ito terms of the lift."""
    module = compile_python(sde_spec("  x: {drift: cos(theta)}\n  theta: {diffusion: {W: 0.4}}\n",
                                     "[cos(theta), cos(theta)^2, "
                                     "sin(theta)^2, cos(theta)*sin(theta)]", dt=0.5))
    theta0 = 0.7
    trajectory = module.propagate(module.initial_moments(x=0.0, theta=theta0), 10)
    t = 0.5 * np.arange(11)
    s2 = 0.4 ** 2
    column = {name: k for k, name in enumerate(module.MOMENTS)}
    np.testing.assert_allclose(trajectory[:, column["cos(theta)"]], np.exp(-s2 * t / 2) * np.cos(theta0),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(trajectory[:, column["cos(theta)^2"]],
                               (1 + np.exp(-2 * s2 * t) * np.cos(2 * theta0)) / 2, rtol=0, atol=1e-14)
    np.testing.assert_allclose(trajectory[:, column["cos(theta)*sin(theta)"]],
                               np.exp(-2 * s2 * t) * np.sin(2 * theta0) / 2, rtol=0, atol=1e-14)


def test_multiplicative_noise_is_geometric_brownian_motion(compile_python):
    """dx = mu x dt + s x dW: E[x_t] = x0 e^(mu t), E[x_t^2] = x0^2 e^((2 mu + s^2) t)."""
    module = compile_python(sde_spec("  x: {drift: 0.1*x, diffusion: {W: 0.3*x}}\n", "[x, x^2]", dt=0.5))
    trajectory = module.propagate(module.initial_moments(x=2.0), 20)
    t = 0.5 * np.arange(21)
    np.testing.assert_allclose(trajectory[:, 0], 2.0 * np.exp(0.1 * t), rtol=1e-14)
    np.testing.assert_allclose(trajectory[:, 1], 4.0 * np.exp((0.2 + 0.09) * t), rtol=1e-14)


# --- the car --------------------------------------------------------------------------------------------

def car(dt: float, discretise: str) -> str:
    return sde_spec("  x: {drift: cos(theta)}\n  y: {drift: sin(theta)}\n"
                    "  theta: {drift: 0.5, diffusion: {W: 0.5}}\n", "[{order: 2, of: [x, y]}]", dt=dt,
                    discretise=discretise, extra="initial:\n  x: {dist: normal, mean: 0, std: 0.1}\n"
                    "  y: 0\n  theta: {dist: normal, mean: 0.2, std: 0.1}\n")


def car_paths(rng, steps, substeps, samples, dt, offset=0.0):
    """Fine Euler-Maruyama sample paths of car(dt, ...) with x started at offset (t, lifted states)."""
    h = dt / substeps
    x = rng.normal(0.0, 0.1, samples) + offset
    y = np.zeros(samples)
    theta = rng.normal(0.2, 0.1, samples)
    yield 0, lifted({"x": x, "y": y, "theta": theta}, ("theta",))
    c, s, dw = np.empty(samples), np.empty(samples), np.empty(samples)
    for t in range(steps):
        for _ in range(substeps):      # in place: x += cos(theta) h, y += sin(theta) h, theta += ...
            np.cos(theta, out=c)
            np.sin(theta, out=s)
            c *= h
            s *= h
            x += c
            y += s
            rng.standard_normal(out=dw)
            dw *= 0.5 * np.sqrt(h)
            theta += dw
            theta += 0.5 * h
        yield t + 1, lifted({"x": x.copy(), "y": y.copy(), "theta": theta.copy()}, ("theta",))


def test_car_exact_step_matches_a_fine_euler_maruyama_monte_carlo(compile_python):
    """1e5 paths, dt/1000 substeps: every moment at every step within sampling error."""
    module = compile_python(car(0.2, "exact"))
    trajectory = module.propagate(module.initial_moments(), 2)
    z, name, t = worst_z(module, trajectory, car_paths(np.random.default_rng(20261215), 2, 1000, 100_000, 0.2))
    assert z < Z_LIMIT, f"{name} at t={t}: z={z:.2f}"


def test_euler_maruyama_bias_shrinks_like_dt(compile_python):
    """Propagated to T = 1.6, the Euler-Maruyama moments differ from the exact ones by O(dt)."""
    biases = []
    for dt in (0.2, 0.1, 0.05):
        exact, em = compile_python(car(dt, "exact")), compile_python(car(dt, "euler-maruyama"))
        steps = round(1.6 / dt)
        final_exact = exact.propagate(exact.initial_moments(), steps)[-1]
        final_em = em.propagate(em.initial_moments(), steps)[-1]
        common = [name for name in exact.MOMENTS if name in em.INDEX]
        assert {"x", "y", "x^2", "x*y", "y^2"} <= set(common)
        biases.append(max(abs(final_em[em.INDEX[n]] - final_exact[exact.INDEX[n]]) for n in common))
    ratios = [biases[0] / biases[1], biases[1] / biases[2]]
    assert all(1.7 < r < 2.3 for r in ratios), (biases, ratios)
    assert biases[-1] > 1e-4      # a real bias, not rounding


def test_euler_maruyama_is_the_discrete_system_written_by_hand(compile_python):
    """x + f dt + g dW with dW ~ normal(0, dt): the same moments as the discrete spec written by hand."""
    em = compile_python(car(0.1, "euler-maruyama"))
    by_hand = compile_python(
        "treeringc: 1\nname: by_hand\nstates:\n  x: x + 0.1*cos(theta)\n  y: y + 0.1*sin(theta)\n"
        "  theta: theta + 0.05 + 0.5*w\ndisturbances:\n  w: {dist: normal, mean: 0, var: 0.1}\n"
        "moments: [{order: 2, of: [x, y]}]\ninitial:\n  x: {dist: normal, mean: 0, std: 0.1}\n  y: 0\n"
        "  theta: {dist: normal, mean: 0.2, std: 0.1}\n")
    assert em.MOMENTS == by_hand.MOMENTS
    np.testing.assert_array_equal(em.propagate(em.initial_moments(), 10),
                                  by_hand.propagate(by_hand.initial_moments(), 10))
    assert "APPROXIMATION of the SDE" in " ".join(em.__doc__.split())
    assert em.DT == 0.1 and not hasattr(em, "rhs")


def test_rhs_integrated_by_solve_ivp_reproduces_the_exact_step(compile_python):
    module = compile_python(car(0.2, "exact"))
    m0 = module.initial_moments()
    solution = scipy_integrate.solve_ivp(lambda t, m: module.rhs(m), (0.0, 0.2), m0, method="DOP853",
                                         rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(solution.y[:, -1], module.step(m0), rtol=1e-11, atol=1e-13)
    assert module.rhs(np.stack([m0, m0])).shape == (2, len(m0))


def test_shipped_car_sde_in_every_target_is_exact(compile_python):
    """specs/car_sde.yaml (speed random walk + heading diffusion) against its own rhs under solve_ivp."""
    module = compile_python(ROOT / "specs" / "car_sde.yaml")
    m = module.initial_moments()
    solution = scipy_integrate.solve_ivp(lambda t, y: module.rhs(y), (0.0, 2.0), m, method="DOP853",
                                         rtol=1e-13, atol=1e-15, t_eval=np.linspace(0, 2.0, 21))
    np.testing.assert_allclose(module.propagate(m, 20), solution.y.T, rtol=1e-10, atol=1e-12)


# --- inputs, budgets, the CLI -----------------------------------------------------------------------------

def test_an_input_in_b_only_is_exact(compile_python):
    """dx = (u - x) dt + 0.5 dW, moment x: x' = e^-dt x + (1 - e^-dt) u."""
    module = compile_python(sde_spec("  x: {drift: u - x, diffusion: {W: 0.5}}\n", "[x]", dt=0.3,
                                     extra="inputs: [u]\n"))
    out = module.step(np.array([2.0]), np.array([5.0]))
    assert abs(out[0] - (np.exp(-0.3) * 2.0 + (1 - np.exp(-0.3)) * 5.0)) < 1e-14


def test_no_finite_closure_under_the_generator_names_the_growing_chain():
    text = sde_spec("  x: {drift: x^2, diffusion: {W: 1}}\n", "[x]")
    with pytest.raises(NoClosureError) as info:
        system_of(text, Options(budget=Budget(max_degree=20, max_seconds=20)))
    message = info.value.format()
    assert "x -> x^2 -> x^3" in message and "degree above 20" in message
    # at the drift that raises the degree (issue 30), no longer where x was requested
    assert message.startswith("test.yaml:6:14: error: the model has no finite moment closure: the drift of 'x' "
                              "contains x^2"), message


def test_basis_prints_the_moment_ode(tmp_path):
    path = tmp_path / "ou.yaml"
    path.write_text(OU)
    result = CliRunner().invoke(main, ["basis", str(path), "--raw"])     # the raw moments' ODE
    assert result.exit_code == 0, result.output
    assert "d/dt E[x] = 0.5 - 0.7*E[x]" in result.output   # the basis prints as a person writes
    assert "d/dt E[x^2] = 0.09 + E[x] - 1.4*E[x^2]" in result.output
    result = CliRunner().invoke(main, ["basis", str(path), "--format", "json", "--raw"])
    assert '"rhs"' in result.output and '"time_step": 0.25' in result.output


def test_verify_integrates_the_sde(tmp_path):
    result = CliRunner().invoke(main, ["verify", str(ROOT / "specs" / "car_sde.yaml"), "--steps", "5",
                                       "--samples", "5000"])
    assert result.exit_code == 0, result.output
    assert "PASS" in result.output


RHS_C_DRIVER = r"""
#include <stdio.h>
#include "{name}.h"
int main(void)
{{
    double m[{P}_N_MOMENTS], u[{P}_N_INPUTS > 0 ? {P}_N_INPUTS : 1], d[{P}_N_MOMENTS];
    size_t k;
    for (k = 0; k < {P}_N_MOMENTS; ++k) if (scanf("%lf", &m[k]) != 1) return 2;
    for (k = 0; k < {P}_N_INPUTS; ++k) if (scanf("%lf", &u[k]) != 1) return 2;
    {name}_rhs(m, u, d);
    for (k = 0; k < {P}_N_MOMENTS; ++k) printf("%.17g\n", d[k]);
    printf("%.17g\n", {P}_DT);
    return 0;
}}
"""

RHS_CPP_DRIVER = r"""
#include <cstdio>
#include "{name}.hpp"
int main()
{{
    double m[{name}::kNumMoments], u[{name}::kNumInputs > 0 ? {name}::kNumInputs : 1], d[{name}::kNumMoments];
    for (auto &v : m) if (std::scanf("%lf", &v) != 1) return 2;
    for (std::size_t k = 0; k < {name}::kNumInputs; ++k) if (std::scanf("%lf", &u[k]) != 1) return 2;
    {name}::rhs(m, u, d);
    for (double v : d) std::printf("%.17g\n", v);
    std::printf("%.17g\n", {name}::kTimeStep);
    return 0;
}}
"""


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_rhs_in_c_and_cpp_is_the_python_rhs(language, tmp_path, compile_python):
    import subprocess

    from c_harness import C_FLAGS, CXX_FLAGS, compile_cached, compiler, write_generated

    tool = compiler("gcc" if language == "c" else "g++")
    if tool is None:
        pytest.skip("no compiler")
    # inputs in b (d/dt E[y] = E[sin(theta)] + u + cos(u)); inputs in A: tests/test_sde_runtime_expm.py
    text = sde_spec("  x: {drift: cos(theta)}\n  y: {drift: sin(theta) + u + cos(u)}\n"
                    "  theta: {drift: 0.5, diffusion: {W: 0.5}}\n", "[x, y, cos(theta)^2]", extra="inputs: [u]\n")
    system = system_of(text)
    module = compile_python(text)
    write_generated(system, language, tmp_path)
    if language == "c":
        (tmp_path / "driver.c").write_text(RHS_C_DRIVER.format(name=system.name, P=system.name.upper()))
        command = [tool, *C_FLAGS, "-I", str(tmp_path), str(tmp_path / "sde.c"), str(tmp_path / "driver.c"), "-lm"]
    else:
        (tmp_path / "driver.cpp").write_text(RHS_CPP_DRIVER.format(name=system.name))
        command = [tool, *CXX_FLAGS, "-I", str(tmp_path), str(tmp_path / "driver.cpp")]
    compile_cached(command + ["-o", str(tmp_path / "driver")])
    rng = np.random.default_rng(3)
    m, u = rng.normal(size=system.n_moments), np.array([0.7])
    result = subprocess.run([str(tmp_path / "driver")], input=" ".join(f"{v:.17g}" for v in [*m, *u]),
                            capture_output=True, text=True, check=True)
    values = np.array([float(v) for v in result.stdout.split()])
    np.testing.assert_allclose(values[:-1], module.rhs(m, u), rtol=1e-15, atol=1e-15)
    assert values[-1] == 0.1


def test_a_parameter_in_an_exact_spec_is_its_run_time_exponential_and_euler_maruyama_takes_it(compile_python):
    """A parameter rate in the drift makes A(k): the exact step is the run-time exponential (issue 24; it was
    refused before), exp(-k dt) on the mean; Euler-Maruyama's step is 1 - k dt."""
    text = sde_spec("  x: {drift: -k*x, diffusion: {W: 0.5}}\n", "[x, x^2]", extra="parameters: {k: 0.7}\n")
    module = compile_python(text, Options(central=False))
    m = np.array([1.0, 1.5])
    for k in (0.5, 3.0):
        out = module.step(m, params={"k": k})
        decay = np.exp(-k * 0.1)
        np.testing.assert_allclose(out, [decay, decay ** 2 * 1.5 + 0.25 * (1 - decay ** 2) / (2 * k)], rtol=1e-14)
    module = compile_python(text.replace("discretise: exact", "discretise: euler-maruyama"))
    out = module.step(m, params={"k": 0.5})
    assert abs(out[0] - (1 - 0.05) * 1.0) < 1e-15
    assert abs(out[1] - ((1 - 0.05) ** 2 * 1.5 + 0.25 * 0.1)) < 1e-15


