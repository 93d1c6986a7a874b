"""Run-time coefficients (issue 24) in the C99 and C++17 backends: tan(delta), dt*v*tan(delta)/L inside cos/sin,
sqrt(v) and a disturbance at an input-dependent frequency (E[cos(dt v w)]) computed once per step.

Oracles, independent of the feature: the same spec with the inputs' values written in as constants (folded
at compile time; one compile per input value), equal to 1e-12 relative over 100 steps in both step styles,
raw and central, with and without run-time parameters; and a Monte Carlo of the un-lifted model under
varying inputs. The error path: a coefficient that is not finite (sqrt of a negative input, a NaN input)
makes step, propagate and step_batch return 1 + its index, named by NAME_coefficient_text.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from treeringc.errors import SpecError

from conftest import import_generated
from c_harness import CXX_FLAGS, C_FLAGS, compiler
from montecarlo import Z_LIMIT, lifted, worst_z_each
from treeringc import Options, build_system, load_spec, render

DATA = Path(__file__).parent / "data" / "runtime_coefficients"
STEPS = 100
BATCH = 5

C_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#define NIB (NI > 0 ? NI : 1)
#define STEPS {steps}
#define BATCH {batch}
#ifdef {P}_N_COEFFICIENTS
#define RUN(call) (call)
#else
#define RUN(call) ((call), 0)
#endif
typedef {scalar} S;

static size_t ni = NI;   /* a variable: k < 0 of a constant 0 is a -Wtype-limits warning */
static S u[STEPS * NIB], m0[NM], traj[(STEPS + 1) * NM], a[NM], bm[BATCH * NM], bu[BATCH * NIB];

static void row(const char *tag, const S *v, size_t n, size_t stride)
{{
    size_t i;
    printf("%s", tag);
    for (i = 0; i < n; ++i) printf(" %.17g", (double)v[i * stride]);
    printf("\n");
}}

static void code_line(const char *tag, int code)
{{
#ifdef {P}_N_COEFFICIENTS
    printf("%s %d %s\n", tag, code, {name}_coefficient_text(code));
#else
    printf("%s %d -\n", tag, code);
#endif
}}

int main(void)
{{
    size_t t, k, j;
    int code;
{prepare}
    for (k = 0; k < STEPS * ni; ++k) {{
        double v;
        if (scanf("%lf", &v) != 1) return 2;
        u[k] = (S)v;
    }}
    {name}_initial_moments_default(m0);
    code_line("propagate_code", RUN({name}_propagate({c}m0, STEPS, NI ? u : NULL, traj)));
    for (t = 0; t <= STEPS; ++t) row("propagate", traj + t * NM, NM, 1);
    for (k = 0; k < NM; ++k) a[k] = m0[k];
    for (t = 0; t < STEPS; ++t) {{
        code = RUN({name}_step({c}a, NI ? u + t * NI : NULL, a));
        code_line("step_code", code);
        if (code) break;
        row("step", a, NM, 1);
    }}
    /* trajectory j of the batch: row j of propagate, stepped with input row j */
    for (j = 0; j < BATCH; ++j) {{
        for (k = 0; k < NM; ++k) bm[k * BATCH + j] = traj[j * NM + k];
        for (k = 0; k < ni; ++k) bu[k * BATCH + j] = u[j * NI + k];
    }}
    code_line("batch_code", RUN({name}_step_batch({c}BATCH, bm, NI ? bu : NULL, bm)));
    for (j = 0; j < BATCH; ++j) row("batch", bm + j, NM, BATCH);
    return 0;
}}
"""

