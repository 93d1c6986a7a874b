"""Central coordinates (`central: true`): exact far from the origin, in Python, C and C++.

The reference for a system started far from the origin is the same system started at the origin, where
nothing cancels: translating the start moves the means and leaves every central moment unchanged, for these
three systems (the paper's car, the double integrator, the unicycle with inputs) whose dynamics do not
multiply positions. At the origin the central form, converted with to_raw, must equal the raw form; Monte
Carlo of hand-written simulators checks every central entry with z-scores; the laws' central moments are
checked against numerical integration (scipy).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import yaml

import c_harness as h
from conftest import ROOT, import_generated, system_of
from montecarlo import Z_LIMIT, lifted, worst_z_central
from treeringc import build_system, load_spec
from treeringc.pipeline import Options

STEPS = 100
FAR_TOL = 1e-10
ORIGIN_TOL = 1e-12
CENTRAL = Options(central=True)


# --- the three systems, started at the origin or far from it --------------------------------------------

def _normal(mean, std):
    return {"dist": "normal", "mean": mean, "std": std}


def _starts(name, offset, noise):
    """Initial laws of spec `name` with the positions moved by `offset` (noise None: the spec's spreads;
    otherwise a normal position spread of std `noise`)."""
    if name == "dubins":
        if noise is None:
            return {"x": offset, "y": offset}
        return {"x": _normal(offset, noise), "y": _normal(offset, noise)}
    if name == "linear_gaussian":
        return {"pos": _normal(offset, 1 if noise is None else noise)}
    if noise is None:
        return {"x": offset, "y": _normal(offset, 0.1)}
    return {"x": _normal(offset, noise), "y": _normal(offset, noise)}


def spec_text(name: str, offset: float = 0.0, noise=None, central: bool = True) -> str:
    data = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
    data["initial"].update(_starts(name, offset, noise))
    data["central"] = central
    return yaml.safe_dump(data, sort_keys=False)


SYSTEMS = ("dubins", "linear_gaussian", "unicycle_inputs")
# (offset, noise): the two settings, UTM-sized at the spec's spreads and 1e5 with a millimetre.
FAR = ((5e6, None), (1e5, 1e-3))


def inputs_for(module, steps=STEPS):
    if not module.INPUTS:
        return None
    t = np.arange(steps)
    return np.column_stack([np.sin(0.3 * t + i) for i in range(len(module.INPUTS))])


def run(module, steps=STEPS):
    u = inputs_for(module, steps)
    m0 = module.initial_moments()
    return module.propagate(m0, steps, u) if u is not None else module.propagate(m0, steps)


def covariance_error(actual, expected) -> float:
    """max |actual - expected| / sqrt(Var_a Var_b) over the entries of covariance matrices and steps."""
    variance = np.diagonal(expected, axis1=-2, axis2=-1)
    scale = np.sqrt(variance[..., :, None] * variance[..., None, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(scale > 0, np.abs(actual - expected) / np.where(scale > 0, scale, 1), np.abs(actual - expected))
    return float(np.max(relative))


@pytest.mark.parametrize("offset, noise", FAR, ids=["5e6", "1e5-1mm"])
@pytest.mark.parametrize("name", SYSTEMS)
def test_far_from_origin_python(compile_python, name, offset, noise):
    origin = compile_python(spec_text(name, 0.0, noise))
    far = compile_python(spec_text(name, offset, noise))
    assert far.COORDINATES == "central"
    at_origin, far_away = run(origin), run(far)
    error = covariance_error(far.covariance(far_away), origin.covariance(at_origin))
    assert error <= FAR_TOL, f"central covariance far from the origin is off by {error:.3g} (relative)"
    np.testing.assert_allclose(far.mean(far_away) - offset * _position_mask(far), origin.mean(at_origin),
                               rtol=0, atol=1e-9 * max(offset, 1.0))
    # The raw form of the same far system is what the central form repairs: it misses by far more.
    raw = compile_python(spec_text(name, offset, noise, central=False))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        raw_error = covariance_error(raw.covariance(run(raw)), origin.covariance(at_origin))
    assert raw_error > 1e-6, f"the raw form kept {raw_error:.3g}: this test would not see a cancellation"


def _position_mask(module) -> np.ndarray:
    return np.array([1.0 if v in ("x", "y", "pos") else 0.0 for v in module.MEAN_VARIABLES])


@pytest.mark.parametrize("name", SYSTEMS)
def test_origin_central_equals_raw(compile_python, name):
    raw = compile_python(ROOT / "specs" / f"{name}.yaml")
    central = compile_python(ROOT / "specs" / f"{name}.yaml", CENTRAL)
    raw_traj, central_traj = run(raw), run(central)
    converted = central.to_raw(central_traj)
    columns = [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]
    relative = np.abs(converted[:, columns] - raw_traj) / np.maximum(np.abs(raw_traj), 1e-300)
    assert np.max(relative) <= ORIGIN_TOL, f"to_raw(central) differs from raw by {np.max(relative):.3g}"
    back = central.from_raw(converted)
    np.testing.assert_allclose(back, central_traj, rtol=1e-9, atol=1e-12)


def test_point_start_has_zero_central_moments(compile_python):
    module = compile_python(ROOT / "specs" / "dubins.yaml", CENTRAL)
    m0 = module.initial_moments(x=5e6, y=-3.0, v=2.0, theta=0.25)
    for name, value in zip(module.MOMENTS, m0):
        expected = {"mean(x)": 5e6, "mean(y)": -3.0, "mean(v)": 2.0, "mean(cos(theta))": np.cos(0.25),
                    "mean(sin(theta))": np.sin(0.25)}.get(name, 0.0)
        assert value == expected, name
    batch = module.initial_moments(x=np.array([1.0, 5e6]), y=0.0, v=1.0, theta=0.0)
    assert batch.shape == (2, len(module.MOMENTS))


def test_initial_laws_give_central_moments_directly():
    """Each law's central moments against numerical integration of its density (scipy), far from 0."""
    stats = pytest.importorskip("scipy.stats")
    integrate = pytest.importorskip("scipy.integrate")
    text = """
treeringc: 1
name: laws
central: true
states: {a: a, b: b, c: c, d: d, e: e}
initial:
  a: {dist: uniform, low: 4999999.5, high: 5000000.25}
  b: {dist: gamma, shape: 2.5, scale: 0.3}
  c: {dist: laplace, loc: 100000, scale: 0.002}
  d: {dist: beta, alpha: 2, beta: 5}
  e: {dist: normal, mean: 5000000, std: 0.001}
moments: [{order: 4, of: [a]}, {order: 4, of: [b]}, {order: 4, of: [c]}, {order: 4, of: [d]}, {order: 4, of: [e]}]
"""
    # (mean, the law of x - location): doubles cannot hold x - 5e6 to more than 6 digits at a millimetre
    # spread, so the reference integrates the density of the deviation, whose moments are the central ones
    laws = {"a": (4999999.875, stats.uniform(-0.375, 0.75)), "b": (0.75, stats.gamma(2.5, scale=0.3)),
            "c": (1e5, stats.laplace(0, 0.002)), "d": (2 / 7, stats.beta(2, 5)), "e": (5e6, stats.norm(0, 0.001))}
    system = system_of(text)
    values = {}
    for s in system.initial_states:
        values.update({(s.name, k): v for (k,), v in zip(s.needed, s.law_values)})
    for name, (location, law) in laws.items():
        assert values[(name, 1)] == pytest.approx(location, rel=1e-15)
        mean = law.mean()
        for k in (2, 3, 4):
            low, high = law.ppf(1e-15), law.ppf(1 - 1e-15)
            centre = law.median()
            expected = sum(integrate.quad(lambda x: (x - mean) ** k * law.pdf(x), a, b, epsabs=0, limit=200)[0]
                           for a, b in ((low, centre), (centre, high)))
            scale = law.std() ** k
            assert abs(values[(name, k)] - expected) <= 1e-7 * scale, (name, k, values[(name, k)], expected)


