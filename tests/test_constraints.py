"""Chance constraints: E[g], Var[g] and risk bounds of polynomial constraints against independent oracles.

- exactness: E[g] and E[g^2] equal a brute-force SymPy expectation over every outcome of a discrete system;
- Monte Carlo (hand-written simulators of the un-lifted systems, 1e5 samples): the mean and variance of g
  match by z-scores over every step and 20 random obstacles per system, Cantelli and VP bounds are never
  below the violation frequency beyond its sampling error, and for a linear Gaussian system with a
  half-space, 'gauss' matches the frequency;
- the C and C++ functions equal the Python ones to 1e-12.
"""
from __future__ import annotations

import ctypes
import itertools
import shutil

import numpy as np
import pytest
import sympy

from c_harness import compile_cached
from conftest import ROOT, import_generated, system_of
from montecarlo import Z_LIMIT
from treeringc import render
from treeringc.errors import TreeringcError

N = 100_000
STEPS = 12
OBSTACLES = 20


def with_constraints(spec: str, block: str) -> str:
    return (ROOT / "specs" / spec).read_text() + "constraints:\n" + block


CAR = with_constraints("dubins.yaml", """\
  disc: {violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r]}
  heading: {violated_if: "cos(theta) < c", args: [c]}
""")
UNICYCLE = with_constraints("unicycle_inputs.yaml", """\
  ellipse: {violated_if: "1 - ka*(x - cx)^2 - kb*(y - cy)^2 - kc*(x - cx)*(y - cy) > 0", args: [cx, cy, ka, kb, kc]}
""")
LINEAR = with_constraints("linear_gaussian.yaml", """\
  halfspace: {violated_if: "a*pos + b*vel > c", args: [a, b, c]}
""")


def z_of(exact, samples, axis=0):
    """|z| of exact means against sample means (standard error from the samples)."""
    error = samples.std(axis=axis, ddof=1) / np.sqrt(samples.shape[axis])
    # a deterministic g (a point start) has no sampling error: then only rounding may separate the two
    return np.abs(exact - samples.mean(axis=axis)) / np.maximum(error, 1e-9 * np.maximum(1.0, np.abs(exact)))


def check_against_samples(module, name, trajectory, paths, args, g_of):
    """paths[t] holds the sampled states at step t; g_of(states, **args) evaluates g per sample."""
    worst = 0.0
    for t, states in enumerate(paths):
        mean, var = module.constraint_moments(trajectory[t], name, **args)
        g = g_of(states, **{k: np.asarray(v)[:, None] for k, v in args.items()})      # (obstacles, N)
        worst = max(worst, np.max(z_of(mean, g, axis=1)))
        centred = g - g.mean(axis=1, keepdims=True)
        var_error = np.sqrt(np.maximum((centred ** 4).mean(axis=1) - (centred ** 2).mean(axis=1) ** 2, 0) / N)
        var_z = np.abs(var - g.var(axis=1, ddof=1)) / np.maximum(var_error, 1e-9 * np.maximum(1.0, np.abs(mean)) ** 2)
        worst = max(worst, np.max(var_z))
        frequency = (g > 0).mean(axis=1)
        sampling = np.sqrt(np.maximum(frequency * (1 - frequency), 1.0 / N) / N)
        for method in ("cantelli", "vp"):
            bound = module.risk(trajectory[t], name, method=method, **args)
            assert np.all(bound >= frequency - Z_LIMIT * sampling), (method, t, bound, frequency)
    assert worst < Z_LIMIT, f"E[g] or Var[g] off by {worst:.1f} standard errors"


def car_paths(rng):
    x, y, v = np.zeros(N), np.zeros(N), np.ones(N)
    theta = rng.normal(0, 0.01, N)
    for _ in range(STEPS + 1):
        yield {"x": x, "y": y, "theta": theta}
        x, y = x + v * np.cos(theta), y + v * np.sin(theta)
        v = v + rng.beta(10, 1000, N)
        theta = theta + rng.normal(0.04, np.sqrt(0.03), N)


