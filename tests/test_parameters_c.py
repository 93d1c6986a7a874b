"""Run-time parameters in the C and C++ targets: NAME_prepare and the coefficient struct, against the same
spec compiled for Python with the parameter values substituted as constants (every number folded)."""
from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from c_harness import CXX_FLAGS, C_FLAGS, DUAL_CORE, compile_cached
from conftest import import_generated, system_of
from parametric_specs import SPECS, defaults, substituted
from test_parameters import assert_close, draw

from treeringc import render

STEPS = 100

C_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#if HAVE_PARAMS
#define NP {P}_N_PARAMS
#define CARG &c,
#else
#define NP {n_params}
#define CARG
#endif
#define NIB (NI > 0 ? NI : 1)
#define STEPS {steps}
typedef {scalar} S;

static double params[NP > 0 ? NP : 1];
static size_t ni = NI;   /* a variable: no always-false comparison warnings when NI is 0 */
static S m0[NM], u[STEPS * NIB], traj[(STEPS + 1) * NM], a[NM], b[NM], soa[2 * NM], soa_u[2 * NIB];

static void row(const char *tag, const S *v, size_t n, size_t stride)
{{
    size_t i;
    printf("%s", tag);
    for (i = 0; i < n; ++i) printf(" %.17g", (double)v[i * stride]);
    printf("\n");
}}

int main(int argc, char **argv)
{{
    size_t t, k, i;
    double v;
#if HAVE_PARAMS
    {name}_coeffs c;
#endif
    int code = 0;
    (void)argv;
    (void)argc;
    for (i = 0; i < NP; ++i) if (scanf("%lf", &params[i]) != 1) return 2;
    for (i = 0; i < NM; ++i) {{ if (scanf("%lf", &v) != 1) return 2; m0[i] = (S)v; }}
    for (i = 0; i < STEPS * ni; ++i) {{ if (scanf("%lf", &v) != 1) return 2; u[i] = (S)v; }}
#if HAVE_PARAMS
    code = {name}_prepare(argc > 1 ? NULL : params, &c);
#endif
    printf("code %d\n", code);
    if (code) return 0;
#if HAVE_PARAMS
    for (i = 0; i < NP; ++i) printf("param %s %.17g\n", {name}_param_names[i], c.p[i]);
#endif
    {name}_propagate(CARG m0, STEPS, NI ? u : NULL, traj);
    for (t = 0; t <= STEPS; ++t) row("propagate", traj + t * NM, NM, 1);
    for (k = 0; k < NM; ++k) a[k] = m0[k];
    for (t = 0; t < STEPS; ++t) {{
        {name}_step(CARG a, NI ? u + t * NI : NULL, b);
        row("step", b, NM, 1);
        for (k = 0; k < NM; ++k) a[k] = b[k];
    }}
    for (k = 0; k < NM; ++k) soa[k * 2] = soa[k * 2 + 1] = m0[k];
    for (k = 0; k < ni; ++k) soa_u[k * 2] = soa_u[k * 2 + 1] = u[k];
    {name}_step_batch(CARG 2, soa, NI ? soa_u : NULL, soa);
    row("batch", soa, NM, 2);
    row("batch", soa + 1, NM, 2);
    return 0;
}}
"""

CXX_DRIVER = r"""
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include "{name}.hpp"

namespace ad {{
""" + DUAL_CORE + r"""inline Dual operator/(Dual a, Dual b) {{ return Dual(a.v / b.v, (a.d * b.v - a.v * b.d) / (b.v * b.v)); }}
inline bool operator>(Dual a, Dual b) {{ return a.v > b.v; }}
inline bool operator<(Dual a, Dual b) {{ return a.v < b.v; }}  // an approximate closure's row check
inline bool operator>=(Dual a, Dual b) {{ return a.v >= b.v; }}
inline bool operator==(Dual a, Dual b) {{ return a.v == b.v; }}
inline bool operator!=(Dual a, Dual b) {{ return a.v != b.v; }}
inline Dual exp(Dual a) {{ return Dual(std::exp(a.v), std::exp(a.v) * a.d); }}
inline Dual expm1(Dual a) {{ return Dual(std::expm1(a.v), std::exp(a.v) * a.d); }}
inline Dual log(Dual a) {{ return Dual(std::log(a.v), a.d / a.v); }}
inline Dual log1p(Dual a) {{ return Dual(std::log1p(a.v), a.d / (1.0 + a.v)); }}
inline Dual sqrt(Dual a) {{ return Dual(std::sqrt(a.v), a.d / (2.0 * std::sqrt(a.v))); }}
inline Dual atan(Dual a) {{ return Dual(std::atan(a.v), a.d / (1.0 + a.v * a.v)); }}
inline Dual abs(Dual a) {{ return a.v < 0 ? -a : a; }}
inline Dual pow(Dual a, Dual b) {{
    const double p = std::pow(a.v, b.v);
    return Dual(p, p * (b.v * a.d / a.v + (b.d != 0.0 ? std::log(a.v) * b.d : 0.0)));
}}
}}  // namespace ad

