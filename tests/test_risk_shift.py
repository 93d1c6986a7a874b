"""Central order-4 programs in Horner's form in e, the part of E[g] that reads no argument
(treeringc/backends/shared/risk_terms.py `mean_shift`, `in_powers_of`): a disc's mu_3 and mu_4 combinations are
polynomials of e = E[dx^2] + E[dy^2] whose terms SymPy cancelled exactly; the printed program regroups them
without cancellation. Checked: the regrouping itself on polynomials (equal, and refused where it would cancel),
and the generated numpy, C and C++ programs against the IR's multiplied-out sums evaluated with 50 digits
(independent of the regrouping), at a trajectory of a central double integrator with a disc of order 4."""
import ctypes
import shutil

import numpy as np
import pytest
import sympy

from c_harness import compile_cached
from conftest import import_generated, system_of
from test_risk_bounds import CONTINUOUS
from treeringc import render
from treeringc.backends.shared.risk_terms import in_powers_of, mean_shift
from treeringc.pipeline import Options

# test_risk_bounds' continuous double integrator, with a disc in its phase plane as the order-4 constraint
SPEC = (CONTINUOUS.replace("name: lin4", "name: shift4")
        .replace("moments: [pos]\n", "moments: [pos]\noutputs: {mean: [pos, vel], covariance: [pos, vel]}\n")
        .replace('quad: {violated_if: "a*pos^2 + b*pos*vel > c", args: [a, b, c], order: 4}',
                 'near: {violated_if: "r^2 - (pos - ox)^2 - (vel - oy)^2 > 0", args: [ox, oy, r], order: 4}'))
STEPS = 12
METHODS = ("cantelli", "vp", "gauss", "markov4", "moment4", "best")
m2, m4, m9, m10, m20, m21, m22 = sympy.symbols("m2 m4 m9 m10 m20 m21 m22", real=True)
E = m2 + m4


def test_in_powers_of_regroups_without_cancellation():
    # the shape of a disc's mu_4 coefficient: 24 (E[Y^2 W^2] - 2 e E[Y^2 W] + e^2 E[Y^2]), multiplied out
    coefficient = sympy.expand(24 * (m20 + 2 * m21 + m22) - 48 * E * (m9 + m10) + 24 * m2 * E ** 2)
    nested = in_powers_of(coefficient, E)
    assert nested is not None and nested.has(E) and sympy.expand(nested - coefficient) == 0
    # -3 e^4 (five products multiplied out) is one power of e
    fourth = in_powers_of(sympy.expand(-3 * E ** 4), E)
    assert sympy.expand(fourth + 3 * E ** 4) == 0 and sympy.count_ops(fourth) < sympy.count_ops(sympy.expand(E ** 4))
    # m2 m4 is no multiple of e: writing it m4 e - m4^2 would subtract at run time what SymPy never formed
    assert in_powers_of(sympy.expand(m2 * m4 + m9), E) is None
    # terms of opposite signs: e (m9 - m10) + m2 m10 is taken out only where every term of q e meets its own sign
    mixed = sympy.expand(E * (m9 - m10) + m2 * m10)
    nested = in_powers_of(mixed, E)
    assert nested is None or sympy.expand(nested - mixed) == 0
    # a weight that is not rational (it would round): untouched
    assert in_powers_of(sympy.expand(sympy.Float(0.3) * E * m9 + m10), E) is None


@pytest.fixture(scope="module")
def shifted(tmp_path_factory):
    system = system_of(SPEC, Options(central=True))
    module = import_generated(system, tmp_path_factory.mktemp("shift4"))
    return system, module


def _arguments(module, trajectory, rng, count=6):
    """Discs 1 to 3 standard deviations of the position beside the mean of (pos, vel) at each step."""
    means = module.mean(trajectory)[:, :2]
    spread = np.sqrt(np.diagonal(module.covariance(trajectory)[:, :2, :2], axis1=1, axis2=2)).max(axis=1)
    angle = rng.uniform(0, 2 * np.pi, (len(trajectory), count))
    r = spread[:, None] * rng.uniform(0.5, 1.5, angle.shape)
    away = r + spread[:, None] * rng.uniform(1.0, 3.0, angle.shape)
    return {"ox": means[:, :1] + away * np.cos(angle), "oy": means[:, 1:] + away * np.sin(angle), "r": r}


