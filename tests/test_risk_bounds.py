"""The order-4 risk bounds of constraints compiled with `order: 4` (issue 26), against independent oracles:

- exactness: E[g], Var[g] and the third and fourth central moments of g equal an enumeration of every outcome
  of a discrete system, in raw and central coordinates, with a run-time parameter in g;
- soundness: on that system every bound is >= the exact P(g > 0) of the enumerated law, at every step and for
  20 random constraint arguments; on a continuous system, >= the Monte Carlo frequency minus Z_LIMIT of its
  sampling error (1e5 paths);
- ordering: best <= markov4, moment4 <= Cantelli, and moment4 <= markov4 (a Markov polynomial is one of the
  moment problem's dual candidates);
- references: moment4 equals the LP over a refined grid of support points (bench/risk_reference.py,
  scipy.optimize.linprog) and markov4 the minimum over a fine grid of shifts, for random discrete laws;
- refusals: inconsistent moments are a ValueError (numpy), NaN (C, C++, JAX under jit), never a probability
  outside [0, 1]; an order-4 method of an order-2 constraint names the `order:` key;
- JAX equals numpy, eagerly and under jit, and its gradient equals central finite differences;
- C and C++ equal numpy to 1e-12 (every method, both coordinates, with the prepared coefficients).
"""
from __future__ import annotations

import ctypes
import itertools
import shutil
import sys

import numpy as np
import pytest

from c_harness import compile_cached
from conftest import ROOT, import_generated, system_of
from montecarlo import Z_LIMIT
from treeringc import render
from treeringc.pipeline import Options

sys.path.insert(0, str(ROOT / "bench"))
from risk_reference import markov4_grid, moment_problem_lp  # noqa: E402

ORDER4 = ("markov4", "moment4", "best")
COORDINATES = [pytest.param(True, id="central"), pytest.param(False, id="raw")]

DISCRETE = """\
treeringc: 1
name: tiny4
parameters: {k: 0.7}
states:
  x: x + v + 0.5*w
  y: 0.9*y + 0.3*x*w
  v: v + e
disturbances:
  w: {dist: discrete, values: [-0.2, 0.1], probs: [0.4, 0.6]}
  e: {dist: discrete, values: [0, 0.1], probs: [0.5, 0.5]}
initial:
  x: 0
  y: {dist: discrete, values: [-0.1, 0.2], probs: [0.3, 0.7]}
  v: {dist: discrete, values: [0.5, 1], probs: [0.5, 0.5]}
moments: [x]
constraints:
  blob: {violated_if: "k*x*y - (x - ox)^2 + b*y > r", args: [ox, b, r], order: 4}
  plain: {violated_if: "x*y < 0.5"}
"""
STEPS = 3
K = 0.55        # the parameter's value in the tests (its default is 0.7)

CONTINUOUS = """\
treeringc: 1
name: lin4
constants: {dt: 0.1}
states:
  pos: pos + dt*vel + w_pos
  vel: 0.98*vel + w_vel
disturbances:
  w_pos: {dist: normal, mean: 0, var: 0.0001}
  w_vel: {dist: uniform, low: -0.1, high: 0.12}
initial:
  pos: {dist: normal, mean: 0, std: 0.3}
  vel: {dist: normal, mean: 1, std: 0.2}
moments: [pos]
constraints:
  quad: {violated_if: "a*pos^2 + b*pos*vel > c", args: [a, b, c], order: 4}
"""


def outcomes(steps):
    """(states, probability) of every outcome of the discrete system at each step 0..steps."""
    now = [((0.0, y, v), py * pv) for (y, py), (v, pv) in itertools.product([(-0.1, 0.3), (0.2, 0.7)],
                                                                           [(0.5, 0.5), (1.0, 0.5)])]
    for _ in range(steps + 1):
        yield np.array([s for s, _ in now]), np.array([p for _, p in now])
        now = [((x + v + w / 2, 0.9 * y + 0.3 * x * w, v + e), p * pw * pe)
               for ((x, y, v), p), (w, pw), (e, pe) in itertools.product(now, [(-0.2, 0.4), (0.1, 0.6)],
                                                                         [(0.0, 0.5), (0.1, 0.5)])]