namespace P = {name};
#if HAVE_PARAMS
constexpr std::size_t NP = P::kNumParams;
#define CARG &c,
#else
constexpr std::size_t NP = {n_params};
#define CARG
#endif
constexpr std::size_t NM = P::kNumMoments, NI = P::kNumInputs;
constexpr std::size_t STEPS = {steps}, SEED = {seed};
static std::size_t ni = NI;  // a variable: no always-false comparison warnings when NI is 0

template <class S>
static int run(const double *params, const double *m0, const double *u, bool derivative)
{{
    S p[NP > 0 ? NP : 1], m[NM], traj[(STEPS + 1) * NM], uu[STEPS * (NI ? NI : 1)];
    for (std::size_t i = 0; i < NP; ++i) p[i] = S(params[i]);
    for (std::size_t i = 0; i < NM; ++i) m[i] = S(m0[i]);
    for (std::size_t i = 0; i < STEPS * ni; ++i) uu[i] = S(u[i]);
#if HAVE_PARAMS
    if constexpr (!std::is_same_v<S, double>) p[SEED] = S(params[SEED], 1.0);
    P::coeffs<S> c;
    const int code = P::prepare(p, &c);
#else
    (void)p;
    const int code = 0;
#endif
    std::printf("code %d\n", code);
    if (code) return 0;
    P::propagate(CARG m, STEPS, NI ? uu : nullptr, traj);
    for (std::size_t t = 0; t <= STEPS; ++t) {{
        std::printf(derivative ? "dpropagate" : "propagate");
        for (std::size_t k = 0; k < NM; ++k) {{
            if constexpr (std::is_same_v<S, double>) std::printf(" %.17g", traj[t * NM + k]);
            else std::printf(" %.17g", traj[t * NM + k].d);
        }}
        std::printf("\n");
    }}
    S soa[2 * NM];
    for (std::size_t k = 0; k < NM; ++k) soa[2 * k] = soa[2 * k + 1] = m[k];
    S soa_u[2 * (NI ? NI : 1)];
    for (std::size_t k = 0; k < ni; ++k) soa_u[2 * k] = soa_u[2 * k + 1] = uu[k];
    P::step_batch(CARG 2, soa, NI ? soa_u : nullptr, soa);
    if constexpr (std::is_same_v<S, double>) {{
        std::printf("batch");
        for (std::size_t k = 0; k < NM; ++k) std::printf(" %.17g", soa[2 * k + 1]);
        std::printf("\n");
    }}
    return 0;
}}

int main()
{{
    double params[NP > 0 ? NP : 1], m0[NM], u[STEPS * (NI ? NI : 1)];
    for (std::size_t i = 0; i < NP; ++i) if (std::scanf("%lf", &params[i]) != 1) return 2;
    for (std::size_t i = 0; i < NM; ++i) if (std::scanf("%lf", &m0[i]) != 1) return 2;
    for (std::size_t i = 0; i < STEPS * ni; ++i) if (std::scanf("%lf", &u[i]) != 1) return 2;
    run<double>(params, m0, u, false);
    if (HAVE_PARAMS) run<ad::Dual>(params, m0, u, true);
    return 0;
}}
"""


def _compile(tmp_path, system, language, precision="double", seed=0, n_params=None):
    """A driver of `system`'s C or C++; `n_params` (for a folded system) is how many numbers to read first."""
    tmp_path = tmp_path / f"{system.name}_{language}_{precision}_{len(system.parameters)}"
    tmp_path.mkdir()
    have = bool(system.parameters)
    n_params = len(system.parameters) if have else (n_params or 0)
    compiler = shutil.which("gcc" if language == "c" else "g++")
    if compiler is None:
        pytest.skip(f"no {'gcc' if language == 'c' else 'g++'}")
    for generated in render(system, language, precision=precision):
        (tmp_path / generated.name).write_text(generated.content)
    scalar = "float" if precision == "float" else "double"
    if language == "c":
        (tmp_path / "driver.c").write_text(C_DRIVER.format(name=system.name, P=system.name.upper(), steps=STEPS,
                                                           scalar=scalar, n_params=n_params))
        sources, flags = ["driver.c", f"{system.name}.c"], C_FLAGS
    else:
        (tmp_path / "driver.cpp").write_text(CXX_DRIVER.format(name=system.name, steps=STEPS, seed=seed,
                                                                 n_params=n_params))
        sources, flags = ["driver.cpp"], CXX_FLAGS
    binary = tmp_path / f"driver_{language}_{precision}"
    compile_cached([compiler, *flags, f"-DHAVE_PARAMS={int(have)}", "-O1", "-o", str(binary), *sources, "-lm"], cwd=tmp_path)
    return binary