def test_car_disc_and_heading_against_monte_carlo(tmp_path):
    module = import_generated(system_of(CAR), tmp_path)
    trajectory = module.propagate(module.initial_moments(), STEPS)
    rng = np.random.default_rng(11)
    paths = list(car_paths(rng))
    discs = {"ox": rng.uniform(0, 14, OBSTACLES), "oy": rng.uniform(-2, 6, OBSTACLES),
             "r": rng.uniform(0.5, 3, OBSTACLES)}
    check_against_samples(module, "disc", trajectory, paths, discs,
                          lambda s, ox, oy, r: r ** 2 - (s["x"] - ox) ** 2 - (s["y"] - oy) ** 2)
    headings = {"c": rng.uniform(-0.5, 1.0, OBSTACLES)}
    check_against_samples(module, "heading", trajectory, paths, headings,
                          lambda s, c: c - np.cos(s["theta"]))


def test_unicycle_ellipse_against_monte_carlo(tmp_path):
    module = import_generated(system_of(UNICYCLE), tmp_path)
    rng = np.random.default_rng(12)
    inputs = np.column_stack([np.linspace(-1, 1, STEPS), np.sin(np.arange(STEPS))])
    trajectory = module.propagate(module.initial_moments(), STEPS, inputs)
    dt = 0.1

    def paths():
        x = np.zeros(N)
        y = rng.normal(0, 0.1, N)
        v = rng.uniform(0.9, 1.1, N)
        theta = rng.normal(0.3, 0.2, N)
        for t in range(STEPS + 1):
            yield {"x": x, "y": y}
            if t == STEPS:
                return
            u_v, u_theta = inputs[t]
            x, y = x + dt * v * np.cos(theta), y + dt * v * np.sin(theta)
            v = v + dt * u_v + rng.normal(0, 0.05, N)
            theta = theta + dt * u_theta + rng.uniform(-0.05, 0.05, N)

    ellipses = {"cx": rng.uniform(0, 1.2, OBSTACLES), "cy": rng.uniform(-0.2, 0.6, OBSTACLES),
                "ka": rng.uniform(4, 40, OBSTACLES), "kb": rng.uniform(4, 40, OBSTACLES),
                "kc": rng.uniform(-2, 2, OBSTACLES)}
    check_against_samples(
        module, "ellipse", trajectory, list(paths()), ellipses,
        lambda s, cx, cy, ka, kb, kc: 1 - ka * (s["x"] - cx) ** 2 - kb * (s["y"] - cy) ** 2
        - kc * (s["x"] - cx) * (s["y"] - cy))


def test_linear_gaussian_halfspace_gauss_is_exact(tmp_path):
    module = import_generated(system_of(LINEAR), tmp_path)
    rng = np.random.default_rng(13)
    force = np.sin(np.arange(STEPS) / 3.0)[:, None]
    trajectory = module.propagate(module.initial_moments(), STEPS, force)
    dt = 0.1
    pos, vel = rng.normal(0, 1, N), rng.normal(2, 0.5, N)
    paths = []
    for t in range(STEPS + 1):
        paths.append({"pos": pos, "vel": vel})
        if t < STEPS:
            pos, vel = (pos + dt * vel + 0.5 * dt ** 2 * force[t, 0] + rng.normal(0, 0.01, N),
                        0.98 * vel + dt * force[t, 0] + rng.normal(0.01, 0.05, N))
    half = {"a": rng.uniform(-1, 1, OBSTACLES), "b": rng.uniform(-1, 1, OBSTACLES),
            "c": rng.uniform(-1, 3, OBSTACLES)}
    g_of = lambda s, a, b, c: a * s["pos"] + b * s["vel"] - c  # noqa: E731
    check_against_samples(module, "halfspace", trajectory, paths, half, g_of)
    worst = 0.0
    for t, states in enumerate(paths):
        frequency = (g_of(states, **{k: v[:, None] for k, v in half.items()}) > 0).mean(axis=1)
        gauss = module.risk(trajectory[t], "halfspace", method="gauss", **half)
        error = np.sqrt(np.maximum(gauss * (1 - gauss), 1e-12) / N)
        worst = max(worst, np.max(np.abs(gauss - frequency) / error))
        cantelli = module.risk(trajectory[t], "halfspace", **half)
        assert np.all(cantelli >= gauss - 1e-12), "Cantelli bounds the Gaussian tail from above"
    assert worst < Z_LIMIT, f"the Gauss risk of a Gaussian g is off by {worst:.1f} standard errors"