def test_the_program_is_in_powers_of_e_and_equals_the_sums(shifted):
    system, module = shifted
    (near,) = system.constraints
    arg_symbols = near.arg_symbols
    means = dict(near.means)
    moment = sympy.symbols(f"m0:{system.n_moments}", real=True)

    def total(terms):
        return sympy.Add(*[c.xreplace({s: moment[k] for s, k in means.items()})
                           * sympy.Mul(*[moment[i] for i in f]) for c, f in terms])

    shift = mean_shift(total(near.mean), arg_symbols)
    assert shift is not None and len(shift.args) == 2       # E[dpos^2] + E[dvel^2]
    from treeringc.backends.shared.risk_terms import by_carriers
    _, combinations = by_carriers(total(near.higher[1]), arg_symbols, scaled=True)
    assert sum(in_powers_of(c, shift) is not None for _, c in combinations) >= 5
    trajectory = module.propagate(module.initial_moments(), STEPS)
    given = _arguments(module, trajectory, np.random.default_rng(7))
    got = module.constraint_central_moments(trajectory[:, None], "near", **given)
    sums = [total(near.mean), total(near.variance)] + [total(terms) for terms in near.higher]
    for t in range(0, STEPS + 1, 3):
        for j in range(given["r"].shape[1]):
            point = {s: sympy.Float(given[name][t, j], 50) for s, name in zip(arg_symbols, ("ox", "oy", "r"))}
            point.update({moment[i]: sympy.Float(float(v), 50) for i, v in enumerate(trajectory[t])})
            for k, expression in enumerate(sums):
                want = float(expression.xreplace(point))
                assert got[k][t, j] == pytest.approx(want, rel=2e-15, abs=1e-300), (k, t, j)


WRAPPER = {"c": """#include "shift4.h"
void wrap(const double *m, const double *args, double *out)
{
    int k;
    shift4_constraint_central_moments_near(m, args, out);
    for (k = 0; k < 6; ++k) out[4 + k] = shift4_risk_near(m, args, k);
}
""", "cpp": """#include "shift4.hpp"
extern "C" void wrap(const double *m, const double *args, double *out)
{
    shift4::constraint_central_moments_near(m, args, out);
    for (int k = 0; k < 6; ++k) out[4 + k] = shift4::risk_near(m, args, k);
}
"""}
FLAGS = {"c": ("gcc", "-std=c99"), "cpp": ("g++", "-std=c++17")}


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None, reason="needs gcc and g++")
def test_c_and_cpp_equal_numpy(shifted, tmp_path):
    system, module = shifted
    for generated in render(system, "c") + render(system, "cpp"):
        (tmp_path / generated.name).write_text(generated.content)
    trajectory = module.propagate(module.initial_moments(), STEPS)
    given = _arguments(module, trajectory, np.random.default_rng(8))
    doubles = ctypes.POINTER(ctypes.c_double)
    want_moments = module.constraint_central_moments(trajectory[:, None], "near", **given)
    want_bounds = [module.risk(trajectory[:, None], "near", method, **given) for method in METHODS]
    for language, (compiler, standard) in FLAGS.items():
        (tmp_path / f"wrap_{language}.{language}").write_text(WRAPPER[language])
        sources = [tmp_path / f"wrap_{language}.{language}"] + ([tmp_path / "shift4.c"] if language == "c" else [])
        library = tmp_path / f"lib{language}.so"
        compile_cached([compiler, standard, "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-O1",
                        *map(str, sources), "-o", str(library)])
        lib = ctypes.CDLL(str(library))
        lib.wrap.argtypes = [doubles, doubles, doubles]
        for t in range(STEPS + 1):
            m = np.ascontiguousarray(trajectory[t])
            for j in range(given["r"].shape[1]):
                args = np.array([given["ox"][t, j], given["oy"][t, j], given["r"][t, j]])
                out = np.zeros(10)
                lib.wrap(m.ctypes.data_as(doubles), args.ctypes.data_as(doubles), out.ctypes.data_as(doubles))
                for k in range(4):
                    assert out[k] == pytest.approx(want_moments[k][t, j], rel=1e-13, abs=1e-300), (language, k)
                for k, want in enumerate(want_bounds):
                    assert out[4 + k] == pytest.approx(want[t, j], rel=1e-12, abs=1e-15), (language, METHODS[k])
                    assert 0 <= out[4 + k] <= 1