def _run(binary, values, m0, u, *args):
    text = " ".join(repr(float(v)) for v in [*values, *m0, *(u.ravel() if u is not None else [])])
    out = subprocess.run([str(binary), *args], input=text, capture_output=True, text=True, check=True).stdout
    rows = {}
    for line in out.splitlines():
        tag, *rest = line.split()
        rows.setdefault(tag, []).append(rest)
    return rows


def _floats(rows, tag):
    return np.array([[float(x) for x in r] for r in rows[tag]])


def _reference(text, values, tmp_path, u, folded_cache={}):
    folded = import_generated(system_of(substituted(text, values)), tmp_path)
    m0 = folded.initial_moments(**{n: 0.3 for n in folded.DECLARED_STATES if n not in folded._LAWS})
    trajectory = folded.propagate(m0, STEPS, u) if u is not None else folded.propagate(m0, STEPS)
    return m0, trajectory


@pytest.mark.parametrize("name", sorted(SPECS))
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_and_cpp_equal_substituted_constants(name, language, tmp_path):
    """Against the same language's build of the spec with the values as constants, and against Python's."""
    text = SPECS[name]
    system = system_of(text)
    binary = _compile(tmp_path, system, language)
    rng = np.random.default_rng(sum(map(ord, name + language)))
    for draw_number in range(3):
        values = draw(text, rng) if draw_number else defaults(text)
        folded_system = system_of(substituted(text, values))
        folded_binary = _compile(tmp_path / f"draw{draw_number}", folded_system, language,
                                 n_params=len(values)) if (tmp_path / f"draw{draw_number}").mkdir() is None else None
        u = rng.uniform(-1, 1, (STEPS, len(system.inputs))) if system.inputs else None
        m0, python = _reference(text, values, tmp_path, u)
        numbers = [values[p.name] for p in system.parameters]
        rows, folded = _run(binary, numbers, m0, u), _run(folded_binary, numbers, m0, u)
        assert rows["code"][0] == ["0"]
        assert_close(_floats(rows, "propagate"), _floats(folded, "propagate"))
        assert_close(_floats(rows, "propagate"), python)
        assert_close(_floats(rows, "batch"), _floats(folded, "batch"))
        if language == "c":
            assert_close(_floats(rows, "step"), _floats(folded, "step"))
            np.testing.assert_array_equal(_floats(rows, "batch")[0], _floats(rows, "batch")[1])
            assert [float(r[1]) for r in rows["param"]] == numbers


def test_c_null_params_are_the_defaults(tmp_path):
    text = SPECS["car"]
    system = system_of(text)
    binary = _compile(tmp_path, system, "c")
    values = defaults(text)
    u = np.zeros((STEPS, 1))
    m0, expected = _reference(text, values, tmp_path, u)
    rows = _run(binary, [0.0] * len(values), m0, u, "defaults")
    assert [float(r[1]) for r in rows["param"]] == list(values.values())
    assert_close(_floats(rows, "propagate"), expected)


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("change, code", [
    ({"sigma_th": -0.1}, 2),           # the std of theta's initial law
    ({"v_max": 0.5}, 4),               # low >= high
    ({"dt": float("nan")}, 1),
    ({"sigma_v": float("inf")}, 3),
])
def test_prepare_returns_the_first_bad_parameter(change, code, language, tmp_path):
    text = SPECS["car"]
    system = system_of(text)
    binary = _compile(tmp_path, system, language)
    values = dict(defaults(text), **change)
    m0 = np.zeros(system.n_moments)
    rows = _run(binary, [values[p.name] for p in system.parameters], m0, np.zeros((STEPS, 1)))
    assert rows["code"][0] == [str(code)]
    assert "propagate" not in rows     # the driver never steps with bad coefficients