DISCRETE = """\
treeringc: 1
name: tiny
states:
  x: x + v*cos(theta) + 0.5*w
  y: 0.9*y + v*sin(theta)
  v: v + e
  theta: theta + w
disturbances:
  w: {dist: discrete, values: [-0.2, 0.1], probs: [0.4, 0.6]}
  e: {dist: discrete, values: [0, 0.1], probs: [0.5, 0.5]}
initial:
  x: 0
  y: {dist: discrete, values: [-0.1, 0.2], probs: [0.3, 0.7]}
  v: 1
  theta: {dist: discrete, values: [0, 0.3], probs: [0.5, 0.5]}
moments: [x]
constraints:
  blob: {violated_if: "a*x^2*y - (x - ox)^3 + b*x*y*cos(theta) + sin(2*theta)*y > r", args: [ox, a, b, r]}
  plain: {violated_if: "x*y < 0.5"}
"""


@pytest.mark.parametrize("form", ["reduced", "unreduced"])
def test_constraint_moments_equal_a_brute_force_expectation(tmp_path, form):
    """Every outcome of a discrete system, enumerated with exact SymPy arithmetic, gives E[g], E[g^2]."""
    from treeringc.pipeline import Options
    module = import_generated(system_of(DISCRETE, Options(form=form)), tmp_path)
    steps = 3
    trajectory = module.propagate(module.initial_moments(), steps)
    R = sympy.Rational
    ws, es = [(R(-2, 10), R(4, 10)), (R(1, 10), R(6, 10))], [(0, R(1, 2)), (R(1, 10), R(1, 2))]
    ox, a, b, r = R(3, 10), R(7, 10), R(-6, 5), R(1, 20)
    args = {"ox": 0.3, "a": 0.7, "b": -1.2, "r": 0.05}
    outcomes = []
    for y0, py in [(R(-1, 10), R(3, 10)), (R(2, 10), R(7, 10))]:
        for th0, pt in [(0, R(1, 2)), (R(3, 10), R(1, 2))]:
            outcomes.append(((sympy.Integer(0), y0, sympy.Integer(1), sympy.Rational(th0)), py * pt))
    for t in range(steps + 1):
        g_mean = g_second = p_mean = p_second = 0
        for (x, y, v, th), p in outcomes:
            g = a * x ** 2 * y - (x - ox) ** 3 + b * x * y * sympy.cos(th) + sympy.sin(2 * th) * y - r
            h = R(1, 2) - x * y
            g_mean, g_second = g_mean + p * g, g_second + p * g ** 2
            p_mean, p_second = p_mean + p * h, p_second + p * h ** 2
        for name, mean, second, given in (("blob", g_mean, g_second, args), ("plain", p_mean, p_second, {})):
            exact_mean, exact_second = float(sympy.N(mean, 30)), float(sympy.N(second, 30))
            got_mean, got_var = module.constraint_moments(trajectory[t], name, **given)
            assert got_mean == pytest.approx(exact_mean, rel=1e-12, abs=1e-14)
            assert got_var == pytest.approx(exact_second - exact_mean ** 2, rel=1e-9, abs=1e-13)
        outcomes = [((x + v * sympy.cos(th) + w / 2, R(9, 10) * y + v * sympy.sin(th), v + e, th + w), p * pw * pe)
                    for ((x, y, v, th), p), (w, pw), (e, pe) in itertools.product(outcomes, ws, es)]


def test_arguments_broadcast_over_obstacles_and_steps(tmp_path):
    module = import_generated(system_of(CAR), tmp_path)
    trajectory = module.propagate(module.initial_moments(), 5)
    ox = np.linspace(0, 5, 7)
    many = module.risk(trajectory[:, None], "disc", ox=ox, oy=0.0, r=1.0)
    assert many.shape == (6, 7)
    for t in range(6):
        for j in range(7):
            assert many[t, j] == module.risk(trajectory[t], "disc", ox=ox[j], oy=0.0, r=1.0)
    total = module.boole_bound(many)
    assert total == min(1.0, many.sum())
    with pytest.raises(ValueError, match="missing"):
        module.risk(trajectory, "disc", ox=1.0, oy=0.0)
    with pytest.raises(ValueError, match="unknown constraint"):
        module.risk(trajectory, "nope")
    with pytest.raises(ValueError, match="unknown risk method"):
        module.risk(trajectory[1], "disc", method="chebyshev", ox=1.0, oy=0.0, r=1.0)