# --- Monte Carlo on the central entries -----------------------------------------------------------------

N = 40_000
MC_STEPS = 15


def test_monte_carlo_dubins_far_from_origin(compile_python):
    """The car at 1e5 with a millimetre position noise: every central entry against Monte Carlo."""
    module = compile_python(spec_text("dubins", 1e5, 1e-3))
    trajectory = module.propagate(module.initial_moments(), MC_STEPS)
    rng = np.random.default_rng(11)

    def simulate():
        x, y = rng.normal(1e5, 1e-3, N), rng.normal(1e5, 1e-3, N)
        v, theta = np.ones(N), rng.normal(0, 0.01, N)
        for t in range(MC_STEPS + 1):
            yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
            x, y = x + v * np.cos(theta), y + v * np.sin(theta)
            v = v + rng.beta(10, 1000, N)
            theta = theta + rng.normal(0.04, np.sqrt(0.03), N)

    z, name, t = worst_z_central(module, trajectory, simulate())
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


def test_the_central_oracle_catches_a_wrong_entry(compile_python):
    """worst_z_central must be able to fail: Var[y] 10 % off at step 1, far from the origin (1e5 m; 1e-4 m^2,
    from the heading's 0.01 rad spread), which must stand out against the Monte Carlo error (1 % would not:
    that is within the noise of 40000 samples)."""
    module = compile_python(spec_text("dubins", 1e5, 1e-3))
    trajectory = module.propagate(module.initial_moments(), 3)
    rng = np.random.default_rng(13)

    def simulate():
        x, y = rng.normal(1e5, 1e-3, N), rng.normal(1e5, 1e-3, N)
        v, theta = np.ones(N), rng.normal(0, 0.01, N)
        for t in range(4):
            yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
            x, y = x + v * np.cos(theta), y + v * np.sin(theta)
            v = v + rng.beta(10, 1000, N)
            theta = theta + rng.normal(0.04, np.sqrt(0.03), N)

    wrong = trajectory.copy()
    wrong[1, module.INDEX["C[y^2]"]] *= 1.1
    z, name, t = worst_z_central(module, wrong, simulate())
    assert z > 2 * Z_LIMIT and (name, t) == ("C[y^2]", 1), (z, name, t)
    z, _, _ = worst_z_central(module, trajectory, simulate())
    assert z < Z_LIMIT


