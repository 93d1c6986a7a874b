"""Joint initial laws (mvnormal, mixture) and initial_moments_gaussian in central coordinates, in Python, C, C++.

At the origin the central start, converted by to_raw, equals the raw one (1e-12), and so does the trajectory;
far from the origin the central start and trajectory equal the origin-started ones but for the means (1e-10;
the central moments of a normal come straight from its covariance, so no large number enters them); the
compile-time central moments of the laws are checked against the binomial expansion over the raw moments at 50
digits; Monte Carlo with numpy's multivariate normal samples checks every central entry and step.
"""
from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy

import c_harness as h
from conftest import ROOT, import_generated, system_of
from montecarlo import Z_LIMIT, worst_z_central
from test_gaussian_c import SPECS as C_SPECS, a_start, build, python_reference, run
from test_gaussian_start import CORRELATED_DUBINS, MIXTURE, SPEC_POSE_COV, SPEC_POSE_MEAN, TWO_ANGLES, car_paths
from treeringc.pipeline import Options

CENTRAL = Options(central=True)
STEPS = 100
POSE = ("x", "y", "theta")
MEAN = np.array([0.3, -0.2, 0.7])
COV = np.array([[0.05, 0.01, 0.004], [0.01, 0.03, -0.006], [0.004, -0.006, 0.02]])
SPECS = {"dubins_gaussian": ROOT / "specs" / "dubins_gaussian.yaml", "mixture": MIXTURE,
         "correlated_dubins": CORRELATED_DUBINS, "two_angles": TWO_ANGLES}


def relative(actual, expected):
    """Largest error relative to max(|value|, 1% of the largest |value| of that column over the rows)."""
    expected = np.atleast_2d(expected)
    scale = np.maximum(np.abs(expected), np.abs(expected).max(axis=0, keepdims=True) * 1e-2)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(np.atleast_2d(actual) - expected) / scale))


def _pair(spec, compile_python):
    raw, central = compile_python(spec), compile_python(spec, CENTRAL)
    return raw, central, [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]


@pytest.mark.parametrize("name", sorted(SPECS))
def test_spec_laws_at_the_origin_equal_raw(name, compile_python):
    raw, central, columns = _pair(SPECS[name], compile_python)
    point = {"x": 0.3, "a": 0.2, "b": -0.1} if name == "two_angles" else {}
    r0, c0 = raw.initial_moments(**point), central.initial_moments(**point)
    assert relative(central.to_raw(c0)[columns], r0) <= 1e-12
    rt, ct = raw.propagate(r0, STEPS), central.propagate(c0, STEPS)
    assert relative(central.to_raw(ct)[:, columns], rt) <= 1e-12


@pytest.mark.parametrize("name", ["dubins_gaussian", "correlated_dubins"])
def test_gaussian_start_at_the_origin_equals_raw(name, compile_python):
    raw, central, columns = _pair(SPECS[name], compile_python)
    r0 = raw.initial_moments_gaussian(MEAN, COV, POSE, v=1.0)
    c0 = central.initial_moments_gaussian(MEAN, COV, POSE, v=1.0)
    assert relative(central.to_raw(c0)[columns], r0) <= 1e-12
    assert relative(central.to_raw(central.propagate(c0, STEPS))[:, columns], raw.propagate(r0, STEPS)) <= 1e-12
    # the covariance of the start is the one given
    np.testing.assert_allclose(central.covariance(c0), COV[:2, :2], rtol=1e-15, atol=0)


@pytest.mark.parametrize("offset, scale", [(5e6, 1.0), (1e5, 1e-3)], ids=["5e6", "1e5-1mm"])
def test_gaussian_start_far_from_the_origin(offset, scale, compile_python):
    """Started at (offset, offset) with the covariance scaled (1e-3: millimetre positions), every central
    moment equals the origin start's at t = 0, and the covariance over 100 steps to 1e-10."""
    module = compile_python(SPECS["correlated_dubins"], CENTRAL)
    cov = COV.copy()
    cov[:2, :] *= scale
    cov[:, :2] *= scale
    origin = module.initial_moments_gaussian(MEAN, cov, POSE, v=1.0)
    far = module.initial_moments_gaussian(MEAN + [offset, offset, 0.0], cov, POSE, v=1.0)
    central_columns = [k for k, n in enumerate(module.MOMENTS) if n.startswith("C[")]
    np.testing.assert_array_equal(far[central_columns], origin[central_columns])
    at_origin, far_away = module.propagate(origin, STEPS), module.propagate(far, STEPS)
    c0, c1 = module.covariance(at_origin), module.covariance(far_away)
    variance = np.diagonal(c0, axis1=-2, axis2=-1)
    error = np.max(np.abs(c1 - c0) / np.sqrt(variance[..., :, None] * variance[..., None, :]))
    assert error <= 1e-10, f"covariance far from the origin off by {error:.3g}"