def test_risk_bounds_by_formula():
    """The bounds as written in the literature, checked at points where each branch applies."""
    module_text = render(system_of(CAR), "python")[0].content
    namespace: dict = {}
    exec(compile(module_text, "car.py", "exec"), namespace)   # noqa: S102 - our own generated module
    bound = namespace["risk_bound"]
    assert bound(-2.0, 1.0, "cantelli") == pytest.approx(1 / 5)
    assert bound(-2.0, 1.0, "vp") == pytest.approx(4 / 45)            # lambda^2 = 4 >= 5/3
    assert bound(-1.0, 1.0, "vp") == pytest.approx(4 / 6 - 1 / 3)     # lambda^2 = 1 < 5/3
    assert bound(-1.0, 1.0, "gauss") == pytest.approx(0.15865525393145707)
    assert bound(0.5, 1.0, "cantelli") == 1.0 and bound(0.5, 1.0, "vp") == 1.0
    assert bound(-1.0, 0.0, "cantelli") == 0.0 and bound(-1.0, -1e-18, "gauss") == 0.0


def _compile_shared(tmp_path, sources, compiler, flags):
    library = tmp_path / f"lib{compiler}.so"   # one path per library: ctypes caches by path
    compile_cached([compiler, *flags, "-shared", "-fPIC", "-O1", *map(str, sources), "-o", str(library)])
    return ctypes.CDLL(str(library))


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
def test_c_and_cpp_constraints_equal_python(tmp_path):
    system = system_of(CAR)
    module = import_generated(system, tmp_path)
    trajectory = module.propagate(module.initial_moments(), 20)
    for generated in render(system, "c") + render(system, "cpp"):
        (tmp_path / generated.name).write_text(generated.content)
    c_lib = _compile_shared(tmp_path, [tmp_path / "dubins.c"], "gcc",
                            ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"])
    wrapper = tmp_path / "wrap.cpp"
    wrapper.write_text('#include "dubins.hpp"\nextern "C" {\n'
                       'double cpp_risk_disc(const double *m, const double *a, int k) { return dubins::risk_disc(m, a, k); }\n'
                       'void cpp_moments_disc(const double *m, const double *a, double *e, double *v) '
                       '{ dubins::constraint_moments_disc(m, a, e, v); }\n'
                       'double cpp_risk_heading(const double *m, const double *a, int k) '
                       '{ return dubins::risk_heading(m, a, k); }\n}\n')
    cpp_lib = _compile_shared(tmp_path, [wrapper], "g++", ["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic"])
    doubles = ctypes.POINTER(ctypes.c_double)
    rng = np.random.default_rng(3)
    for t in (1, 7, 20):
        m = np.ascontiguousarray(trajectory[t])
        for _ in range(5):
            args = np.array([rng.uniform(0, 20), rng.uniform(-2, 5), rng.uniform(0.5, 3)])
            mean, var = module.constraint_moments(m, "disc", ox=args[0], oy=args[1], r=args[2])
            for moments, risk_name, lib in ((c_lib.dubins_constraint_moments_disc, "dubins_risk_disc", c_lib),
                                            (cpp_lib.cpp_moments_disc, "cpp_risk_disc", cpp_lib)):
                out_mean, out_var = ctypes.c_double(), ctypes.c_double()
                moments(m.ctypes.data_as(doubles), args.ctypes.data_as(doubles),
                        ctypes.byref(out_mean), ctypes.byref(out_var))
                assert out_mean.value == pytest.approx(float(mean), rel=1e-12, abs=1e-12)
                assert out_var.value == pytest.approx(float(var), rel=1e-12, abs=1e-12)
                risk = getattr(lib, risk_name)
                risk.restype = ctypes.c_double
                for k, method in enumerate(("cantelli", "vp", "gauss")):
                    expected = float(module.risk(m, "disc", method=method, ox=args[0], oy=args[1], r=args[2]))
                    got = risk(m.ctypes.data_as(doubles), args.ctypes.data_as(doubles), k)
                    assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)
                assert np.isnan(risk(m.ctypes.data_as(doubles), args.ctypes.data_as(doubles), 7))
            c = np.array([0.2])
            for lib, name in ((c_lib, "dubins_risk_heading"), (cpp_lib, "cpp_risk_heading")):
                risk = getattr(lib, name)
                risk.restype = ctypes.c_double
                assert risk(m.ctypes.data_as(doubles), c.ctypes.data_as(doubles), 0) == pytest.approx(
                    float(module.risk(m, "heading", c=0.2)), rel=1e-12, abs=1e-15)