def test_monte_carlo_unicycle_with_inputs(compile_python):
    module = compile_python(ROOT / "specs" / "unicycle_inputs.yaml", CENTRAL)
    inputs = np.column_stack([np.linspace(-1, 1, MC_STEPS), np.sin(np.arange(MC_STEPS))])
    trajectory = module.propagate(module.initial_moments(), MC_STEPS, inputs)
    rng = np.random.default_rng(12)
    dt = 0.1

    def simulate():
        x, y = np.zeros(N), rng.normal(0, 0.1, N)
        v, theta = rng.uniform(0.9, 1.1, N), rng.normal(0.3, 0.2, N)
        for t in range(MC_STEPS + 1):
            yield t, lifted({"x": x, "y": y, "v": v, "theta": theta}, ["theta"])
            if t == MC_STEPS:
                return
            u_v, u_theta = inputs[t]
            x, y = x + dt * v * np.cos(theta), y + dt * v * np.sin(theta)
            v = v + dt * u_v + rng.normal(0, 0.05, N)
            theta = theta + dt * u_theta + rng.uniform(-0.05, 0.05, N)

    z, name, t = worst_z_central(module, trajectory, simulate())
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


def test_monte_carlo_polynomial_chain(compile_python):
    """Non-Gaussian noise and products of states: third to sixth central moments."""
    module = compile_python(ROOT / "specs" / "polynomial_chain.yaml", CENTRAL)
    trajectory = module.propagate(module.initial_moments(), MC_STEPS)
    rng = np.random.default_rng(13)

    def simulate():
        p, q, r = rng.normal(1, 0.3, N), rng.exponential(1 / 4, N), np.zeros(N)
        for t in range(MC_STEPS + 1):
            yield t, {"p": p, "q": q, "r": r}
            w_r = rng.choice([-0.1, 0.0, 0.2], p=[0.3, 0.5, 0.2], size=N)
            p, q, r = (0.9 * p + rng.laplace(0.1, 0.2, N), 0.8 * q + 0.1 * p ** 2 + rng.gamma(2, 0.05, N),
                       0.7 * r + 0.1 * p * q + w_r)

    z, name, t = worst_z_central(module, trajectory, simulate())
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


def test_linear_gaussian_central_is_kalman(compile_python):
    from test_kalman import kalman

    module = compile_python(spec_text("linear_gaussian", 5e6, None))
    inputs = np.sin(np.arange(60) / 5.0)[:, None]
    trajectory = module.propagate(module.initial_moments(), inputs=inputs)
    means, covs = kalman(np.array([5e6, 2.0]), np.diag([1.0, 0.25]), inputs[:, 0])
    np.testing.assert_allclose(module.mean(trajectory), means, rtol=1e-15, atol=0)
    np.testing.assert_allclose(module.covariance(trajectory), covs, rtol=1e-13, atol=1e-16)


# --- the raw form's warning -----------------------------------------------------------------------------