CXX_DRIVER = r"""
#include <cstdio>
#include <type_traits>
#include <vector>
#include "{name}.hpp"

namespace P = {name};
constexpr std::size_t NM = P::kNumMoments, NI = P::kNumInputs, STEPS = {steps}, BATCH = {batch};

template <class F>
static int run(F f)
{{
    if constexpr (std::is_void_v<decltype(f())>) {{
        f();
        return 0;
    }} else {{
        return f();
    }}
}}

static void row(const char *tag, const double *v, std::size_t n, std::size_t stride)
{{
    std::printf("%s", tag);
    for (std::size_t i = 0; i < n; ++i) std::printf(" %.17g", v[i * stride]);
    std::printf("\n");
}}

static void code_line(const char *tag, int code)
{{
    std::printf("%s %d %s\n", tag, code, {text});
}}

int main()
{{
{prepare}
    std::vector<double> u(STEPS * (NI ? NI : 1)), m0(NM), traj((STEPS + 1) * NM), a(NM), bm(BATCH * NM),
        bu(BATCH * (NI ? NI : 1));
    for (std::size_t k = 0; k < STEPS * NI; ++k) {{
        if (std::scanf("%lf", &u[k]) != 1) return 2;
    }}
    const double *inputs = NI ? u.data() : nullptr;
    P::initial_moments_default(m0.data());
    code_line("propagate_code", run([&] {{ return P::propagate({c}m0.data(), STEPS, inputs, traj.data()); }}));
    for (std::size_t t = 0; t <= STEPS; ++t) row("propagate", traj.data() + t * NM, NM, 1);
    a = m0;
    for (std::size_t t = 0; t < STEPS; ++t) {{
        const int code = run([&] {{ return P::step({c}a.data(), NI ? inputs + t * NI : nullptr, a.data()); }});
        code_line("step_code", code);
        if (code) break;
        row("step", a.data(), NM, 1);
    }}
    for (std::size_t j = 0; j < BATCH; ++j) {{
        for (std::size_t k = 0; k < NM; ++k) bm[k * BATCH + j] = traj[j * NM + k];
        for (std::size_t k = 0; k < NI; ++k) bu[k * BATCH + j] = u[j * NI + k];
    }}
    code_line("batch_code", run([&] {{ return P::step_batch({c}BATCH, bm.data(), NI ? bu.data() : nullptr, bm.data()); }}));
    for (std::size_t j = 0; j < BATCH; ++j) row("batch", bm.data() + j, NM, BATCH);
    return 0;
}}
"""

COMPILERS = {"c": [cc for cc in ("gcc", "clang") if compiler(cc)], "cpp": [cc for cc in ("g++", "clang++") if compiler(cc)]}


def system_of(path: Path, options: Options):
    return build_system(load_spec(str(path)), options)


def constant_spec(source: str, values: dict, tmp: Path) -> Path:
    """The spec with its inputs' values written in as constants (no inputs left)."""
    text = source.replace("constants: {", "constants: {" + ", ".join(f"{k}: {v!r}" for k, v in values.items()) + ", ")
    assert text != source, "the spec needs a constants: {...} line"
    text = re.sub(r"^inputs: .*\n", "", text, flags=re.M)
    text = text.replace("name: ", "name: k_", 1)
    path = tmp / f"constant_{abs(hash(tuple(values.items())))}.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def build(system, options: Options, language: str, cc: str, directory: Path) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for generated in render(system, language, options=options):
        (directory / generated.name).write_text(generated.content, encoding="utf-8")
    name, computed = system.name, bool(system.computed_atoms)
    if language == "c":
        prepare = (f"    {name}_coeffs coeffs;\n    if ({name}_prepare(NULL, &coeffs)) return 3;"
                   if system.parameters else "")
        driver = directory / "driver.c"
        driver.write_text(C_DRIVER.format(name=name, P=name.upper(), steps=STEPS, batch=BATCH, prepare=prepare,
                                          scalar="float" if options.precision == "float" else "double",
                                          c="&coeffs, " if system.parameters else ""), encoding="utf-8")
        command = [cc, *C_FLAGS, "-O2", "-I", str(directory), str(directory / f"{name}.c"), str(driver)]
    else:
        prepare = ("    P::coeffs<double> coeffs;\n    if (P::prepare<double>(nullptr, &coeffs)) return 3;"
                   if system.parameters else "")
        driver = directory / "driver.cpp"
        driver.write_text(CXX_DRIVER.format(name=name, steps=STEPS, batch=BATCH, prepare=prepare,
                                            c="&coeffs, " if system.parameters else "",
                                            text="P::coefficient_text(code)" if computed else '"-"'),
                          encoding="utf-8")
        command = [cc, *CXX_FLAGS, "-O2", "-I", str(directory), str(driver)]
    executable = directory / "driver"
    result = subprocess.run(command + ["-o", str(executable), "-lm"], capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(command)}\n{result.stderr}"
    return executable


