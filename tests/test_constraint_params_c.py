"""Run-time parameters inside chance constraints in C and C++, raw and central coordinates.

The constraint functions of a parametric spec take the coefficient struct filled by NAME_prepare (C++:
coeffs<Scalar> and prepare) first, like the step, and read the parameters from it, as the Python module reads
params=: E[g], Var[g] and every risk bound equal Python's to 1e-12 at random parameter values, for a
constraint whose arguments multiply parameters (disc) and one reading parameters alone (lane). The libraries
are built at -O2 under -Wall -Wextra -Werror -pedantic, where g++ inlines the small constraint functions into
their callers; a C++ coeffs that no successful prepare filled holds NaN, so that even a caller that ignores
prepare's return code compiles warning-free (no maybe-uninitialized read) and gets NaN, not garbage.
"""
from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from conftest import import_generated, system_of
from treeringc import render
from treeringc.pipeline import Options
from test_constraints import PARAMETRIC_WRAPPER, check_wrapped

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("g++") is None,
                                reason="needs gcc and g++")

SPEC = """\
treeringc: 1
name: plin
parameters: {sigma: 0.05, margin: {default: 0.2, description: safety margin}, k: 1.5}
states:
  x: x + 0.1*v
  v: 0.9*v + 0.1*u + w
inputs: [u]
disturbances:
  w: {dist: normal, mean: 0, std: sigma}
initial: {x: {dist: normal, mean: 0, std: 0.1}, v: 1}
moments: [x, v]
constraints:
  disc: {violated_if: "(r + margin)^2 - (x - ox)^2 - k*(v - oy)^2 > 0", args: [ox, oy, r]}
  lane: {violated_if: "k*x*v - margin > 0"}
"""
NAMES = ("disc", "lane")
FLAGS = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]

# out = E[g], Var[g], then the bound of every method; returns prepare's code (test_constraints' wrapper for
# this spec's name)
WRAPPER = {language: text.replace("pcar", "plin") for language, text in PARAMETRIC_WRAPPER.items()}

# prepare's return code deliberately ignored: g++ -O2 inlines risk_lane here and must see no uninitialised read
UNCHECKED = """#include <cstdio>
#include <cstdlib>
#include "plin.hpp"
int main(int argc, char **argv)
{
    double params[plin::kNumParams], m[plin::kNumMoments];
    for (std::size_t i = 0; i < plin::kNumParams; ++i) params[i] = std::atof(argv[1 + i]);
    for (std::size_t i = 0; i < plin::kNumMoments; ++i) m[i] = std::atof(argv[1 + plin::kNumParams + i]);
    (void)argc;
    plin::coeffs<double> c;
    const int code = plin::prepare(params, &c);
    std::printf("%d %.17g\\n", code, plin::risk_lane(&c, m, nullptr, plin::kRiskCantelli));
    return 0;
}
"""


def _library(directory, sources, compiler, standard):
    library = directory / f"lib{compiler}.so"   # one path per library: ctypes caches by path
    subprocess.run([compiler, f"-std={standard}", *FLAGS, "-shared", "-fPIC", *map(str, sources), "-o",
                    str(library)], check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(library))


@pytest.fixture(scope="module", params=["raw", "central"])
def built(request, tmp_path_factory):
    """(Python module, {"c": library, "cpp": library}, options) of SPEC in one coordinate system."""
    directory = tmp_path_factory.mktemp(f"plin_{request.param}")
    options = Options(central=request.param == "central")
    system = system_of(SPEC, options)
    module = import_generated(system, directory)
    for generated in render(system, "c", options=options) + render(system, "cpp", options=options):
        (directory / generated.name).write_text(generated.content)
    for language in WRAPPER:
        (directory / f"wrap.{language}").write_text("".join(WRAPPER[language].format(name=n) for n in NAMES))
    libraries = {"c": _library(directory, [directory / "plin.c", directory / "wrap.c"], "gcc", "c99"),
                 "cpp": _library(directory, [directory / "wrap.cpp"], "g++", "c++17")}
    return module, libraries, directory


def _values(rng):
    return {"sigma": float(rng.uniform(0.01, 0.2)), "margin": float(rng.uniform(0.3, 1)),
            "k": float(rng.uniform(0.5, 3))}


def test_constraint_functions_equal_python(built):
    module, libraries, _ = built
    rng = np.random.default_rng(23)
    checked = 0
    for _ in range(3):
        values = _values(rng)
        params = np.array([values[name] for name in module.PARAMETERS])
        inputs = rng.uniform(-1, 1, (25, 1))
        trajectory = module.propagate(module.initial_moments(params=values), 25, inputs, params=values)
        for t in (1, 12, 25):
            m = np.ascontiguousarray(trajectory[t])
            for name in NAMES:
                given = {"ox": float(rng.uniform(-1, 3)), "oy": float(rng.uniform(0, 2)),
                         "r": float(rng.uniform(0.2, 2))} if name == "disc" else {}
                checked += check_wrapped(module, libraries, m, name, params, values, given)
    assert checked == 3 * 3 * 2 * 2
    # the parameters matter: a C function that ignored one would have failed above
    m = trajectory[12]
    for change in ({"margin": 0.0}, {"k": 0.5}):
        assert module.constraint_moments(m, "lane", params=dict(values, **change))[0] != \
            module.constraint_moments(m, "lane", params=values)[0]


def test_unchecked_prepare_compiles_warning_free_and_gives_nan(built):
    """The C++ risk functions inlined at -O2 after a prepare whose return code is ignored: no -Wmaybe-uninitialized
    (the coeffs members start as NaN), the risk equals Python's when prepare succeeds and is NaN when it fails."""
    module, _, directory = built
    (directory / "unchecked.cpp").write_text(UNCHECKED)
    program = directory / "unchecked"
    subprocess.run(["g++", "-std=c++17", *FLAGS, str(directory / "unchecked.cpp"), "-o", str(program)],
                   check=True, capture_output=True, text=True)
    values = _values(np.random.default_rng(3))
    m = module.propagate(module.initial_moments(params=values), 5, np.full((5, 1), 0.5), params=values)[5]

    def run(params):
        numbers = [repr(float(v)) for v in [params[name] for name in module.PARAMETERS] + list(m)]
        code, risk = subprocess.run([str(program), *numbers], check=True, capture_output=True,
                                    text=True).stdout.split()
        return int(code), float(risk)

    code, risk = run(values)
    assert code == 0
    assert risk == pytest.approx(float(module.risk(m, "lane", params=values)), rel=1e-12, abs=1e-15)
    code, risk = run(dict(values, sigma=-1.0))   # a negative std: prepare fails, c keeps its NaN
    assert code == 1 + list(module.PARAMETERS).index("sigma") and np.isnan(risk)