def test_mixture_far_from_the_origin_keeps_its_spread(compile_python):
    """A mixture at 5e6 with millimetre components: its central moments come from the components' offsets
    from the mixture mean, computed exactly, so they equal the same mixture's at the origin."""
    def mixture_at(offset):
        return MIXTURE.replace(
            "{weight: 0.3, mean: [0.5, 1, 0], cov: [[0.01, 0, 0.002], [0, 0.04, 0.01], [0.002, 0.01, 0.02]]}",
            f"{{weight: 0.3, mean: [0.5, {offset + 0.001!r}, {offset!r}], "
            "cov: [[0.01, 0, 1e-6], [0, 4e-8, 1e-8], [1e-6, 1e-8, 2e-8]]}").replace(
            "{weight: 0.7, mean: [-0.2, 0, 2], cov: [[0.02, 0.001, 0], [0.001, 0.01, 0], [0, 0, 0.03]]}",
            f"{{weight: 0.7, mean: [-0.2, {offset!r}, {offset + 0.002!r}], "
            "cov: [[0.02, 1e-6, 0], [1e-6, 1e-8, 0], [0, 0, 3e-8]]}")
    far, origin = compile_python(mixture_at(5e6), CENTRAL), compile_python(mixture_at(0.0), CENTRAL)
    assert "4e-8" in mixture_at(0.0) and "3e-8" in mixture_at(0.0)
    f0, o0 = far.initial_moments(), origin.initial_moments()
    columns = [k for k, n in enumerate(far.MOMENTS) if n.startswith("C[")]
    np.testing.assert_allclose(f0[columns], o0[columns], rtol=1e-14, atol=0)
    assert far.covariance(f0)[0, 0] == pytest.approx(0.3 * 4e-8 + 0.7 * 1e-8 + 0.21 * 0.001 ** 2, rel=1e-14)
    ft, ot = far.propagate(f0, STEPS), origin.propagate(o0, STEPS)
    np.testing.assert_allclose(far.covariance(ft), origin.covariance(ot), rtol=1e-10, atol=0)


def test_compile_time_central_moments_against_the_binomial_expansion():
    """joint_central_moment (rotation by the mean angle, exact mixture offsets) against the binomial
    expansion over raw joint moments at 50 digits, where nothing is large (means near 0)."""
    from treeringc.algebra.central import joint_central_moment, sub_indices
    from treeringc.laws.gaussian import GaussianComponent, JointLaw, joint_moment, keys_of
    R = sympy.Rational
    kinds = ("poly", "angle", "poly")
    cov = ((R(2, 10), R(5, 100), R(1, 100)), (R(5, 100), R(1, 10), R(-2, 100)), (R(1, 100), R(-2, 100), R(3, 10)))
    other = ((R(1, 10), 0, 0), (0, R(2, 10), 0), (0, 0, R(1, 10)))
    laws = [JointLaw("g", "mvnormal", ("x", "t", "y"), (GaussianComponent(1, (R(3, 10), R(7, 10), R(-1, 2)), cov),),
                     None),
            JointLaw("g", "mixture", ("x", "t", "y"), (GaussianComponent(R(1, 3), (R(3, 10), R(7, 10), R(-1, 2)), cov),
                                                       GaussianComponent(R(2, 3), (R(1, 10), R(-1, 5), R(1, 2)), other)),
                     None)]
    for law in laws:
        with mpmath.workdps(50):
            mean = [joint_moment(law, kinds, tuple(int(i == p) for i in range(4))) for p in range(4)]
            for key in keys_of(kinds, 4):
                if sum(key) < 2:
                    continue
                expected = mpmath.mpf(0)
                for beta in sub_indices(key):
                    c = mpmath.mpf(1)
                    for e, b, mu in zip(key, beta, mean):
                        c *= mpmath.binomial(e, b) * (-mu) ** (e - b)
                    expected += c * (joint_moment(law, kinds, beta) if any(beta) else 1)
                actual = joint_central_moment(law, kinds, key)
                assert abs(actual - expected) <= mpmath.mpf(10) ** -40, (law.family, key)


def test_monte_carlo_car_from_a_far_correlated_start(compile_python):
    """Every central entry against numpy's multivariate normal samples, at 1e5 with centimetre positions."""
    module = compile_python(CORRELATED_DUBINS, CENTRAL)
    mean = np.array([1e5, -1e5, 2.5])
    sd = np.array([0.01, 0.02, 0.3])
    cov = np.array([[1.0, 0.8, -0.6], [0.8, 1.0, -0.3], [-0.6, -0.3, 1.0]]) * np.outer(sd, sd)
    trajectory = module.propagate(module.initial_moments_gaussian(mean, cov, POSE, v=1.0), 15)
    z, name, t = worst_z_central(module, trajectory, car_paths(np.random.default_rng(41), mean, cov))
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