def test_raw_covariance_warns_far_from_origin_once_per_call_site(compile_python):
    raw = compile_python(spec_text("linear_gaussian", 5e6, 1e-3, central=False))
    trajectory = run(raw, 5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        for _ in range(3):
            raw.covariance(trajectory)       # one call site: one warning
        raw.halfspace_risk(trajectory, np.array([1.0, 0.0]), -5e6)
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 2, messages
    assert "central: true" in messages[0] and "8 significant digits" in messages[0]
    assert all(w.filename == __file__ for w in caught), [w.filename for w in caught]


def test_no_warning_where_nothing_cancels(compile_python):
    raw = compile_python(ROOT / "specs" / "linear_gaussian.yaml")
    central = compile_python(spec_text("linear_gaussian", 5e6, 1e-3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        raw.covariance(run(raw))
        central.covariance(run(central))
        central.halfspace_risk(run(central), np.array([1.0, 0.0]), -5e6)


# --- selecting the form -----------------------------------------------------------------------------------

def test_spec_key_and_flag_override():
    """`central:` in the spec chooses; the options override it; said by neither, the default is central."""
    text = spec_text("linear_gaussian")
    assert system_of(text, Options()).central
    assert not system_of(text, Options(central=False)).central
    raw_spec = spec_text("linear_gaussian", central=False)
    assert "central: false" in raw_spec and not system_of(raw_spec, Options()).central
    assert system_of(raw_spec, CENTRAL).central
    default = build_system(load_spec(str(ROOT / "specs" / "linear_gaussian.yaml")))     # no `central:` key
    assert default.central
    assert not system_of(ROOT / "specs" / "linear_gaussian.yaml", Options(central=False)).central


def test_central_names_cannot_collide_with_raw_names():
    system = system_of(ROOT / "specs" / "dubins.yaml", CENTRAL)
    assert all(n.startswith("mean(") or n.startswith("C[") for n in system.moments)
    assert set(system.moments).isdisjoint(system.raw_moments)


# --- C and C++: far from the origin, and the conversions ---------------------------------------------

CONVERSION_C = r"""
#include <stdio.h>
#include "{name}.h"
int main(void)
{{
    double m[{P}_N_MOMENTS], r[{P}_N_MOMENTS];
    size_t k;
    for (;;) {{
        for (k = 0; k < {P}_N_MOMENTS; ++k) if (scanf("%lf", &m[k]) != 1) return 0;
        {name}_to_raw(m, r);
        printf("raw");
        for (k = 0; k < {P}_N_MOMENTS; ++k) printf(" %.17g", r[k]);
        printf("\n");
        {name}_from_raw(r, r);
        printf("back");
        for (k = 0; k < {P}_N_MOMENTS; ++k) printf(" %.17g", r[k]);
        printf("\n");
    }}
}}
"""

CONVERSION_CPP = r"""
#include <cstdio>
#include "{name}.hpp"
int main()
{{
    constexpr std::size_t n = {name}::kNumMoments;
    double m[n], r[n];
    for (;;) {{
        for (std::size_t k = 0; k < n; ++k) if (std::scanf("%lf", &m[k]) != 1) return 0;
        {name}::to_raw(m, r);
        std::printf("raw");
        for (std::size_t k = 0; k < n; ++k) std::printf(" %.17g", r[k]);
        std::printf("\n");
        {name}::from_raw(r, r);
        std::printf("back");
        for (std::size_t k = 0; k < n; ++k) std::printf(" %.17g", r[k]);
        std::printf("\n");
    }}
}}
"""


def _build(language, system, problem, directory):
    tool = h.compiler("gcc" if language == "c" else "g++")
    if tool is None:
        pytest.skip(f"no {language} compiler")
    if language == "c":
        return h.build_c(system, problem, directory, tool)
    return h.build_cpp(system, problem, directory, tool)


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("name", SYSTEMS)
def test_far_from_origin_c_family(tmp_path, language, name):
    offset, noise = FAR[0]
    origin_system = system_of(spec_text(name, 0.0, noise))
    far_system = system_of(spec_text(name, offset, noise))
    origin = import_generated(origin_system, tmp_path)
    far = import_generated(far_system, tmp_path)
    u = inputs_for(far)
    u = np.zeros((STEPS, 0)) if u is None else u
    far_traj = run(far)
    batch_rows = np.arange(0, STEPS, 7)
    problem = h.Problem(np.zeros(len(far_system.declared_states)), far.initial_moments(), u,
                        far_traj[batch_rows], u[batch_rows])
    result = h.run(_build(language, far_system, problem, tmp_path / language), problem)
    at_origin = run(origin)
    error = covariance_error(far.covariance(result["propagate"]), origin.covariance(at_origin))
    assert error <= FAR_TOL, f"{language} propagate: covariance off by {error:.3g}"
    error = covariance_error(far.covariance(result["batch"]), origin.covariance(at_origin[batch_rows + 1]))
    assert error <= FAR_TOL, f"{language} step_batch: covariance off by {error:.3g}"


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("name", SYSTEMS)
def test_origin_central_equals_raw_c_family(tmp_path, language, name):
    import subprocess

    path = ROOT / "specs" / f"{name}.yaml"
    raw_system, central_system = system_of(path), system_of(path, CENTRAL)
    raw, central = import_generated(raw_system, tmp_path), import_generated(central_system, tmp_path)
    u = inputs_for(raw)
    u = np.zeros((STEPS, 0)) if u is None else u
    m0 = central.initial_moments()
    problem = h.Problem(np.zeros(len(central_system.declared_states)), m0, u, m0[None, :], u[:1])
    directory = tmp_path / language
    result = h.run(_build(language, central_system, problem, directory), problem)
    tool = h.compiler("gcc" if language == "c" else "g++")
    source = directory / f"convert.{language}"
    driver = CONVERSION_C if language == "c" else CONVERSION_CPP
    source.write_text(driver.format(name=central_system.name, P=central_system.name.upper()))
    files = [str(source)] + ([str(directory / f"{central_system.name}.c")] if language == "c" else [])
    flags = h.C_FLAGS if language == "c" else h.CXX_FLAGS
    h.compile_cached([tool, *flags, "-O2", "-I", str(directory), *files, "-o", str(directory / "convert"), "-lm"])
    text = " ".join(repr(float(v)) for v in result["propagate"].ravel())
    output = subprocess.run([str(directory / "convert")], input=text, capture_output=True, text=True, check=True)
    rows = {"raw": [], "back": []}
    for line in output.stdout.splitlines():
        tag, *values = line.split()
        rows[tag].append([float(v) for v in values])
    converted = np.array(rows["raw"])
    raw_traj = run(raw)
    columns = [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]
    relative = np.abs(converted[:, columns] - raw_traj) / np.maximum(np.abs(raw_traj), 1e-300)
    assert np.max(relative) <= ORIGIN_TOL, f"{language}: to_raw(central) differs from raw by {np.max(relative):.3g}"
    np.testing.assert_allclose(np.array(rows["back"]), result["propagate"], rtol=1e-9, atol=1e-12)


def test_parameters_in_central_coordinates(compile_python):
    """A parameter inside the dynamics (tests/test_central_params.py has the full checks)."""
    text = spec_text("linear_gaussian").replace("constants:\n", "parameters:\n  k: 0.98\nconstants:\n", 1)
    text = text.replace("0.98*vel", "k*vel")
    assert "k*vel" in text and "parameters" in text
    central = compile_python(text)
    raw = compile_python(text, Options(central=False))
    u = inputs_for(raw, 30)
    converted = central.to_raw(central.propagate(central.initial_moments(), 30, u, params={"k": 0.9}))
    expected = raw.propagate(raw.initial_moments(), 30, u, params={"k": 0.9})
    np.testing.assert_allclose(converted[:, [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]], expected,
                               rtol=1e-12, atol=1e-300)


def test_euler_maruyama_in_central_coordinates_equals_raw_at_the_origin(compile_python):
    text = (ROOT / "specs" / "car_sde.yaml").read_text().replace("discretise: exact", "discretise: euler-maruyama")
    assert "euler-maruyama" in text
    raw, central = compile_python(text), compile_python(text, CENTRAL)
    raw_traj, central_traj = run(raw, 30), run(central, 30)
    converted = central.to_raw(central_traj)[:, [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]]
    np.testing.assert_allclose(converted, raw_traj, rtol=1e-10, atol=1e-12)


def test_an_entry_without_every_lifted_variable(compile_python):
    """cos(theta)^3 alone: sin(theta) has no mean in the basis, which the conversions must not read."""
    text = """
treeringc: 1
name: cube
states: {theta: theta, z: z + cos(theta) + w}
disturbances: {w: {dist: normal, mean: 0.1, std: 0.2}}
initial: {theta: {dist: normal, mean: 0.7, std: 0.1}, z: 0}
moments: ["cos(theta)^3"]
"""
    raw, central = compile_python(text), compile_python(text, CENTRAL)
    assert central.MOMENTS == ("C[cos(theta)^3]", "mean(cos(theta))", "C[cos(theta)^2]")
    converted = central.to_raw(central.propagate(central.initial_moments(), 20))
    np.testing.assert_allclose(converted[:, [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]],
                               raw.propagate(raw.initial_moments(), 20), rtol=1e-12, atol=1e-15)
