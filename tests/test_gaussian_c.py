"""C and C++ normal starts (NAME_initial_moments_gaussian, NAME_initial_moments_default) against Python.

A driver per target reads mean (N_GAUSSIAN), cov (N_GAUSSIAN^2, row-major) and rest (N_REST), and prints the
return code and the moments of initial_moments_gaussian, then those of initial_moments_default. Every
file is compiled with the strict flags (-Wall -Wextra -Werror -pedantic) by gcc and g++ (two specs also by
clang and clang++); C also in float.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import c_harness as h
from conftest import ROOT, import_generated, selected_params, system_of
from test_gaussian_start import CORRELATED_DUBINS, MIXTURE, TWO_ANGLES, random_covariance

C_DRIVER = r"""
#include <stdio.h>
#include "{name}.h"
#define NG {P}_N_GAUSSIAN
#define NR {P}_N_REST
typedef {scalar} S;
static S mean[NG > 0 ? NG : 1], cov[NG * NG > 0 ? NG * NG : 1], rest[NR > 0 ? NR : 1], m[{P}_N_MOMENTS];

static void read_into(S *v, int n)
{{
    int i;
    double x;
    for (i = 0; i < n; ++i) {{
        if (scanf("%lf", &x) != 1) return;
        v[i] = (S)x;
    }}
}}

static void row(const char *tag)
{{
    int k;
    printf("%s", tag);
    for (k = 0; k < {P}_N_MOMENTS; ++k) printf(" %.17g", (double)m[k]);
    printf("\n");
}}

int main(void)
{{
    int code;
    read_into(mean, NG);
    read_into(cov, NG * NG);
    read_into(rest, NR);
    code = {name}_initial_moments_gaussian(mean, cov, NR ? rest : NULL, m);
    printf("code %d\n", code);
    row("gaussian");
{default}
    return 0;
}}
"""

CXX_DRIVER = r"""
#include <cstdio>
#include <vector>
#include "{name}.hpp"
namespace P = {name};

int main()
{{
    std::vector<double> mean(P::kNumGaussian), cov(P::kNumGaussian * P::kNumGaussian), rest(P::kNumRest);
    std::vector<double> m(P::kNumMoments);
    for (auto *v : {{&mean, &cov, &rest}})
        for (double &x : *v)
            if (std::scanf("%lf", &x) != 1) return 2;
    const int code = P::initial_moments_gaussian(mean.data(), cov.data(), P::kNumRest ? rest.data() : nullptr,
                                                 m.data());
    std::printf("code %d\ngaussian", code);
    for (double v : m) std::printf(" %.17g", v);
    std::printf("\n");
{default}
    return 0;
}}
"""

C_DEFAULT = '    {name}_initial_moments_default(m);\n    row("default");'
CXX_DEFAULT = ('    P::initial_moments_default(m.data());\n    std::printf("default");\n'
               '    for (double v : m) std::printf(" %.17g", v);\n    std::printf("\\n");')

SPECS = {
    "dubins_gaussian": ROOT / "specs" / "dubins_gaussian.yaml",
    "dubins": ROOT / "specs" / "dubins.yaml",
    "linear_gaussian": ROOT / "specs" / "linear_gaussian.yaml",
    "correlated_dubins": CORRELATED_DUBINS,
    "two_angles": TWO_ANGLES,
    "mixture": MIXTURE,
}


def build(system, language, directory: Path, precision="double", family="gnu") -> Path:
    return h.compile_cached(prepare(system, language, directory, precision, family))


def prepare(system, language, directory: Path, precision="double", family="gnu") -> list:
    """Write the target and its driver; the command that builds `directory/driver`."""
    h.write_generated(system, language, directory, precision)
    has_default = system.initial_default is not None
    if language == "c":
        scalar = "float" if precision == "float" else "double"
        source = C_DRIVER.format(name=system.name, P=system.name.upper(), scalar=scalar,
                                 default=C_DEFAULT.format(name=system.name) if has_default else "")
        driver = directory / "driver.c"
        command = [h.compiler("gcc" if family == "gnu" else "clang"), *h.C_FLAGS, "-O2", "-I", str(directory), str(directory / f"{system.name}.c"),
                   str(driver)]
    else:
        source = CXX_DRIVER.format(name=system.name, default=CXX_DEFAULT if has_default else "")
        driver = directory / "driver.cpp"
        command = [h.compiler("g++" if family == "gnu" else "clang++"), *h.CXX_FLAGS, "-O2", "-I", str(directory), str(driver)]
    if command[0] is None:
        pytest.skip("no compiler")
    driver.write_text(source)
    return command + ["-o", str(directory / "driver"), "-lm"]


# What each test builds (spec, language, precision, compiler family), from its name and parameters.
def _builds_of(params):
    test, name, language = params["test"], params.get("name"), params.get("language")
    if test == "test_gaussian_start_agrees_with_python":
        return [(name, language, "double", "gnu")]
    if test == "test_gaussian_start_with_clang":
        return [(name, language, "double", "clang")]
    if test == "test_correlating_independent_states_returns_1":
        return [("dubins", language, "double", "gnu")]
    if test == "test_c_float_gaussian_start":
        return [("dubins_gaussian", "c", "float", "gnu")]
    return []


@pytest.fixture(scope="module", autouse=True)
def builds_ahead(request, tmp_path_factory):
    """Submit every build the selected tests make (c_harness.submit), when the module starts: they compile on
    both cores beside the tests, and each test's own identical build then waits for that one."""
    systems = {}
    for params in selected_params(request):
        for name, language, precision, family in _builds_of(params):
            if name not in systems:
                systems[name] = system_of(SPECS[name])
            try:
                command = prepare(systems[name], language, tmp_path_factory.mktemp("ahead"), precision, family)
            except pytest.skip.Exception:
                continue
            h.submit(command)