def run(executable: Path, u: np.ndarray) -> dict:
    stdin = " ".join(repr(float(v)) for v in u.ravel()) + "\n"
    result = subprocess.run([str(executable)], input=stdin, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    out: dict = {}
    for line in result.stdout.splitlines():
        tag, _, rest = line.partition(" ")
        if tag.endswith("_code"):
            code, _, text = rest.partition(" ")
            out.setdefault(tag, []).append((int(code), text))
        else:
            out.setdefault(tag, []).append([float(v) for v in rest.split()])
    return {tag: (values if tag.endswith("_code") else np.array(values)) for tag, values in out.items()}


def close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    """Equal to `rtol` relative, each moment against the largest it reaches (a moment that starts at 0, like
    E[y], has no relative error of its own there)."""
    assert actual.shape == expected.shape
    scale = np.max(np.abs(expected), axis=0, keepdims=True)
    error = np.abs(actual - expected) / scale
    assert np.all(error <= rtol), f"relative error {np.nanmax(error):.3g} > {rtol:g}"


CONSTANT_INPUTS = [{"v": 1.3, "delta": 0.2}, {"v": 0.35, "delta": -0.45}]


TOLERANCE = 1e-12   # raw and central (central merged coefficients are rewritten in expm1: ir.parameters)


@pytest.mark.parametrize("spec", ["bike_rtc.yaml", "bike_rtc_params.yaml"])
@pytest.mark.parametrize("central", [False, True])
def test_constant_inputs_equal_the_spec_with_them_written_in(spec, central, tmp_path):
    """Both step styles and both languages, against the folded spec, over 100 steps (TOLERANCE)."""
    source = (DATA / spec).read_text(encoding="utf-8")
    for number, values in enumerate(CONSTANT_INPUTS):
        options = Options(central=central, step_style="straight")
        oracle_system = system_of(constant_spec(source, values, tmp_path), options)
        assert not oracle_system.computed_atoms and not oracle_system.inputs
        oracle = run(build(oracle_system, options, "c", "gcc", tmp_path / f"oracle{number}"), np.zeros(0))
        u = np.tile([values["v"], values["delta"]], (STEPS, 1))
        for style in ("straight", "table"):
            options = Options(central=central, step_style=style)
            system = system_of(DATA / spec, options)
            assert system.computed_atoms
            for language in ("c", "cpp"):
                out = run(build(system, options, language, COMPILERS[language][0],
                                tmp_path / f"{number}_{style}_{language}"), u)
                assert [c for c, _ in out["propagate_code"]] == [0]
                close(out["propagate"], oracle["propagate"], TOLERANCE)
                close(out["step"], oracle["propagate"][1:], TOLERANCE)
                close(out["batch"], out["propagate"][1:BATCH + 1], 1e-12)


def varying_inputs() -> np.ndarray:
    t = np.arange(STEPS)
    return np.stack([1.0 + 0.6 * np.sin(0.07 * t), 0.4 * np.cos(0.05 * t) - 0.1], axis=1)


def simulate(u: np.ndarray, samples: int, seed: int):
    """Monte Carlo of bike_rtc.yaml itself (not its lifted form): yields (t, variables) for t = 0..STEPS."""
    rng = np.random.default_rng(seed)
    dt, length = 0.1, 2.5
    x = rng.normal(0.0, 0.1, samples)
    y = np.zeros(samples)
    theta = rng.normal(0.1, 0.05, samples)
    yield 0, lifted({"x": x, "y": y, "theta": theta}, ["theta"])
    for t in range(STEPS):
        v, delta = u[t]
        w, w2 = rng.normal(0.0, 0.05, samples), rng.normal(0.0, 0.1, samples)
        x, y, theta = (x + dt * v * np.cos(theta) + dt * np.sqrt(v) * w2, y + dt * v * np.sin(theta),
                       theta + dt * v * np.tan(delta) / length + dt * v * w)
        yield t + 1, lifted({"x": x, "y": y, "theta": theta}, ["theta"])


@pytest.mark.parametrize("style", ["straight", "table"])
def test_varying_inputs_match_monte_carlo(style, tmp_path):
    options = Options(step_style=style, central=False)     # worst_z reads raw moments
    system = system_of(DATA / "bike_rtc.yaml", options)
    u = varying_inputs()
    trajectories = {}
    for language in ("c", "cpp"):
        for cc in COMPILERS[language]:
            out = run(build(system, options, language, cc, tmp_path / f"{language}_{cc}"), u)
            assert [c for c, _ in out["propagate_code"]] == [0]
            trajectories[f"{language} {cc}"] = out["propagate"]
    # each program's trajectory against the same 100,000 paths, their statistics computed once
    worst = worst_z_each(SimpleNamespace(MOMENTS=system.moments), trajectories, simulate(u, 100_000, seed=24))
    for label, (z, name, t) in worst.items():
        assert z < Z_LIMIT, f"{label}: |z| = {z:.2f} at {name}, step {t}"


def test_float_precision_follows_double(tmp_path):
    system = system_of(DATA / "bike_rtc_params.yaml", Options())
    u = varying_inputs()
    double = run(build(system, Options(), "c", "gcc", tmp_path / "double"), u)
    single = run(build(system, Options(precision="float"), "c", "gcc", tmp_path / "float"), u)
    close(single["propagate"], double["propagate"], 2e-4)


def expected_code(system, text: str) -> int:
    texts = [system.input_atoms[j].text for j in system.computed_atoms]
    return texts.index(text) + 1


@pytest.mark.parametrize("style", ["straight", "table"])
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_invalid_coefficients_return_their_code(style, language, tmp_path):
    """sqrt of a negative speed at step 3, a NaN steering angle at step 1 of the batch: codes, never a silent
    NaN; propagate stops with NaN rows from the failed step on."""
    options = Options(step_style=style)
    system = system_of(DATA / "bike_rtc.yaml", options)
    executable = build(system, options, language, COMPILERS[language][0], tmp_path)
    sqrt_code = expected_code(system, "sqrt(v)")
    first_with_delta = next(k + 1 for k, j in enumerate(system.computed_atoms)
                            if "delta" in system.input_atoms[j].inputs_read)

    u = varying_inputs()
    u[3, 0] = -0.5
    out = run(executable, u)
    assert out["propagate_code"] == [(sqrt_code, "sqrt(v)")]
    assert np.all(np.isfinite(out["propagate"][:4])) and np.all(np.isnan(out["propagate"][4:]))
    assert out["step_code"][-1] == (sqrt_code, "sqrt(v)") and len(out["step"]) == 3
    # batch: trajectory 3 reads the negative speed; the others are stepped as propagate steps them
    assert out["batch_code"] == [(sqrt_code, "sqrt(v)")]
    good = [0, 1, 2]   # trajectory 4 starts from row 4 of propagate, NaN after the failed step
    close(out["batch"][good], np.array([run(executable, varying_inputs())["propagate"][j + 1] for j in good]), 1e-12)

    u = varying_inputs()
    u[1, 1] = np.nan
    out = run(executable, u)
    text = system.input_atoms[system.computed_atoms[first_with_delta - 1]].text
    assert out["propagate_code"] == [(first_with_delta, text)]
    assert np.all(np.isnan(out["propagate"][2:]))
    assert out["batch_code"] == [(first_with_delta, text)]


def test_specs_without_run_time_coefficients_keep_void_steps():
    system = system_of(Path(__file__).parent / "data" / "unicycle_inputs.yaml", Options())
    header = {f.name: f.content for f in render(system, "c")}["unicycle.h"]
    assert "void unicycle_step(" in header and "N_COEFFICIENTS" not in header


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_split_step_computes_the_coefficients_once_for_every_chunk(language, tmp_path, monkeypatch):
    """Above SPLIT_ABOVE moments the step is split into chunks: the coefficients go into the atoms array
    (checked there), and the chunks read them; the same numbers as the one-function step."""
    from treeringc.backends.shared import c_family

    options = Options(step_style="straight")
    system = system_of(DATA / "bike_rtc_params.yaml", options)
    u = varying_inputs()
    whole = run(build(system, options, language, COMPILERS[language][0], tmp_path / "whole"), u)
    monkeypatch.setattr(c_family, "SPLIT_ABOVE", 4)
    monkeypatch.setattr(c_family, "CHUNK_SIZE", 4)
    executable = build(system, options, language, COMPILERS[language][0], tmp_path / "split")
    source = (tmp_path / "split" / (f"{system.name}.c" if language == "c" else f"{system.name}.hpp")).read_text()
    assert "chunk2" in source
    split = run(executable, u)
    close(split["propagate"], whole["propagate"], 1e-14)
    close(split["batch"], whole["batch"], 1e-14)
    u[2, 0] = -1.0
    out = run(executable, u)
    code = expected_code(system, "sqrt(v)")
    assert out["propagate_code"] == [(code, "sqrt(v)")] and out["step_code"][-1] == (code, "sqrt(v)")
    assert np.all(np.isfinite(out["propagate"][:3])) and np.all(np.isnan(out["propagate"][3:]))
    assert out["batch_code"] == [(code, "sqrt(v)")]
    close(out["batch"][:2], whole["batch"][:2], 1e-14)


def test_program_printers_spell_every_function():
    """What the step program may call, in C (double and float) and C++: C math functions of the precision,
    integer powers as products, real powers through pow; C++ unqualified (argument-dependent lookup)."""
    import sympy

    from treeringc.backends.c.printer import CStepProgramPrinter
    from treeringc.backends.cpp.printer import CppStepProgramPrinter

    x, y = sympy.symbols("u0 u1", real=True)
    expressions = [sympy.tan(x), sympy.atan2(x, y), sympy.Min(x, y), sympy.Max(x, y), sympy.tanh(x),
                   sympy.Abs(x), x ** sympy.Rational(3, 2), x ** 3, sympy.sqrt(x), sympy.log(x)]
    double = [CStepProgramPrinter("double").doprint(e) for e in expressions]
    single = [CStepProgramPrinter("float").doprint(e) for e in expressions]
    cxx = [CppStepProgramPrinter().doprint(e) for e in expressions]
    assert double == ["tan(u0)", "atan2(u0, u1)", "fmin(u0, u1)", "fmax(u0, u1)", "tanh(u0)", "fabs(u0)",
                      "pow(u0, 1.5)", "(u0 * u0 * u0)", "sqrt(u0)", "log(u0)"]
    assert single == ["tanf(u0)", "atan2f(u0, u1)", "fminf(u0, u1)", "fmaxf(u0, u1)", "tanhf(u0)", "fabsf(u0)",
                      "powf(u0, 1.5f)", "(u0 * u0 * u0)", "sqrtf(u0)", "logf(u0)"]
    assert cxx == ["tan(u0)", "atan2(u0, u1)", "min(u0, u1)", "max(u0, u1)", "tanh(u0)", "abs(u0)",
                   "pow(u0, Scalar(1.5))", "(u0 * u0 * u0)", "sqrt(u0)", "log(u0)"]


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_run_time_exponential_computes_the_coefficients_once_per_step(language, tmp_path):
    """An exact SDE with u in A(u), tan(u) and sqrt(u) in b(u): against the spec with u written in (whose
    exponential is folded), and the error path (sqrt of a negative input); tan(u) inside A is refused."""
    source = (DATA / "sde_rtc.yaml").read_text(encoding="utf-8")
    system = system_of(DATA / "sde_rtc.yaml", Options())
    assert system.exponential is not None and system.computed_atoms
    executable = build(system, Options(), language, COMPILERS[language][0], tmp_path / "rtc")
    for number, value in enumerate([0.4, 1.1]):
        oracle_system = system_of(constant_spec(source, {"u": value}, tmp_path), Options())
        oracle = run(build(oracle_system, Options(), "c", "gcc", tmp_path / f"oracle{number}"), np.zeros(0))
        out = run(executable, np.full((STEPS, 1), value))
        assert [c for c, _ in out["propagate_code"]] == [0]
        close(out["propagate"], oracle["propagate"], 1e-12)
        close(out["batch"], out["propagate"][1:BATCH + 1], 1e-12)
    u = np.full((STEPS, 1), 0.4)
    u[2, 0] = -0.1
    out = run(executable, u)
    code = expected_code(system, "sqrt(u)")
    assert out["propagate_code"] == [(code, "sqrt(u)")] and np.all(np.isnan(out["propagate"][3:]))
    assert out["batch_code"] == [(code, "sqrt(u)")]
    inside = source.replace("drift: -u*x + tan(u) + s*sqrt(u)", "drift: -tan(u)*x + s*sqrt(u)")
    (tmp_path / "inside.yaml").write_text(inside, encoding="utf-8")
    with pytest.raises(SpecError, match=r"run-time coefficient tan\(u\) multiplying moments"):
        system_of(tmp_path / "inside.yaml", Options())



@pytest.mark.parametrize("language", ["python", "jax"])
def test_run_time_exponential_with_computed_coefficients_in_python_and_jax(language, tmp_path):
    """The same exact SDE (u in A(u), tan(u) and sqrt(u) in b(u)) in the numpy and JAX modules: propagate at a
    held u equals the module of the spec with u written in, and a batch of two inputs each (the numpy module's
    atoms read the computed coefficients before they were assigned: NameError on main)."""
    if language == "jax":
        jax = pytest.importorskip("jax")
        jax.config.update("jax_enable_x64", True)
    source = (DATA / "sde_rtc.yaml").read_text(encoding="utf-8")
    module = import_generated(system_of(DATA / "sde_rtc.yaml", Options()), tmp_path, language)
    m0 = np.asarray(module.initial_moments())
    for number, value in enumerate([0.4, 1.1]):
        oracle_system = system_of(constant_spec(source, {"u": value}, tmp_path), Options())
        (oracle_dir := tmp_path / f"oracle{number}").mkdir()
        oracle = import_generated(oracle_system, oracle_dir).propagate(m0, STEPS)
        close(np.asarray(module.propagate(m0, STEPS, np.full((STEPS, 1), value))), oracle, 1e-12)
        close(np.asarray(module.step(m0, np.array([value]))), oracle[1], 1e-12)
    both = np.asarray(module.step(np.stack([m0, m0]), np.array([[0.4], [1.1]])))
    close(both[1], np.asarray(module.step(m0, np.array([1.1]))), 1e-14)

def held_inputs() -> np.ndarray:
    """Controls held for runs of 1, 3, 40 (across propagate's coefficient blocks of up to 32 steps), 2 and 54
    steps; -0.0 after 0.0 is a change of bits, so it is computed afresh (and gives the same numbers)."""
    runs = [(1, (1.2, 0.3)), (3, (0.8, -0.2)), (40, (1.5, 0.1)), (2, (1.5, 0.0)), (54, (1.5, -0.0))]
    return np.array([row for length, row in runs for _ in range(length)])


@pytest.mark.parametrize("central", [False, True])
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_held_inputs_reuse_the_coefficients_bit_for_bit(language, central, tmp_path):
    """propagate reads a held step's coefficients from the step before: bit for bit what step (which computes
    them every time) gives, across block boundaries; a failing held input still returns its code at its
    first step, NaN rows after it."""
    options = Options(step_style="straight", central=central)
    system = system_of(DATA / "bike_rtc.yaml", options)
    executable = build(system, options, language, COMPILERS[language][0], tmp_path)
    source = (tmp_path / (f"{system.name}.c" if language == "c" else f"{system.name}.hpp")).read_text()
    assert "memcmp" in source     # the blocked propagate, which holds coefficients
    u = held_inputs()
    assert u.shape == (STEPS, 2)
    out = run(executable, u)
    assert [c for c, _ in out["propagate_code"]] == [0]
    assert np.array_equal(out["propagate"][1:], out["step"])
    u[37:, 0] = -0.5           # sqrt(v) fails at step 37, inside a held run, and stays held after it
    out = run(executable, u)
    code = expected_code(system, "sqrt(v)")
    assert out["propagate_code"] == [(code, "sqrt(v)")]
    assert np.array_equal(out["propagate"][1:38], out["step"]) and np.all(np.isnan(out["propagate"][38:]))