def blob(states, ox, b, r):
    x, y = states[:, 0, None], states[:, 1, None]
    return K * x * y - (x - ox) ** 2 + b * y - r


def central_of(g, p):
    """E[g], Var[g], mu_3, mu_4 of the values g (rows: outcomes) with probabilities p."""
    mean = p @ g
    c = g - mean
    return mean, p @ c ** 2, p @ c ** 3, p @ c ** 4


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The discrete system's numpy module per coordinate choice."""
    made = {}
    for central in (True, False):
        directory = tmp_path_factory.mktemp(f"tiny{central}")
        made[central] = import_generated(system_of(DISCRETE, Options(central=central)), directory)
    return made


def random_args(rng, n=20):
    return {"ox": rng.uniform(-0.5, 3, n), "b": rng.uniform(-1, 1, n), "r": rng.uniform(-0.5, 1.5, n)}


@pytest.mark.parametrize("central", COORDINATES)
def test_higher_moments_and_bounds_against_the_enumerated_law(tiny, central):
    module = tiny[central]
    params = {"k": K}
    trajectory = module.propagate(module.initial_moments(params=params), STEPS, params=params)
    args = random_args(np.random.default_rng(4))
    kept = 0
    for t, (states, p) in enumerate(outcomes(STEPS)):
        g = blob(states, **args)
        exact = central_of(g, p)
        got = module.constraint_central_moments(trajectory[t], "blob", params=params, **args)
        # raw coordinates form mu_k from E[g^j]: rounding of the size of (|E g| + sd)^k, as for Var[g] today
        scale = np.abs(exact[0]) + np.sqrt(exact[1])
        for k, (want, have) in enumerate(zip(exact, got), start=1):
            np.testing.assert_allclose(have, want, rtol=1e-9, atol=1e-12 * np.max(scale) ** k)
        truth = p @ (g > 0)
        bounds = {m: module.risk(trajectory[t], "blob", m, params=params, **args)
                  for m in ("cantelli",) + ORDER4}
        for method, bound in bounds.items():
            assert np.all((bound >= 0) & (bound <= 1)), method
            assert np.all(bound >= truth - 1e-12), (method, t, bound - truth)
        # Cantelli reads Var[g] of the order-2 program, the others that of the order-4 one: within rounding
        assert np.all(bounds["best"] <= np.minimum(bounds["markov4"], bounds["moment4"]) + 1e-15)
        assert np.all(bounds["markov4"] <= bounds["cantelli"] * (1 + 1e-9) + 1e-15)
        assert np.all(bounds["moment4"] <= bounds["markov4"] * (1 + 1e-9) + 1e-15)
        kept += np.sum(bounds["best"] < bounds["cantelli"] - 1e-6)
    assert kept > 10, "the order-4 bounds should improve on Cantelli somewhere on this system"


def test_order_two_constraint_refuses_order_four_methods(tiny):
    module = tiny[True]
    m = module.propagate(module.initial_moments(), 2)[-1]
    with pytest.raises(ValueError, match="`order: 4`"):
        module.risk(m, "plain", "moment4")
    with pytest.raises(ValueError, match="`order: 4`"):
        module.constraint_central_moments(m, "plain")
    assert module.risk(m, "plain", "best") == module.risk(m, "plain", "cantelli")
    with pytest.raises(ValueError, match="third and fourth"):
        module.risk_bound(-1.0, 0.5, "markov4")


def test_a_module_without_order_four_names_the_key(tmp_path):
    module = import_generated(system_of(DISCRETE.replace(", order: 4", ""), Options(central=True)), tmp_path)
    assert "markov4" not in module.RISK_METHODS
    with pytest.raises(ValueError, match="`order: 4`"):
        module.risk(module.initial_moments(), "blob", "markov4", ox=0.0, b=0.0, r=0.0)