def test_constraints_add_their_moments_and_basis_reports_them():
    system = system_of(CAR)
    (disc, heading) = system.constraints
    assert set(disc.added) == {"x^3", "x^2*y", "x*y^2", "y^3", "x^4", "x^2*y^2", "y^4"}
    assert heading.added == ("cos(theta)^2",) or "cos(theta)^2" in system.moments
    from treeringc.tools.basis_report import as_dict, as_text
    assert "constraint disc" in as_text(system)
    assert as_dict(system)["constraints"][0]["added"] == list(disc.added)


@pytest.mark.parametrize("block, message, col", [
    ('  c: {violated_if: "x + y"}\n', "must be a comparison", 21),
    ('  c: {violated_if: "x > 1 > 0"}\n', "may compare only once", 27),
    ('  c: {violated_if: "x >= 1"}\n', "'>=' in violated_if", 23),
    ('  c: {violated_if: "x > q", args: [p]}\n', "undeclared name 'q'", 25),
    ('  c: {violated_if: "x*p^(-1) > 0", args: [p]}\n', "negative exponent", 25),
    ('  c: {violated_if: "theta > 1"}\n', "outside cos/sin", 21),
    ('  c: {violated_if: "cos(x) > 1"}\n', "must be of angle states", 21),
    ('  c: {violated_if: "p > 1", args: [p]}\n', "does not depend on the state", 21),
    ('  c: {violated_if: "x > 1", args: [x]}\n', "already declared", 36),
    ('  c: {violated_if: "x > 1", bound: 2}\n', "unknown key 'bound'", 29),
])
def test_bad_constraints_are_errors_at_their_position(block, message, col):
    text = with_constraints("dubins.yaml", block)
    line = text.count("\n")
    with pytest.raises(TreeringcError) as caught:
        system_of(text)
    diagnostic = caught.value.diagnostics[0]
    assert message in diagnostic.message, diagnostic.message
    assert (diagnostic.location.line, diagnostic.location.col) == (line, col), diagnostic.format(None)


# --- treeringc verify ------------------------------------------------------------------------------------
def test_verify_checks_constraints_and_catches_a_wrong_one(tmp_path):
    """verify compares E[g], Var[g] and the Cantelli bound with the simulated g; a module whose E[g] is off
    by a little fails on the constraint (and only there: every moment still matches)."""
    from click.testing import CliRunner

    from treeringc import load_spec_text

    from treeringc.tools import verify
    from treeringc.cli import main
    from treeringc.tools.simulate import Scenario

    spec = load_spec_text(CAR.encode(), "car.yaml")
    system = system_of(CAR)
    constraints = verify.parse_constraints(["disc:ox=6,oy=1,r=1.5", "heading:c=0.9"], spec)
    assert [name for name, _ in constraints] == ["disc", "heading"]
    report = verify.run(spec, system, Scenario(12, None, ()), 20_000, 0, constraints=constraints)
    assert report.passed and len(report.constraints) == 2
    source = verify.generated_source(system)
    wrong = source.replace("    return mean, second - mean * mean\n", "    return mean * 1.02, second - mean * mean\n", 1)
    assert wrong != source
    bad = verify.run(spec, system, Scenario(12, None, ()), 20_000, 0, module=verify.load_module(wrong, "dubins"),
                     constraints=constraints)
    assert bad.worst_z < bad.threshold and not bad.passed
    assert "constraint disc (ox=6, oy=1, r=1.5)" in verify.format_report(bad)

    path = tmp_path / "car.yaml"
    path.write_text(CAR)
    runner = CliRunner()
    ok = runner.invoke(main, ["verify", str(path), "--steps", "5", "--samples", "2000",
                              "--constraint", "disc:ox=6,oy=1,r=1.5"], catch_exceptions=False)
    assert ok.exit_code == 0 and "constraint disc (ox=6, oy=1, r=1.5): worst |z|" in ok.output, ok.output
    for item, message in (("nope", "'nope' is not a constraint"), ("disc:ox=1", "gives no value for oy, r"),
                          ("disc:q=1,ox=1,oy=1,r=1", "'q=1'"), ("disc:ox=a,oy=1,r=1", "'a' (for ox) is not a number")):
        result = runner.invoke(main, ["verify", str(path), "--steps", "2", "--constraint", item])
        assert result.exit_code == 2 and message in result.output, (item, result.output)