def run(executable, mean, cov, rest):
    values = np.concatenate([np.ravel(mean), np.ravel(cov), np.ravel(rest)])
    result = subprocess.run([str(executable)], input=" ".join(repr(float(v)) for v in values) + "\n",
                            capture_output=True, text=True, timeout=60, check=True)
    rows = {}
    for line in result.stdout.splitlines():
        tag, _, rest_of_line = line.partition(" ")
        rows[tag] = np.array([float(v) for v in rest_of_line.split()])
    return rows


def a_start(system, rng):
    """A random normal start over the C target's normal states, covariance only within initial groups."""
    start = system.gaussian_start
    k = len(start.states)
    cov = random_covariance(rng, k) if k else np.zeros((0, 0))
    for a, b in start.independent:
        cov[a, b] = cov[b, a] = 0.0
    cov = cov + np.eye(k) * max(0.0, -np.linalg.eigvalsh(cov).min() + 1e-3) if k else cov
    return rng.normal(0, 1, k), cov, rng.uniform(0.5, 1.5, len(start.rest))


def python_reference(system, python, mean, cov, rest):
    start = system.gaussian_start
    names = [system.declared_states[i] for i in start.states]
    points = {system.declared_states[i]: v for i, v in zip(start.rest, rest)}
    return python.initial_moments_gaussian(mean, cov, states=names, **points)


def assert_close(actual, expected, tol, what):
    scale = np.maximum(np.abs(expected), 1.0)
    error = np.max(np.abs(actual - expected) / scale)
    assert error <= tol, f"{what}: relative error {error:.3g}"


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("name", sorted(SPECS))
def test_gaussian_start_agrees_with_python(tmp_path, name, language):
    system = system_of(SPECS[name])
    python = import_generated(system, tmp_path)
    executable = build(system, language, tmp_path / language)
    rng = np.random.default_rng(sum(name.encode()))
    for _ in range(3):
        mean, cov, rest = a_start(system, rng)
        rows = run(executable, mean, cov, rest)
        assert rows["code"][0] == 0
        assert_close(rows["gaussian"], python_reference(system, python, mean, cov, rest), 1e-12, f"{language} {name}")
        if system.initial_default is not None:
            assert_close(rows["default"], python.initial_moments(), 1e-12, f"{language} default {name}")
    assert ("default" in rows) == (system.initial_default is not None)


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("name", ["dubins_gaussian", "two_angles"])
def test_gaussian_start_with_clang(tmp_path, name, language):
    system = system_of(SPECS[name])
    python = import_generated(system, tmp_path)
    executable = build(system, language, tmp_path / language, family="clang")
    mean, cov, rest = a_start(system, np.random.default_rng(11))
    rows = run(executable, mean, cov, rest)
    assert rows["code"][0] == 0
    assert_close(rows["gaussian"], python_reference(system, python, mean, cov, rest), 1e-12, f"clang {language}")


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_correlating_independent_states_returns_1(tmp_path, language):
    system = system_of(SPECS["dubins"])
    executable = build(system, language, tmp_path)
    cov = np.diag([0.1, 0.1, 0.0, 0.01])
    assert run(executable, np.zeros(4), cov, [])["code"][0] == 0
    cov[3, 0] = 1e-3      # x and theta: independent at t = 0 in this spec (the lower triangle is checked too)
    rows = run(executable, np.zeros(4), cov, [])
    assert rows["code"][0] == 1


def test_c_float_gaussian_start(tmp_path):
    system = system_of(SPECS["dubins_gaussian"])
    python = import_generated(system, tmp_path)
    executable = build(system, "c", tmp_path / "c", "float")
    mean, cov, rest = a_start(system, np.random.default_rng(3))
    rows = run(executable, mean, cov, rest)
    assert_close(rows["gaussian"], python_reference(system, python, mean, cov, rest), 1e-5, "C float")
