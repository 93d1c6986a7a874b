"""Chance constraints in central coordinates: E[g] and Var[g] from the Taylor coefficients of g at the means.

Oracles, none of them the code under test:
- translation: a system started at 5e6 (the spec's spreads, and millimetre spreads) against the same state
  translated back to the origin with the obstacle translated too (exact in double: dyadic obstacle positions,
  mean(x) - 5e6 by Sterbenz), over 100 steps; the raw form of the same far system misses by orders of
  magnitude, which shows the comparison would see a cancellation;
- the raw form at the origin (where the raw E[g^2] - E[g]^2 keeps its digits, to its own rounding scale);
- a brute-force SymPy expectation over every outcome of a discrete system (test_constraints.DISCRETE);
- Monte Carlo of a hand-written simulator at 5e6 with millimetre spreads: z-scores of the mean and variance
  of g at every step, Cantelli and VP never below the violation frequency;
- C and C++ equal Python to 1e-12 at 5e6.
"""
from __future__ import annotations

import ctypes
import shutil
import warnings

import numpy as np
import pytest

from conftest import ROOT, import_generated, system_of
from test_central import STEPS, run, spec_text
from test_constraints import DISCRETE, N, _compile_shared, check_against_samples
from treeringc import render
from treeringc.errors import TreeringcError
from treeringc.options import Budget
from treeringc.pipeline import Options

CENTRAL = Options(central=True)
FAR = 5e6
OBSTACLES = 6
BLOCKS = {
    "dubins": """\
  disc: {violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r]}
  heading: {violated_if: "cos(theta) < c", args: [c]}
""",
    "unicycle_inputs": """\
  ellipse: {violated_if: "1 - ka*(x - cx)^2 - kb*(y - cy)^2 - kc*(x - cx)*(y - cy) > 0", args: [cx, cy, ka, kb, kc]}
""",
    # the half-space anchored at a point p0 of the line, as a far-from-origin user writes it
    "linear_gaussian": """\
  halfspace: {violated_if: "a*(pos - p0) + b*vel > c", args: [p0, a, b, c]}
""",
}
POSITIONS = {"ox": "x", "oy": "y", "cx": "x", "cy": "y", "p0": "pos"}


def with_constraints(name, offset=0.0, noise=None, central=True):
    return spec_text(name, offset, noise, central) + "constraints:\n" + BLOCKS[name]


def dyadic(values):
    """Values that stay exact when 5e6 is added (multiples of 2^-20; the spacing of doubles there is 2^-30)."""
    return np.round(np.asarray(values) * 2.0 ** 20) / 2.0 ** 20


def obstacles(name, rng):
    """(constraint, args at the origin) per constraint of system `name`."""
    n = OBSTACLES
    if name == "dubins":
        return [("disc", {"ox": dyadic(rng.uniform(0, 30, n)), "oy": dyadic(rng.uniform(-5, 5, n)),
                          "r": rng.uniform(0.5, 3, n)}),
                ("heading", {"c": rng.uniform(-0.5, 1.0, n)})]
    if name == "unicycle_inputs":
        return [("ellipse", {"cx": dyadic(rng.uniform(0, 3, n)), "cy": dyadic(rng.uniform(-1, 1, n)),
                             "ka": rng.uniform(4, 40, n), "kb": rng.uniform(4, 40, n), "kc": rng.uniform(-2, 2, n)})]
    return [("halfspace", {"p0": dyadic(rng.uniform(-1, 1, n)), "a": rng.uniform(-1, 1, n),
                           "b": rng.uniform(-1, 1, n), "c": rng.uniform(-1, 3, n)})]


def translated(args, offset):
    return {k: v + offset if k in POSITIONS else v for k, v in args.items()}


def back_to_origin(module, trajectory, offset):
    """The central trajectory with its position means moved by -offset (exact: Sterbenz)."""
    positions = {f"mean({v})" for v in POSITIONS.values()}
    shift = np.array([offset if n in positions else 0.0 for n in module.MOMENTS])
    return trajectory - shift