# --- run-time parameters inside constraints --------------------------------------------------------------
PARAMETRIC = """\
treeringc: 1
name: pcar
parameters: {sigma: 0.05, margin: {default: 0.2, description: safety margin}, k: 1.5}
states:
  x: x + v*cos(theta)
  y: y + v*sin(theta)
  v: v + w_v
  theta: theta + w_theta
disturbances:
  w_v: {dist: normal, mean: 0, std: 0.01}
  w_theta: {dist: normal, mean: 0.04, std: sigma}
initial: {x: 0, y: 0, v: 1, theta: {dist: normal, mean: 0, std: 0.01}}
moments: [x, y]
constraints:
  disc: {violated_if: "(r + margin)^2 - (x - ox)^2 - k*(y - oy)^2 > 0", args: [ox, oy, r]}
  lane: {violated_if: "y*cos(theta) > margin"}
"""


def test_parameters_in_constraints_equal_substituted_constants(tmp_path):
    """For random parameter values, E[g] and Var[g] of the parameterised module equal those of a module
    compiled with the values as constants (the same trajectory fed to both)."""
    from treeringc import load_spec_text
    from treeringc.pipeline import build_system
    from treeringc.frontend.spec import substitute_parameters

    spec = load_spec_text(PARAMETRIC.encode(), "pcar.yaml")
    module = import_generated(build_system(spec), tmp_path)
    rng = np.random.default_rng(5)
    for _ in range(4):
        values = {"sigma": float(rng.uniform(0.01, 0.2)), "margin": float(rng.uniform(0, 1)),
                  "k": float(rng.uniform(0.5, 3))}
        folded = import_generated(build_system(substitute_parameters(spec, values)), tmp_path)
        assert folded.MOMENTS == module.MOMENTS
        trajectory = module.propagate(module.initial_moments(params=values), 30, params=values)
        args = {"ox": rng.uniform(0, 20, 7), "oy": rng.uniform(-2, 2, 7), "r": rng.uniform(0.2, 2, 7)}
        for name, given in (("disc", args), ("lane", {})):
            got = module.constraint_moments(trajectory[:, None], name, params=values, **given)
            want = folded.constraint_moments(trajectory[:, None], name, **given)
            for a, b in zip(got, want):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))
            np.testing.assert_array_equal(module.risk(trajectory[:, None], name, params=values, **given),
                                          module.risk(trajectory[:, None], name, "cantelli", values, **given))
    with pytest.raises(ValueError, match="unknown parameters"):
        module.risk(trajectory[1], "lane", params={"sigma": 1, "margin": 0, "k": 1, "q": 0})
    broadcast = module.risk(trajectory[5], "lane", params={"sigma": 0.05, "margin": np.linspace(0, 1, 4), "k": 1})
    assert broadcast.shape == (4,) and np.all(np.diff(broadcast) <= 0)


def test_constraint_args_cannot_take_the_generated_keywords():
    with pytest.raises(TreeringcError, match="keyword of the generated constraint functions"):
        system_of(with_constraints("dubins.yaml", '  c: {violated_if: "x > method", args: [method]}\n'))


PARAMETRIC_WRAPPER = {"c": """#include "pcar.h"
int wrap_{name}(const double *params, const double *m, const double *args, double *out)
{{
    pcar_coeffs c;
    int k, code = pcar_prepare(params, &c);
    if (code) return code;
    pcar_constraint_moments_{name}(&c, m, args, &out[0], &out[1]);
    for (k = 0; k < 3; ++k) out[2 + k] = pcar_risk_{name}(&c, m, args, k);
    return 0;
}}
""", "cpp": """#include "pcar.hpp"
extern "C" int wrap_{name}(const double *params, const double *m, const double *args, double *out)
{{
    pcar::coeffs<double> c;
    int code = pcar::prepare(params, &c);
    if (code) return code;
    pcar::constraint_moments_{name}(&c, m, args, &out[0], &out[1]);
    for (int k = 0; k < 3; ++k) out[2 + k] = pcar::risk_{name}(&c, m, args, k);
    return 0;
}}
"""}