def test_cpp_dual_numbers_give_derivatives_with_respect_to_a_parameter(tmp_path):
    """d moments / d sigma_th through prepare and 100 steps, against central differences of the double path."""
    text = SPECS["car"]
    system = system_of(text)
    seed = [p.name for p in system.parameters].index("sigma_th")
    binary = _compile(tmp_path, system, "cpp", seed=seed)
    values = defaults(text)
    u = np.full((STEPS, 1), 0.2)
    m0 = import_generated(system, tmp_path).initial_moments()
    rows = _run(binary, list(values.values()), m0, u)
    derivative = _floats(rows, "dpropagate")
    h = 1e-6
    up = _floats(_run(binary, [v + h if n == "sigma_th" else v for n, v in values.items()], m0, u), "propagate")
    down = _floats(_run(binary, [v - h if n == "sigma_th" else v for n, v in values.items()], m0, u), "propagate")
    central = (up - down) / (2 * h)
    scale = np.abs(central).max()
    assert scale > 1e-3
    np.testing.assert_allclose(derivative, central, atol=1e-6 * scale, rtol=1e-5)


def test_float_precision_compiles_and_tracks_double(tmp_path):
    text = SPECS["trig"]
    system = system_of(text)
    binary = _compile(tmp_path, system, "c", "float")
    values = defaults(text)
    m0, expected = _reference(text, values, tmp_path, None)
    rows = _run(binary, list(values.values()), m0, None)
    np.testing.assert_allclose(_floats(rows, "propagate")[:20], expected[:20], atol=1e-4)


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_split_steps_take_the_coefficients_too(language, tmp_path, monkeypatch):
    """A step split into chunk functions (forced on a small system) equals the unsplit one."""
    from treeringc.backends.shared import c_family
    text = SPECS["car"]
    system = system_of(text)
    whole = _compile(tmp_path / "whole", system, language) if (tmp_path / "whole").mkdir() is None else None
    monkeypatch.setattr(c_family, "SPLIT_ABOVE", 4)
    monkeypatch.setattr(c_family, "CHUNK_SIZE", 5)
    split = _compile(tmp_path / "split", system, language) if (tmp_path / "split").mkdir() is None else None
    assert "chunk" in next(iter((tmp_path / "split").glob("*/pcar.*"))).read_text()
    values = draw(text, np.random.default_rng(5))
    u = np.random.default_rng(6).uniform(-1, 1, (STEPS, 1))
    m0 = import_generated(system, tmp_path).initial_moments(params=values)
    a, b = _run(whole, list(values.values()), m0, u), _run(split, list(values.values()), m0, u)
    assert_close(_floats(a, "propagate"), _floats(b, "propagate"), rtol=1e-14)
    assert_close(_floats(a, "batch"), _floats(b, "batch"), rtol=1e-14)


@pytest.mark.parametrize("name", sorted(SPECS))
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_table_step_reads_the_coefficients(name, language, tmp_path, monkeypatch):
    """The table step (forced) with parameters at drawn, non-default values equals the straight-line step to
    1e-13: prepared atoms, phase coefficients scaled by a parameter (pcar: cos(theta + dt*u)) and a
    parameter times an input (pmisc) are read from the coefficient struct."""
    from treeringc.backends.shared import c_table
    text = SPECS[name]
    system = system_of(text)
    straight = _compile(tmp_path / "straight", system, language) if (tmp_path / "straight").mkdir() is None else None
    monkeypatch.setattr(c_table, "TABLE_ABOVE", -1)
    table = _compile(tmp_path / "table", system, language) if (tmp_path / "table").mkdir() is None else None
    generated = next(iter((tmp_path / "table").glob(f"*/{system.name}.{'c' if language == 'c' else 'hpp'}"))).read_text()
    assert ("_coefficient_[" if language == "c" else "kCoefficient[") in generated
    rng = np.random.default_rng(sum(map(ord, "table" + name + language)))
    values = draw(text, rng)
    assert values != defaults(text)
    u = rng.uniform(-1, 1, (STEPS, len(system.inputs))) if system.inputs else None
    m0 = import_generated(system, tmp_path).initial_moments(
        params=values, **{n: 0.3 for n in system.declared_states if n not in import_generated(system, tmp_path)._LAWS})
    numbers = [values[p.name] for p in system.parameters]
    a, b = _run(straight, numbers, m0, u), _run(table, numbers, m0, u)
    assert a["code"][0] == b["code"][0] == ["0"]
    for tag in ("propagate", "batch") + (("step",) if language == "c" else ()):
        assert_close(_floats(b, tag), _floats(a, tag), rtol=1e-13)


def test_auto_stays_straight_for_small_systems_with_parameters():
    from treeringc.options import Options
    system = system_of(SPECS["car"])
    (header, source) = render(system, "c", options=Options(step_style="auto"))
    assert "pcar_prepare" in source.content and "static const" not in source.content.split("pcar_prepare")[0]