@pytest.mark.parametrize("language", ["python", "jax", "casadi"])
def test_an_order_four_constraint_listed_after_an_order_two_one(tiny, language, tmp_path):
    """The table of order-4 constraints names each by its place among all constraints (the module failed to
    import when an order-2 constraint came first): the swapped spec gives the same bounds as the original."""
    if language == "jax":
        pytest.importorskip("jax").config.update("jax_enable_x64", True)
    if language == "casadi":
        pytest.importorskip("casadi")
    blob, plain = (line for line in DISCRETE.splitlines(keepends=True) if line.startswith(("  blob:", "  plain:")))
    swapped = DISCRETE.replace(blob + plain, plain + blob)
    assert swapped != DISCRETE
    module = import_generated(system_of(swapped, Options(central=True)), tmp_path, language)
    original = tiny[True]
    args = random_args(np.random.default_rng(7), 5)
    if language == "casadi":   # symbols and scalars: the numpy module's moments, one argument set
        (tmp_path / "numpy").mkdir()
        swapped_numpy = import_generated(system_of(swapped, Options(central=True)), tmp_path / "numpy")
        m = swapped_numpy.propagate(swapped_numpy.initial_moments(), STEPS)[-1]
        one = {name: float(value[0]) for name, value in args.items()}
        for method in ORDER4:
            assert float(module.risk(m, "blob", method, **one)) == pytest.approx(
                float(swapped_numpy.risk(m, "blob", method, **one)), rel=1e-9, abs=1e-12)
        return
    m, swapped_m = (np.asarray(mod.propagate(mod.initial_moments(), STEPS)) for mod in (original, module))
    for method in ORDER4:
        np.testing.assert_allclose(np.asarray(module.risk(swapped_m[:, None], "blob", method, **args)),
                                   original.risk(m[:, None], "blob", method, **args), rtol=1e-9, atol=1e-12)


def random_laws(rng, count):
    """(E[g], Var[g], mu_3, mu_4, P(g > 0)) of random discrete laws with a negative mean."""
    laws = []
    while len(laws) < count:
        k = rng.integers(3, 7)     # three atoms or more: moments inside the moment cone, as the LP needs
        x = rng.normal(-2, 1.5, k)
        x[0] = abs(x[0])
        w = rng.dirichlet(np.ones(k))
        if w @ x < 0:
            laws.append(central_of(x, w) + (w @ (x > 0),))
    return laws


def test_bounds_against_independent_references(tiny):
    """moment4 against the refined LP, markov4 against a grid of shifts: equal within the references' own
    accuracy (the LP approaches the sharp bound from below, the grid the Markov minimum from above)."""
    pytest.importorskip("scipy")
    bound = tiny[True].risk_bound
    for mean, var, third, fourth, truth in random_laws(np.random.default_rng(7), 6):
        moment = float(bound(mean, var, "moment4", third, fourth))
        markov = float(bound(mean, var, "markov4", third, fourth))
        cantelli = float(bound(mean, var, "cantelli"))
        reference = moment_problem_lp(mean, var, third, fourth, points=2001, rounds=5)
        assert truth <= moment + 1e-12
        assert moment == pytest.approx(reference, abs=1e-7)
        assert moment >= reference - 1e-9         # the LP's optimum is one law's probability
        assert markov == pytest.approx(min(markov4_grid(mean, var, third, fourth), cantelli), rel=1e-6)