def check_wrapped(module, libraries, m, name, params, values, given) -> int:
    """E[g], Var[g] and every risk bound of constraint `name` from each library's wrap_<name> (PARAMETRIC_WRAPPER)
    against the Python module at the same parameters; returns how many libraries were compared."""
    doubles = ctypes.POINTER(ctypes.c_double)
    args = np.array(list(given.values()) or [0.0])
    want = list(module.constraint_moments(m, name, params=values, **given))
    want += [module.risk(m, name, method, params=values, **given) for method in module.RISK_METHODS]
    for language, lib in libraries.items():
        out = np.zeros(5)
        code = getattr(lib, f"wrap_{name}")(params.ctypes.data_as(doubles), m.ctypes.data_as(doubles),
                                            args.ctypes.data_as(doubles), out.ctypes.data_as(doubles))
        assert code == 0
        np.testing.assert_allclose(out, np.array(want, dtype=float), rtol=1e-12, atol=1e-15,
                                   err_msg=f"{language} {name} {values}")
    return len(libraries)


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
def test_c_and_cpp_parameters_inside_constraints_equal_python(tmp_path):
    """The C/C++ constraint functions of a spec with parameters take the prepared coefficients first (like the
    step) and read the parameters from them: E[g], Var[g] and every bound equal Python's to 1e-12 at
    non-default parameter values, for a constraint reading parameters and one (lane) reading them through
    cos(theta); warning-free under -Wall -Wextra -Werror -pedantic."""
    system = system_of(PARAMETRIC)
    module = import_generated(system, tmp_path)
    for generated in render(system, "c") + render(system, "cpp"):
        (tmp_path / generated.name).write_text(generated.content)
    names = ("disc", "lane")
    (tmp_path / "wrap.c").write_text("".join(PARAMETRIC_WRAPPER["c"].format(name=n) for n in names))
    (tmp_path / "wrap.cpp").write_text("".join(PARAMETRIC_WRAPPER["cpp"].format(name=n) for n in names))
    libraries = {"c": _compile_shared(tmp_path, [tmp_path / "pcar.c", tmp_path / "wrap.c"], "gcc",
                                      ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]),
                 "cpp": _compile_shared(tmp_path, [tmp_path / "wrap.cpp"], "g++",
                                        ["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic"])}
    rng = np.random.default_rng(21)
    checked = 0
    for _ in range(3):
        values = {"sigma": float(rng.uniform(0.01, 0.2)), "margin": float(rng.uniform(0.3, 1)),
                  "k": float(rng.uniform(0.5, 3))}
        params = np.array([values[name] for name in module.PARAMETERS])
        trajectory = module.propagate(module.initial_moments(params=values), 20, params=values)
        for t in (1, 9, 20):
            m = np.ascontiguousarray(trajectory[t])
            for name in names:
                given = {"ox": float(rng.uniform(0, 20)), "oy": float(rng.uniform(-2, 2)),
                         "r": float(rng.uniform(0.2, 2))} if name == "disc" else {}
                checked += check_wrapped(module, libraries, m, name, params, values, given)
    assert checked == 3 * 3 * 2 * 2
    # margin changes lane's E[g]: a C function that ignored the parameter would have failed above
    assert module.constraint_moments(trajectory[5], "lane", params=dict(values, margin=0.0))[0] != \
        module.constraint_moments(trajectory[5], "lane", params=values)[0]


def test_constraint_functions_take_coefficients_only_with_parameters():
    """Specs without parameters keep today's signatures; with parameters every constraint function takes the
    coefficient struct first, even one that reads no parameter (then it is unused, (void)c)."""
    plain = system_of(CAR)
    header = render(plain, "c")[0].content
    assert "void dubins_constraint_moments_disc(const double *m, const double *args," in header
    parametric = PARAMETRIC.replace('"y*cos(theta) > margin"', '"y*cos(theta) > 0.2"')
    source = {f.name: f.content for f in render(system_of(parametric), "c")}
    assert "void pcar_constraint_moments_lane(const pcar_coeffs *c, const double *m, const double *args," in \
        source["pcar.h"]
    assert "(void)c;" in source["pcar.c"]


def test_verify_constraints_with_parameters(tmp_path):
    """verify --param with --constraint: the module's E[g], Var[g] under the given parameter values against
    the simulation of the spec with those values substituted (the lane constraint reads margin)."""
    from click.testing import CliRunner

    from treeringc.cli import main

    path = tmp_path / "pcar.yaml"
    path.write_text(PARAMETRIC)
    result = CliRunner().invoke(main, ["verify", str(path), "--steps", "8", "--samples", "4000",
                                       "--param", "sigma=0.1", "--param", "margin=0.6",
                                       "--constraint", "disc:ox=4,oy=0.5,r=1"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "constraint disc (ox=4, oy=0.5, r=1): worst |z|" in result.output
    assert "constraint lane: worst |z|" in result.output