def test_monte_carlo_car_from_the_joint_law_of_the_spec(compile_python):
    module = compile_python(SPECS["dubins_gaussian"], CENTRAL)
    trajectory = module.propagate(module.initial_moments(), 15)
    z, name, t = worst_z_central(module, trajectory, car_paths(np.random.default_rng(42), SPEC_POSE_MEAN,
                                                               SPEC_POSE_COV))
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("name", sorted(C_SPECS))
def test_c_and_cpp_central_gaussian_start_agrees_with_python(tmp_path, name, language):
    system = system_of(C_SPECS[name], CENTRAL)
    python = import_generated(system, tmp_path)
    executable = build(system, language, tmp_path / language)
    rng = np.random.default_rng(sum(name.encode()) + 1)
    for _ in range(2):
        mean, cov, rest = a_start(system, rng)
        rows = run(executable, mean, cov, rest)
        assert rows["code"][0] == 0
        assert relative(rows["gaussian"], python_reference(system, python, mean, cov, rest)) <= 1e-12
        if system.initial_default is not None:
            assert relative(rows["default"], python.initial_moments()) <= 1e-12
    # far from the origin, the C central moments of the start do not depend on the offset
    start = system.gaussian_start
    shift = np.array([5e6 if not system.initial_states[i].is_angle else 0.0 for i in start.states])
    far = run(executable, mean + shift, cov, rest)["gaussian"]
    columns = [k for k, n in enumerate(system.moments) if n.startswith("C[")]
    np.testing.assert_array_equal(far[columns], rows["gaussian"][columns])


DUAL_DRIVER = r"""
#include <cmath>
#include <cstdio>
#include "{name}.hpp"
namespace ad {{
""" + h.DUAL_CORE + r"""inline Dual operator/(Dual a, Dual b) {{ return Dual(a.v / b.v, (a.d * b.v - a.v * b.d) / (b.v * b.v)); }}
inline bool operator<(Dual a, Dual b) {{ return a.v < b.v; }}
inline bool operator>(Dual a, Dual b) {{ return a.v > b.v; }}
inline Dual exp(Dual a) {{ return Dual(std::exp(a.v), std::exp(a.v) * a.d); }}
inline Dual expm1(Dual a) {{ return Dual(std::expm1(a.v), std::exp(a.v) * a.d); }}
}}  // namespace ad
namespace P = {name};

int main()
{{
    const std::size_t k = P::kNumGaussian;
    ad::Dual mean[16], cov[256], m[P::kNumMoments];
    ad::Dual rest[4] = {{1.0, 1.0, 1.0, 1.0}};
    for (std::size_t i = 0; i < k; ++i) {{ double x; if (std::scanf("%lf", &x) != 1) return 2; mean[i] = x; }}
    for (std::size_t i = 0; i < k * k; ++i) {{ double x; if (std::scanf("%lf", &x) != 1) return 2; cov[i] = x; }}
    cov[k * k - 1].d = 1.0;     /* d / d Var[last state] */
    const int code = P::initial_moments_gaussian<ad::Dual>(mean, cov, P::kNumRest ? rest : nullptr, m);
    std::printf("code %d\nvalue", code);
    for (const auto &x : m) std::printf(" %.17g", x.v);
    std::printf("\nderivative");
    for (const auto &x : m) std::printf(" %.17g", x.d);
    std::printf("\n");
    return 0;
}}
"""


def test_cpp_central_gaussian_start_with_dual_numbers(tmp_path, compile_python):
    """The C++ start is generic over the scalar: d/d Var[theta] of every central entry through the closed
    forms (expm1 found by argument-dependent lookup), against central differences of the Python module."""
    import subprocess
    system = system_of(SPECS["dubins_gaussian"], CENTRAL)
    python = import_generated(system, tmp_path)
    h.write_generated(system, "cpp", tmp_path)
    (tmp_path / "driver.cpp").write_text(DUAL_DRIVER.format(name=system.name))
    tool = h.compiler("g++")
    if tool is None:
        pytest.skip("no g++")
    h._run([tool, *h.CXX_FLAGS, "-O1", "-I", str(tmp_path), str(tmp_path / "driver.cpp"), "-o",
            str(tmp_path / "driver")])
    names = [system.declared_states[i] for i in system.gaussian_start.states]
    assert names == list(POSE) and [system.declared_states[i] for i in system.gaussian_start.rest] == ["v"]
    mean, cov = np.array([5e6, -3e6, 0.7]), COV
    text = " ".join(repr(float(v)) for v in np.concatenate([mean, cov.ravel()]))
    out = subprocess.run([str(tmp_path / "driver")], input=text, capture_output=True, text=True, check=True).stdout
    rows = {line.split()[0]: np.array([float(v) for v in line.split()[1:]]) for line in out.splitlines()}
    assert rows["code"][0] == 0
    assert relative(rows["value"], python.initial_moments_gaussian(mean, cov, names, v=1.0)) <= 1e-12
    step = 1e-6
    up, down = cov.copy(), cov.copy()
    up[-1, -1] += step
    down[-1, -1] -= step
    difference = (python.initial_moments_gaussian(mean, up, names, v=1.0)
                  - python.initial_moments_gaussian(mean, down, names, v=1.0)) / (2 * step)
    central_columns = [k for k, n in enumerate(system.moments) if n.startswith("C[")]
    scale = np.abs(difference[central_columns]).max()
    assert scale > 1e-3
    np.testing.assert_allclose(rows["derivative"][central_columns], difference[central_columns],
                               atol=1e-7 * scale, rtol=1e-6)