def test_moment4_dominates_markov4_and_holds_on_two_points(tiny):
    """`best` evaluates markov4 only where moment4 falls back, because moment4 <= markov4 (docs/risk-bounds.md):
    checked on random laws of 2 to 6 atoms (two atoms: the moment matrix is singular, the canonical law
    degenerates, and moment4 must still be >= the law's own P(g > 0))."""
    bound = tiny[True].risk_bound
    rng = np.random.default_rng(26)
    checked = 0
    while checked < 400:
        k = rng.integers(2, 7)
        x = rng.normal(-2, 1.5, k) * 10.0 ** rng.uniform(-2, 2)
        x[0] = abs(x[0])
        w = rng.dirichlet(np.ones(k))
        if not w @ x < 0:
            continue
        mean, var, third, fourth = central_of(x, w)
        truth = w @ (x > 0)
        got = {m: float(bound(mean, var, m, third, fourth)) for m in ORDER4}
        cantelli = float(bound(mean, var, "cantelli"))
        assert got["moment4"] >= truth - 1e-9, (x, w, got)
        assert got["moment4"] <= got["markov4"] * (1 + 1e-9) + 1e-15, (x, w, got)
        assert got["best"] == pytest.approx(min(got["moment4"], got["markov4"], cantelli), rel=1e-9, abs=1e-15)
        checked += 1
    # the law on {-2, 1} (P(1) = 1/3): G at the second atom is 0, the mass there is 1/3 all the same
    for method in ("moment4", "best"):
        assert float(bound(-1.0, 2.0, method, 2.0, 6.0)) == pytest.approx(1 / 3, rel=1e-12)