def relative(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


@pytest.mark.parametrize("noise", [None, 1e-3], ids=["spec-spreads", "1mm"])
@pytest.mark.parametrize("name", list(BLOCKS))
def test_far_from_origin_equals_the_translated_system(compile_python, name, noise):
    """At 5e6, E[g] and Var[g] equal those of the state and obstacle translated to the origin to 1e-10 relative
    over 100 steps, and the central moments equal those of the system started at the origin; the raw form of
    the same far system is off by far more."""
    far = compile_python(with_constraints(name, FAR, noise))
    origin = compile_python(with_constraints(name, 0.0, noise))
    far_traj, origin_traj = run(far), run(origin)
    back = back_to_origin(far, far_traj, FAR)
    central_entries = np.array([n.startswith("C[") for n in far.MOMENTS])
    assert relative(back[:, central_entries], origin_traj[:, central_entries]) <= 1e-10
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        raw = compile_python(with_constraints(name, FAR, noise, central=False))
        raw_traj = run(raw)
    rng = np.random.default_rng(7)
    for constraint, args in obstacles(name, rng):
        mean, var = far.constraint_moments(far_traj[1:, None], constraint, **translated(args, FAR))
        ref_mean, ref_var = origin.constraint_moments(back[1:, None], constraint, **args)
        assert np.all(ref_var > 0)
        assert relative(mean, ref_mean) <= 1e-10, constraint
        assert relative(var, ref_var) <= 1e-10, constraint
        # the end-to-end comparison: the far means carry the rounding of positions at 5e6 (2^-30 per step)
        start_mean, start_var = origin.constraint_moments(origin_traj[1:, None], constraint, **args)
        assert relative(var, start_var) <= 1e-7 and relative(mean, start_mean) <= 1e-6, constraint
        raw_mean, raw_var = raw.constraint_moments(raw_traj[1:, None], constraint, **translated(args, FAR))
        if constraint != "heading":     # cos(theta) does not move with the positions: nothing cancels there
            assert relative(raw_var, ref_var) > 1e-3, f"raw {constraint} kept its digits: no cancellation here"


@pytest.mark.parametrize("name", list(BLOCKS))
def test_origin_central_equals_raw(compile_python, name):
    """At the origin both forms are right: they agree to 1e-12 relative to E[g^2] (the scale of the raw
    form's own rounding), and to 1e-12 relative to Var[g] where E[g]^2 <= Var[g] (where the raw form has
    nothing to cancel)."""
    central = compile_python(with_constraints(name))
    raw = compile_python(with_constraints(name, central=False))
    central_traj, raw_traj = run(central), run(raw)
    rng = np.random.default_rng(8)
    for constraint, args in obstacles(name, rng):
        mean_c, var_c = central.constraint_moments(central_traj[1:, None], constraint, **args)
        mean_r, var_r = raw.constraint_moments(raw_traj[1:, None], constraint, **args)
        scale = var_r + mean_r ** 2
        assert np.all(np.abs(mean_c - mean_r) <= 1e-12 * np.sqrt(scale)), constraint
        assert np.all(np.abs(var_c - var_r) <= 1e-12 * scale), constraint
        good = mean_r ** 2 <= var_r
        assert np.all(np.abs(var_c - var_r)[good] <= 1e-12 * var_r[good]), constraint


# test_constraints.DISCRETE with a blob of degree 2 in x (its cubic one takes minutes in central coordinates)
BLOB = "a*x*y - (x - ox)^2 + b*y*cos(theta) + sin(2*theta)*y > r"
DISCRETE_CENTRAL = DISCRETE.replace("a*x^2*y - (x - ox)^3 + b*x*y*cos(theta) + sin(2*theta)*y > r", BLOB)


def test_central_constraint_moments_equal_a_brute_force_expectation(tmp_path):
    """A discrete nonlinear system (products, cos/sin of a random angle, args): E[g] and Var[g] in central
    coordinates equal the exact expectation over every outcome, enumerated at 50 digits (mpmath: the same
    sums as exact SymPy rationals and cosines, which took 90 times as long, agree with it to 1e-49)."""
    import itertools

    import mpmath

    assert BLOB in DISCRETE_CENTRAL
    module = import_generated(system_of(DISCRETE_CENTRAL, Options(central=True)), tmp_path)
    assert module.COORDINATES == "central"
    steps = 3
    trajectory = module.propagate(module.initial_moments(), steps)
    with mpmath.workdps(50):
        R = lambda p, q=1: mpmath.mpf(p) / q
        ws, es = [(R(-2, 10), R(4, 10)), (R(1, 10), R(6, 10))], [(R(0), R(1, 2)), (R(1, 10), R(1, 2))]
        ox, a, b, r = R(3, 10), R(7, 10), R(-6, 5), R(1, 20)
        args = {"ox": 0.3, "a": 0.7, "b": -1.2, "r": 0.05}
        outcomes = [((R(0), y0, R(1), th0), py * pt)
                    for y0, py in [(R(-1, 10), R(3, 10)), (R(2, 10), R(7, 10))]
                    for th0, pt in [(R(0), R(1, 2)), (R(3, 10), R(1, 2))]]
        for t in range(steps + 1):
            moments = {"blob": [0, 0], "plain": [0, 0]}
            for (x, y, v, th), p in outcomes:
                for key, g in (("blob", a * x * y - (x - ox) ** 2 + b * y * mpmath.cos(th) + mpmath.sin(2 * th) * y - r),
                               ("plain", R(1, 2) - x * y)):
                    moments[key][0] += p * g
                    moments[key][1] += p * g ** 2
            for name, given in (("blob", args), ("plain", {})):
                mean, second = moments[name]
                exact_mean, exact_var = float(mean), float(second - mean ** 2)
                got_mean, got_var = module.constraint_moments(trajectory[t], name, **given)
                assert got_mean == pytest.approx(exact_mean, rel=1e-12, abs=1e-14)
                assert got_var == pytest.approx(exact_var, rel=1e-12, abs=1e-14)
            outcomes = [((x + v * mpmath.cos(th) + w / 2, R(9, 10) * y + v * mpmath.sin(th), v + e, th + w),
                         p * pw * pe)
                        for ((x, y, v, th), p), (w, pw), (e, pe) in itertools.product(outcomes, ws, es)]


SURVEY = f"""\
treeringc: 1
name: survey
description: a unicycle surveyed in world coordinates (UTM-sized), millimetre to centimetre spreads
central: true
constants: {{dt: 0.1}}
inputs: [u_v, u_theta]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*u_v + w_v
  theta: theta + dt*u_theta + w_theta
disturbances:
  w_v: {{dist: normal, mean: 0, std: 0.0005}}
  w_theta: {{dist: uniform, low: -0.001, high: 0.001}}
initial:
  x: {{dist: normal, mean: {FAR!r}, std: 0.001}}
  y: {{dist: normal, mean: {FAR!r}, std: 0.001}}
  v: {{dist: uniform, low: 0.999, high: 1.001}}
  theta: {{dist: normal, mean: 0.3, std: 0.002}}
moments: [x, y]
outputs: {{mean: [x, y], covariance: [x, y]}}
constraints:
  disc: {{violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r]}}
"""
SURVEY_STEPS = 30


def test_monte_carlo_at_utm_coordinates_with_millimetre_spreads(compile_python):
    """A hand-written simulator at 5e6 (1e5 samples): the mean and variance of g match by z-scores at every
    step for 20 discs close to the path, and Cantelli/VP are never below the violation frequency."""
    module = compile_python(SURVEY)
    rng = np.random.default_rng(31)
    inputs = np.column_stack([0.01 * np.sin(np.arange(SURVEY_STEPS)), 0.2 * np.cos(np.arange(SURVEY_STEPS) / 4)])
    trajectory = module.propagate(module.initial_moments(), SURVEY_STEPS, inputs)
    dt = 0.1
    x, y = rng.normal(FAR, 0.001, N), rng.normal(FAR, 0.001, N)
    v, theta = rng.uniform(0.999, 1.001, N), rng.normal(0.3, 0.002, N)
    paths = []
    for t in range(SURVEY_STEPS + 1):
        paths.append({"x": x, "y": y})
        if t < SURVEY_STEPS:
            x, y = x + dt * v * np.cos(theta), y + dt * v * np.sin(theta)
            v = v + dt * inputs[t, 0] + rng.normal(0, 0.0005, N)
            theta = theta + dt * inputs[t, 1] + rng.uniform(-0.001, 0.001, N)
    # discs whose boundary passes within centimetres of the path: the risks are neither 0 nor 1
    along = rng.integers(1, SURVEY_STEPS, 20)
    centre_x = module.mean(trajectory)[along, 0] + rng.uniform(-0.5, 0.5, 20)
    centre_y = module.mean(trajectory)[along, 1] + rng.uniform(-0.5, 0.5, 20)
    distance = np.hypot(centre_x - module.mean(trajectory)[along, 0], centre_y - module.mean(trajectory)[along, 1])
    discs = {"ox": centre_x, "oy": centre_y, "r": distance + rng.uniform(-0.01, 0.01, 20)}
    check_against_samples(module, "disc", trajectory, paths, discs,
                          lambda s, ox, oy, r: r ** 2 - (s["x"] - ox) ** 2 - (s["y"] - oy) ** 2)
    risks = module.risk(trajectory[1:, None], "disc", **discs)
    assert np.any((risks > 0.01) & (risks < 0.99)), "no disc was near the path: the test would see little"


def _central_wrapper(prefix, language):
    if language == "c":
        return f"""#include "{prefix}.h"
void wrap_disc(const double *m, const double *args, double *out)
{{
    int k;
    {prefix}_constraint_moments_disc(m, args, &out[0], &out[1]);
    for (k = 0; k < 3; ++k) out[2 + k] = {prefix}_risk_disc(m, args, k);
}}
"""
    return f"""#include "{prefix}.hpp"
extern "C" void wrap_disc(const double *m, const double *args, double *out)
{{
    {prefix}::constraint_moments_disc(m, args, &out[0], &out[1]);
    for (int k = 0; k < 3; ++k) out[2 + k] = {prefix}::risk_disc(m, args, k);
}}
"""


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
def test_c_and_cpp_central_constraints_equal_python_far_from_origin(tmp_path):
    system = system_of(SURVEY)
    module = import_generated(system, tmp_path)
    inputs = np.column_stack([np.zeros(STEPS), 0.1 * np.ones(STEPS)])
    trajectory = module.propagate(module.initial_moments(), STEPS, inputs)
    for generated in render(system, "c") + render(system, "cpp"):
        (tmp_path / generated.name).write_text(generated.content)
    (tmp_path / "wrap.c").write_text(_central_wrapper("survey", "c"))
    (tmp_path / "wrap.cpp").write_text(_central_wrapper("survey", "cpp"))
    flags = ["-Wall", "-Wextra", "-Werror", "-pedantic"]
    libraries = {"c": _compile_shared(tmp_path, [tmp_path / "survey.c", tmp_path / "wrap.c"], "gcc", ["-std=c99", *flags]),
                 "cpp": _compile_shared(tmp_path, [tmp_path / "wrap.cpp"], "g++", ["-std=c++17", *flags])}
    doubles = ctypes.POINTER(ctypes.c_double)
    rng = np.random.default_rng(9)
    for t in (1, 50, STEPS):
        m = np.ascontiguousarray(trajectory[t])
        for _ in range(4):
            mean_xy = module.mean(m)
            args = np.array([mean_xy[0] + rng.uniform(-2, 2), mean_xy[1] + rng.uniform(-2, 2), rng.uniform(0.5, 3)])
            given = dict(zip(("ox", "oy", "r"), args))
            want = list(module.constraint_moments(m, "disc", **given))
            want += [module.risk(m, "disc", method, **given) for method in module.RISK_METHODS]
            for language, lib in libraries.items():
                out = np.zeros(5)
                lib.wrap_disc(m.ctypes.data_as(doubles), args.ctypes.data_as(doubles), out.ctypes.data_as(doubles))
                np.testing.assert_allclose(out, np.array(want, dtype=float), rtol=1e-12, atol=1e-15, err_msg=language)


def test_basis_reports_the_central_moments_a_constraint_added():
    from treeringc.tools.basis_report import as_text

    system = system_of(with_constraints("dubins"))
    disc, heading = system.constraints
    assert system.central and set(disc.added) == {"C[x^3]", "C[x^2*y]", "C[x*y^2]", "C[y^3]", "C[x^4]",
                                                  "C[x^2*y^2]", "C[y^4]"}
    assert set(heading.added) == {"mean(cos(theta))", "C[cos(theta)^2]"}
    assert "constraint disc" in as_text(system) and "C[x^4]" in as_text(system)


def test_verify_checks_central_constraints(tmp_path):
    """verify --constraint on a central spec: E[g], Var[g] and the bound against the simulated g, and a module
    whose Var[g] is off by 15 % fails on the constraint."""
    from treeringc import load_spec_text
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario

    text = with_constraints("dubins")
    spec = load_spec_text(text.encode(), "car.yaml")
    system = system_of(text)
    constraints = verify.parse_constraints(["disc:ox=6,oy=1,r=1.5", "heading:c=0.9"], spec)
    report = verify.run(spec, system, Scenario(12, None, ()), 20_000, 0, constraints=constraints)
    assert report.passed and len(report.constraints) == 2, verify.format_report(report)
    source = verify.generated_source(system)
    wrong = source.replace("    return mean, var\n", "    return mean, var * 1.15\n", 1)
    assert wrong != source
    bad = verify.run(spec, system, Scenario(12, None, ()), 20_000, 0, module=verify.load_module(wrong, "dubins"),
                     constraints=constraints)
    assert not bad.passed and bad.worst_z < bad.threshold


def test_verify_checks_central_constraints_far_from_origin():
    """At 5e6 with millimetre spreads, verify's simulated g is summed about the exact means (the expanded
    polynomial would cancel x^2 ~ 2.5e13 down to its rounding): E[g], Var[g] and the bound pass."""
    from treeringc import load_spec_text
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario

    text = SURVEY.replace("inputs: [u_v, u_theta]\n", "").replace("dt*u_v + ", "").replace("dt*u_theta + ", "0.03 + ")
    assert "u_v" not in text
    spec = load_spec_text(text.encode(), "survey.yaml")
    system = system_of(text)
    constraints = verify.parse_constraints(["disc:ox=5000002,oy=5000001.25,r=1.5"], spec)
    report = verify.run(spec, system, Scenario(20, None, ()), 20_000, 0, constraints=constraints)
    (check,) = report.constraints
    assert report.passed and check.worst_z < report.threshold, verify.format_report(report)
    assert np.all(check.exact_variance[1:] > 0) and np.max(check.exact_variance) < 1e-3
    assert "constraint disc (ox=5000002, oy=5000001.25, r=1.5)" in verify.format_report(report)


def test_numbers_that_are_not_powers_of_two_multiply_differences(compile_python):
    """(x - ox)^2/3: SymPy distributes 2/3 over x - ox (2*x/3 rounds at 5e6); the generated code keeps the
    difference, so at 5e6 E[g] and Var[g] equal the translated system's to 1e-10 (4e-9 when distributed)."""
    block = 'constraints:\n  oval: {violated_if: "r - (x - ox)^2/3 - (y - oy)^2/5 > 0", args: [ox, oy, r]}\n'
    far = compile_python(spec_text("dubins", FAR, 1e-3) + block)
    origin = compile_python(spec_text("dubins", 0.0, 1e-3) + block)
    far_traj = run(far)
    back = back_to_origin(far, far_traj, FAR)
    rng = np.random.default_rng(3)
    args = {"ox": dyadic(rng.uniform(0, 30, 6)), "oy": dyadic(rng.uniform(-5, 5, 6)), "r": rng.uniform(0.5, 3, 6)}
    mean, var = far.constraint_moments(far_traj[1:, None], "oval", **translated(args, FAR))
    ref_mean, ref_var = origin.constraint_moments(back[1:, None], "oval", **args)
    assert relative(mean, ref_mean) <= 1e-10 and relative(var, ref_var) <= 1e-10
    assert "k0 = 1/3" in render(system_of(spec_text("dubins") + block), "python")[0].content


SDE_DISC = "constraints:\n  disc: {violated_if: \"(x - ox)^2 + (y - oy)^2 - r^2 < 0\", args: [ox, oy, r]}\n"


def test_exactly_discretised_sde_with_a_constraint_in_central_coordinates(tmp_path):
    """`discretise: exact` in central coordinates carries the constraint's central requests too: at the
    origin its E[g] and Var[g] equal the raw form's, and at 5e6 (obstacle translated by the same dyadic
    amount) they equal the origin's up to the rounding of the far means themselves."""
    base = (ROOT / "specs" / "car_sde.yaml").read_text() + SDE_DISC
    assert "  x: 0\n" in base
    # its central exact step takes 16 s of CPU (central_exact_step's products at 50 digits): over the default
    # 60 s of wall time at a load of 10 (it failed so once), so a budget no loaded machine reaches
    near = import_generated(system_of(base, Options(central=True, budget=Budget(max_seconds=900.0))), tmp_path)
    raw = import_generated(system_of(base, Options(central=False)), tmp_path)
    # The spec started at x = 5e6 compiles to this module with that default start (the step of central
    # coordinates does not read the means' origin), so the far run is this module from the far point.
    far_start = near.initial_moments(x=FAR)
    args = {"ox": 1.5, "oy": 0.5, "r": 0.5}
    steps = 60
    near_traj = near.propagate(near.initial_moments(), steps)
    mean, var = near.constraint_moments(near_traj, "disc", **args)
    raw_mean, raw_var = raw.constraint_moments(raw.propagate(raw.initial_moments(), steps), "disc", **args)
    np.testing.assert_allclose(mean, raw_mean, rtol=1e-10)
    np.testing.assert_allclose(var, raw_var, rtol=1e-8)
    assert np.all(var[1:] > 0)
    far_mean, far_var = near.constraint_moments(near.propagate(far_start, steps), "disc",
                                               **dict(args, ox=FAR + args["ox"]))
    np.testing.assert_allclose(far_mean, mean, rtol=0, atol=1e-8)   # E[g] crosses 0; ~1e-9 from the far means
    np.testing.assert_allclose(far_var, var, rtol=1e-6)