def test_inconsistent_moments_are_refused_and_results_stay_probabilities(tiny):
    bound = tiny[True].risk_bound
    for method in ORDER4:
        with pytest.raises(ValueError, match="no law has them"):
            bound(-1.0, -0.5, method, 0.0, 1.0)            # a negative variance
        with pytest.raises(ValueError, match="no law has them"):
            bound(-1.0, 1.0, method, 2.0, 1.0)             # Var mu_4 < Var^3 + mu_3^2
        assert bound(-1.0, 0.0, method, 0.0, 0.0) == 0.0   # a point law below 0
        assert bound(0.5, 1.0, method, 0.0, 3.0) == 1.0
    rng = np.random.default_rng(11)
    for mean, var, third, fourth, _ in random_laws(rng, 200):
        scale = 10.0 ** rng.uniform(-6, 6)
        values = bound(mean * scale, var * scale ** 2, "best", third * scale ** 3, fourth * scale ** 4)
        assert 0.0 <= values <= 1.0
        assert values == pytest.approx(float(bound(mean, var, "best", third, fourth)), rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("central", COORDINATES)
def test_sound_against_monte_carlo(tmp_path, central):
    module = import_generated(system_of(CONTINUOUS, Options(central=central)), tmp_path)
    steps, n = 10, 100_000
    trajectory = module.propagate(module.initial_moments(), steps)
    rng = np.random.default_rng(5)
    args = {"a": rng.uniform(0.2, 2, 20), "b": rng.uniform(-1, 1, 20), "c": rng.uniform(0.3, 4, 20)}
    pos, vel = rng.normal(0, 0.3, n), rng.normal(1, 0.2, n)
    for t in range(steps + 1):
        g = args["a"][:, None] * pos ** 2 + args["b"][:, None] * pos * vel - args["c"][:, None]
        frequency = (g > 0).mean(axis=1)
        sampling = np.sqrt(np.maximum(frequency * (1 - frequency), 1.0 / n) / n)
        for method in ("cantelli",) + ORDER4:
            bound = module.risk(trajectory[t], "quad", method, **args)
            assert np.all(bound >= frequency - Z_LIMIT * sampling), (method, t)
        pos, vel = pos + 0.1 * vel + rng.normal(0, 0.01, n), 0.98 * vel + rng.uniform(-0.1, 0.12, n)


def test_jax_equals_numpy_and_its_gradient_equals_finite_differences(tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    system = system_of(CONTINUOUS, Options(central=True))
    numpy_module = import_generated(system, tmp_path)
    (tmp_path / "jax").mkdir()
    jax_module = import_generated(system, tmp_path / "jax", "jax")
    m = numpy_module.propagate(numpy_module.initial_moments(), 10)[-1]
    args = {"a": 1.0, "b": 0.5, "c": np.linspace(1.0, 4.0, 9)}
    for method in ORDER4:
        want = numpy_module.risk(m, "quad", method, **args)
        np.testing.assert_allclose(np.asarray(jax_module.risk(jnp.asarray(m), "quad", method, **args)), want,
                                   rtol=1e-12, atol=1e-15)

        def of_c(c, method=method):
            return jax_module.risk(jnp.asarray(m), "quad", method, a=1.0, b=0.5, c=c)

        np.testing.assert_allclose(float(jax.jit(of_c)(2.5)), float(of_c(2.5)), rtol=1e-12)
        # jitted: one compile per method (eagerly every op of the bound and of its transpose compiles alone)
        gradient = jax.jit(jax.grad(of_c))
        for c in (1.7, 2.5, 3.5):
            h = 1e-5
            numeric = (float(numpy_module.risk(m, "quad", method, a=1.0, b=0.5, c=c + h))
                       - float(numpy_module.risk(m, "quad", method, a=1.0, b=0.5, c=c - h))) / (2 * h)
            assert float(gradient(c)) == pytest.approx(numeric, rel=1e-5, abs=1e-9), (method, c)
    traced = jax.jit(lambda v: jax_module.risk_bound(-1.0, v, "moment4", 0.0, 1.0))
    assert np.isnan(float(traced(-0.5)))            # refused under jit: NaN, never a probability
    with pytest.raises(ValueError, match="no law has them"):
        jax_module.risk_bound(-1.0, -0.5, "moment4", 0.0, 1.0)


WRAPPER = {"c": """#include "tiny4.h"
int wrap(const double *params, const double *m, const double *args, double *out)
{
    tiny4_coeffs c;
    int k, code = tiny4_prepare(params, &c);
    if (code) return code;
    tiny4_constraint_central_moments_blob(&c, m, args, out);
    for (k = 0; k < 6; ++k) out[4 + k] = tiny4_risk_blob(&c, m, args, k);
    for (k = 0; k < 6; ++k) out[10 + k] = tiny4_risk_plain(&c, m, args, k);
    out[16] = tiny4_chance_bound4(-1.0, 1.0, 2.0, 1.0, TINY4_RISK_BEST);
    return 0;
}

double bound4(double mean, double var, double third, double fourth, int method)
{
    return tiny4_chance_bound4(mean, var, third, fourth, method);
}

int many(const double *params, const double *m, size_t n, const double *args, int method, double *out)
{
    tiny4_coeffs c;
    int code = tiny4_prepare(params, &c);
    if (code) return code;
    tiny4_risk_many_blob(&c, m, n, args, method, out);
    return 0;
}
""", "cpp": """#include "tiny4.hpp"
extern "C" int wrap(const double *params, const double *m, const double *args, double *out)
{
    tiny4::coeffs<double> c;
    int code = tiny4::prepare(params, &c);
    if (code) return code;
    tiny4::constraint_central_moments_blob(&c, m, args, out);
    for (int k = 0; k < 6; ++k) out[4 + k] = tiny4::risk_blob(&c, m, args, k);
    for (int k = 0; k < 6; ++k) out[10 + k] = tiny4::risk_plain(&c, m, args, k);
    out[16] = tiny4::chance_bound4(-1.0, 1.0, 2.0, 1.0, tiny4::kRiskBest);
    return 0;
}

extern "C" double bound4(double mean, double var, double third, double fourth, int method)
{
    return tiny4::chance_bound4(mean, var, third, fourth, method);
}

extern "C" int many(const double *params, const double *m, std::size_t n, const double *args, int method, double *out)
{
    tiny4::coeffs<double> c;
    int code = tiny4::prepare(params, &c);
    if (code) return code;
    tiny4::risk_many_blob(&c, m, n, args, method, out);
    return 0;
}
"""}
FLAGS = {"c": ("gcc", "-std=c99"), "cpp": ("g++", "-std=c++17")}


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
@pytest.mark.parametrize("central", COORDINATES)
def _libraries(tmp_path, central):
    """The C and C++ wrappers of the tiny system's module, compiled (shared by content)."""
    system = system_of(DISCRETE, Options(central=central))
    for generated in render(system, "c") + render(system, "cpp"):
        (tmp_path / generated.name).write_text(generated.content)
    libraries = {}
    for language, (compiler, standard) in FLAGS.items():
        (tmp_path / f"wrap_{language}.{language}").write_text(WRAPPER[language])
        sources = [tmp_path / f"wrap_{language}.{language}"] + ([tmp_path / "tiny4.c"] if language == "c" else [])
        library = tmp_path / f"lib{language}.so"
        compile_cached([compiler, standard, "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-O1",
                        *map(str, sources), "-o", str(library)])
        libraries[language] = ctypes.CDLL(str(library))
    return libraries


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
@pytest.mark.parametrize("central", COORDINATES)
def test_risk_many_equals_one_call_per_argument_set(tmp_path, tiny, central):
    """NAME_risk_many_C forms the moment combinations once for many argument sets: the same arithmetic as one
    NAME_risk_C call per set (so equal to rounding), for every method, an unknown one (NaN) included; and both
    equal numpy's bound to 1e-12."""
    module = tiny[central]
    doubles = ctypes.POINTER(ctypes.c_double)
    params = {"k": K}
    trajectory = module.propagate(module.initial_moments(params=params), STEPS, params=params)
    rng = np.random.default_rng(11)
    for language, lib in _libraries(tmp_path, central).items():
        lib.many.argtypes = [doubles, doubles, ctypes.c_size_t, doubles, ctypes.c_int, doubles]
        for t in range(0, STEPS + 1, 2):
            m = np.ascontiguousarray(trajectory[t])
            given = random_args(rng, 7)
            rows = np.ascontiguousarray(np.stack([given[name] for name in ("ox", "b", "r")], axis=1))
            for k, method in enumerate(module.RISK_METHODS + ("unknown",)):
                out = np.full(len(rows), -1.0)
                assert lib.many(np.array([K]).ctypes.data_as(doubles), m.ctypes.data_as(doubles), len(rows),
                                rows.ctypes.data_as(doubles), k, out.ctypes.data_as(doubles)) == 0, language
                if method == "unknown":
                    assert np.all(np.isnan(out)), language
                    continue
                single = np.zeros(17)
                for row, value in zip(rows, out):
                    lib.wrap(np.array([K]).ctypes.data_as(doubles), m.ctypes.data_as(doubles),
                             np.ascontiguousarray(row).ctypes.data_as(doubles), single.ctypes.data_as(doubles))
                    assert value == pytest.approx(single[4 + k], rel=1e-15, abs=1e-300), (language, t, method)
                want = module.risk(m, "blob", method, params=params, **given)
                np.testing.assert_allclose(out, want, rtol=1e-12, atol=1e-15 if central else 1e-6)


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
@pytest.mark.parametrize("central", COORDINATES)
def test_c_and_cpp_equal_numpy(tmp_path, tiny, central):
    module = tiny[central]
    libraries = _libraries(tmp_path, central)
    doubles = ctypes.POINTER(ctypes.c_double)
    params = {"k": K}
    trajectory = module.propagate(module.initial_moments(params=params), STEPS, params=params)
    rng = np.random.default_rng(9)
    compared = 0
    for t in range(STEPS + 1):
        m = np.ascontiguousarray(trajectory[t])
        for _ in range(6):
            given = {name: float(value[0]) for name, value in random_args(rng, 1).items()}
            want = list(module.constraint_central_moments(m, "blob", params=params, **given))
            want += [module.risk(m, "blob", method, params=params, **given) for method in module.RISK_METHODS]
            plain = [module.risk(m, "plain", method, params=params) for method in ("cantelli", "vp", "gauss")]
            for language, lib in libraries.items():
                out = np.zeros(17)
                args = np.array(list(given.values()))
                assert lib.wrap(np.array([K]).ctypes.data_as(doubles), m.ctypes.data_as(doubles),
                                args.ctypes.data_as(doubles), out.ctypes.data_as(doubles)) == 0
                want = np.array(want, dtype=float)
                # raw coordinates form mu_k from E[g^j] (C and numpy in another order): to the scale's rounding
                scale = 1e-10 * (abs(want[0]) + np.sqrt(want[1])) ** np.arange(1, 5) if not central else 1e-15
                assert np.all(np.abs(out[:4] - want[:4]) <= 1e-12 * np.abs(want[:4]) + scale), (language, t, out[:4] - want[:4], scale)
                np.testing.assert_allclose(out[4:7], want[4:7], rtol=1e-12, atol=1e-15)
                # the bounds from the same moments: equal to 1e-12; from each target's own moments, in raw
                # coordinates, as close as those moments
                lib.bound4.restype = ctypes.c_double
                for k in (3, 4, 5):
                    assert lib.bound4(*map(ctypes.c_double, want[:4]), k) == pytest.approx(
                        float(module.risk_bound(*want[:2], module.RISK_METHODS[k], *want[2:4])), rel=1e-12, abs=1e-15)
                np.testing.assert_allclose(out[7:10], want[7:10], rtol=1e-12, atol=1e-15 if central else 1e-6)
                np.testing.assert_allclose(out[10:13], np.array(plain, dtype=float), rtol=1e-12, atol=1e-15)
                assert np.isnan(out[13]) and np.isnan(out[14]), "order-4 methods of an order-2 constraint"
                assert out[15] == out[10], "best of an order-2 constraint is Cantelli"
                assert np.isnan(out[16]), "moments no law has give NaN"
                compared += 1
    assert compared == 2 * 6 * (STEPS + 1)


@pytest.mark.parametrize("central", COORDINATES)
def test_verify_prints_every_bound_beside_the_frequency(central):
    """verify --constraint on an order-4 constraint: each bound per step beside the simulated frequency, all
    of them checked (a module whose moment4 is halved fails on the constraint)."""
    from treeringc import load_spec_text
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario
    from treeringc.tools.verify_report import format_report

    spec = load_spec_text(CONTINUOUS.encode(), "lin4.yaml")
    system = system_of(CONTINUOUS, Options(central=central))
    constraints = verify.parse_constraints(["quad:a=1,b=0.5,c=2"], spec)
    report = verify.run(spec, system, Scenario(8, None, ()), 20_000, 0, constraints=constraints)
    (check,) = report.constraints
    assert [name for name, _ in check.bounds] == ["cantelli", "markov4", "moment4", "best"]
    assert report.passed and check.bound_holds(report.threshold)
    text = format_report(report)
    assert "every bound holds" in text and " moment4 " in text
    header = next(line for line in text.splitlines() if "frequency" in line and "markov4" in line)
    assert header.split() == ["t", "frequency", "cantelli", "markov4", "moment4", "best"]
    broken = verify.ConstraintCheck(*[getattr(check, f) for f in ("name", "args", "exact_mean", "exact_variance",
                                                                   "mc_mean", "mc_variance", "z_mean", "z_variance",
                                                                   "bound", "frequency", "frequency_se")],
                                    bounds=tuple((m, b * (0.0 if m == "moment4" else 1.0)) for m, b in check.bounds))
    assert not broken.bound_holds(report.threshold), "a bound below the frequency must fail"


def test_basis_report_names_the_order_four_moments():
    from treeringc.tools.basis_report import as_dict, as_text
    system = system_of(CONTINUOUS, Options(central=True))
    (quad,) = system.constraints
    assert quad.order == 4 and "C[pos^8]" in quad.added and "C[pos^4*vel^4]" in quad.added
    assert f"added {len(quad.added)} requested moments for E[g]..E[g^4] (order 4)" in as_text(system)
    assert as_dict(system)["constraints"][0]["order"] == 4
    order2 = system_of(CONTINUOUS.replace(", order: 4", ""), Options(central=True))
    assert not any("pos^8" in name for name in order2.moments), "order 2 needs moments up to degree 4 only"
