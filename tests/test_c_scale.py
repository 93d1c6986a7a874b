"""The C/C++ start functions as data (backends/shared/c_start_tables, issue 29) against their straight-line form
and the numpy module, and the table step's tiled step_batch against its step.

Each spec is rendered twice in C (and two in C++), `--step-style straight` (straight-line starts) and `table`
(the starts as tables), with the Gaussian groups' programs cut into parts of three assignments so that several
parts are exercised; every file compiles with -Wall -Wextra -Werror -pedantic. A driver reads a normal start
(mean, cov, rest), a moment vector v and a point x0, and prints initial_moments_gaussian's code and moments,
initial_moments(x0) and, in central coordinates, to_raw(v), from_raw(v) and both in place (out == in). The
table form equals the straight-line form to 1e-14 relative (the products are the same, the sums run in
another order) and the numpy module's initial_moments_gaussian / initial_moments / to_raw / from_raw to 1e-12.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import c_harness as h
from conftest import ROOT, Ahead, import_generated, selected_params, system_of
from test_gaussian_c import a_start, python_reference
from test_gaussian_start import CORRELATED_DUBINS, MIXTURE
from treeringc import render
from treeringc.backends.shared import c_start_tables
from treeringc.options import Options


def chain(n: int) -> str:
    lines = "".join(f"  x{i}: 0.5*x{i}{f' + 0.1*x{i - 1}' if i else ''} + w\n" for i in range(n))
    names = ", ".join(f"x{i}" for i in range(n))
    return (f"treeringc: 1\nname: chain{n}\nstates:\n{lines}disturbances:\n  w: {{dist: normal, std: 1}}\n"
            f"initial:\n" + "".join(f"  x{i}: {{dist: normal, mean: 0.{i + 1}, std: 0.5}}\n" for i in range(n))
            + f"moments: [{{order: 2, of: [{names}]}}]\n")


JOINT_CHAIN = chain(5) + "dependent: [[x0, x1, x2, x3, x4]]\n"
SPECS = {
    "dubins_gaussian": ROOT / "specs" / "dubins_gaussian.yaml",
    "linear_gaussian": ROOT / "specs" / "linear_gaussian.yaml",
    "correlated_dubins": CORRELATED_DUBINS,
    "mixture": MIXTURE,
    "chain6": chain(6),
    "joint_chain": JOINT_CHAIN,
}
COORDINATES = {"central": True, "raw": False}
# C for every spec, C++ (the same templates' macros over Scalar) for two
CASES = [(name, coordinates, language) for name in sorted(SPECS) for coordinates in sorted(COORDINATES)
         for language in (("c", "cpp") if name in ("correlated_dubins", "joint_chain") else ("c",))]

C_DRIVER = r"""
#include <stdio.h>
#include "{name}.h"
#define NG {P}_N_GAUSSIAN
#define NR {P}_N_REST
#define NM {P}_N_MOMENTS
static double mean[NG > 0 ? NG : 1], cov[NG * NG > 0 ? NG * NG : 1], rest[NR > 0 ? NR : 1], v[NM], m[NM];
static double x0[{P}_N_STATES];

static void read_into(double *x, int n)
{{
    int i;
    for (i = 0; i < n; ++i) {{
        if (scanf("%lf", &x[i]) != 1) return;
    }}
}}

static void row(const char *tag, const double *x)
{{
    int k;
    printf("%s", tag);
    for (k = 0; k < NM; ++k) printf(" %.17g", x[k]);
    printf("\n");
}}

int main(void)
{{
    int code, k;
    read_into(mean, NG);
    read_into(cov, NG * NG);
    read_into(rest, NR);
    read_into(v, NM);
    read_into(x0, {P}_N_STATES);
    code = {name}_initial_moments_gaussian(mean, cov, NR ? rest : NULL, m);
    printf("code %d\n", code);
    row("gaussian", m);
    {name}_initial_moments(x0, m);
    row("point", m);
{conversions}
    return 0;
}}
"""
C_CONVERSIONS = """    {name}_to_raw(v, m);
    row("to_raw", m);
    {name}_from_raw(v, m);
    row("from_raw", m);
    for (k = 0; k < NM; ++k) m[k] = v[k];
    {name}_to_raw(m, m);
    row("to_raw_inplace", m);
    for (k = 0; k < NM; ++k) m[k] = v[k];
    {name}_from_raw(m, m);
    row("from_raw_inplace", m);"""

CXX_DRIVER = r"""
#include <cstdio>
#include <vector>
#include "{name}.hpp"
namespace P = {name};

static void row(const char *tag, const std::vector<double> &x)
{{
    std::printf("%s", tag);
    for (double value : x) std::printf(" %.17g", value);
    std::printf("\n");
}}

int main()
{{
    std::vector<double> mean(P::kNumGaussian), cov(P::kNumGaussian * P::kNumGaussian), rest(P::kNumRest);
    std::vector<double> v(P::kNumMoments), m(P::kNumMoments), x0(P::kNumStates);
    for (auto *x : {{&mean, &cov, &rest, &v, &x0}})
        for (double &value : *x)
            if (std::scanf("%lf", &value) != 1) return 2;
    const int code = P::initial_moments_gaussian(mean.data(), cov.data(), P::kNumRest ? rest.data() : nullptr,
                                                 m.data());
    std::printf("code %d\n", code);
    row("gaussian", m);
    P::initial_moments(x0.data(), m.data());
    row("point", m);
{conversions}
    return 0;
}}
"""
CXX_CONVERSIONS = """    P::to_raw(v.data(), m.data());
    row("to_raw", m);
    P::from_raw(v.data(), m.data());
    row("from_raw", m);
    m = v;
    P::to_raw(m.data(), m.data());
    row("to_raw_inplace", m);
    m = v;
    P::from_raw(m.data(), m.data());
    row("from_raw_inplace", m);"""


def _system(name: str, coordinates: str):
    return system_of(SPECS[name], Options(central=COORDINATES[coordinates]))


def _prepare(system, language: str, style: str, directory: Path) -> list:
    """Write the target in `style` and its driver; the command that builds `directory/driver`."""
    directory.mkdir(parents=True, exist_ok=True)
    for generated in render(system, language, options=Options(central=system.central, step_style=style)):
        (directory / generated.name).write_text(generated.content, encoding="utf-8")
    if language == "c":
        conversions = C_CONVERSIONS.format(name=system.name) if system.central else "    (void)k;"
        (directory / "driver.c").write_text(C_DRIVER.format(name=system.name, P=system.name.upper(),
                                                            conversions=conversions))
        command = [h.compiler("gcc"), *h.C_FLAGS, "-O2", "-I", str(directory), str(directory / f"{system.name}.c"),
                   str(directory / "driver.c")]
    else:
        (directory / "driver.cpp").write_text(CXX_DRIVER.format(
            name=system.name, conversions=CXX_CONVERSIONS if system.central else ""))
        command = [h.compiler("g++"), *h.CXX_FLAGS, "-O2", "-I", str(directory), str(directory / "driver.cpp")]
    if command[0] is None:
        pytest.skip("no compiler")
    return command + ["-o", str(directory / "driver"), "-lm"]


@pytest.fixture(autouse=True, scope="module")
def small_parts():
    """Parts of three assignments, so that the small specs' programs span several parts."""
    kept = c_start_tables.PROGRAM_CHUNK
    c_start_tables.PROGRAM_CHUNK = 3
    yield
    c_start_tables.PROGRAM_CHUNK = kept


@pytest.fixture(scope="module")
def builds(request, tmp_path_factory, small_parts):
    """(system, executables by style) per (spec, coordinates, language), every build submitted up front."""
    def make(key):
        name, coordinates, language = key
        system = _system(name, coordinates)
        pending = {style: h.submit(_prepare(system, language, style, tmp_path_factory.mktemp(style)))
                   for style in ("straight", "table")}
        return system, pending

    made = Ahead(make)
    for params in selected_params(request):
        if "name" in params:
            made.ahead((params["name"], params["coordinates"], params["language"]))
    return made


def _run(executable: Path, values) -> dict:
    result = subprocess.run([str(executable)], input=" ".join(repr(float(x)) for x in values) + "\n",
                            capture_output=True, text=True, timeout=60, check=True)
    rows = {}
    for line in result.stdout.splitlines():
        tag, _, rest = line.partition(" ")
        rows[tag] = np.array([float(x) for x in rest.split()])
    return rows


def _relative(actual, expected) -> float:
    return float(np.max(np.abs(actual - expected) / np.maximum(np.abs(expected), 1.0), initial=0.0))


@pytest.mark.parametrize("name, coordinates, language", CASES)
def test_table_starts_equal_straight_line_starts_and_the_numpy_module(builds, tmp_path, name, coordinates, language):
    system, pending = builds((name, coordinates, language))
    executables = {style: job.result() for style, job in pending.items()}
    python = import_generated(system, tmp_path)
    rng = np.random.default_rng(sum(name.encode()) + len(coordinates))
    for _ in range(2):
        mean, cov, rest = a_start(system, rng)
        v = rng.uniform(0.5, 1.5, system.n_moments)
        x0 = rng.uniform(-1.0, 1.0, len(system.declared_states))
        inputs = np.concatenate([np.ravel(mean), np.ravel(cov), np.ravel(rest), v, x0])
        straight, table = (_run(executables[style], inputs) for style in ("straight", "table"))
        assert table["code"][0] == straight["code"][0] == 0
        assert set(table) == set(straight)
        for tag in straight:
            assert _relative(table[tag], straight[tag]) <= 1e-14, f"{tag}: table against straight-line"
        expected = python_reference(system, python, mean, cov, rest)
        assert _relative(table["gaussian"], expected) <= 1e-12
        assert np.array_equal(table["point"], straight["point"])   # the same products, left to right
        point = python.initial_moments(**dict(zip(system.declared_states, x0)))
        assert _relative(table["point"], point) <= 1e-12
        if system.central:
            assert _relative(table["to_raw"], python.to_raw(v)) <= 1e-12
            assert _relative(table["from_raw"], python.from_raw(v)) <= 1e-12
            assert np.array_equal(table["to_raw_inplace"], table["to_raw"])
            assert np.array_equal(table["from_raw_inplace"], table["from_raw"])


@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
def test_table_start_refuses_what_the_straight_line_start_refuses(builds, coordinates):
    """Correlating two states the system treats as independent returns 1, a negative variance 2, in both forms."""
    system, pending = builds(("chain6", coordinates, "c"))
    for style, job in pending.items():
        mean, cov = np.zeros(6), np.eye(6)
        cov[0, 3] = cov[3, 0] = 0.1
        zeros = np.zeros(system.n_moments)
        assert _run(job.result(), np.concatenate([mean, cov.ravel(), zeros]))["code"][0] == 1, style
        cov = np.eye(6)
        cov[2, 2] = -1.0
        assert _run(job.result(), np.concatenate([mean, cov.ravel(), zeros]))["code"][0] == 2, style


def test_starts_become_data_past_the_threshold_and_not_when_forced_straight():
    system = _system("chain6", "central")
    big = type("Big", (), {"n_moments": c_start_tables.STARTS_AS_DATA_ABOVE + 1})()
    assert not c_start_tables.chosen(system, "auto", table_step=False)
    assert c_start_tables.chosen(system, "auto", table_step=True)
    assert c_start_tables.chosen(big, "auto", table_step=False)
    assert not c_start_tables.chosen(big, "straight", table_step=False)
    (header, source) = render(system, "c", options=Options(central=True, step_style="table"))
    assert "_gaussian_start_" in source.content and "_to_raw_order_" in source.content
    (header, source) = render(system, "c", options=Options(central=True, step_style="straight"))
    assert "_gaussian_start_" not in source.content and "_to_raw_order_" not in source.content


BATCH_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"
#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#define N {n}
static double aos[N * NM], soa[N * NM], out[N * NM], one[NM], aos_u[N * NI + 1], soa_u[N * NI + 1];

int main(void)
{{
    size_t j, k, ni = NI;   /* a variable: no always-false comparison without inputs */
    for (j = 0; j < N; ++j) {{
        for (k = 0; k < NM; ++k) {{
            if (scanf("%lf", &aos[j * NM + k]) != 1) return 2;
            soa[k * N + j] = aos[j * NM + k];
        }}
        for (k = 0; k < ni; ++k) {{
            if (scanf("%lf", &aos_u[j * NI + k]) != 1) return 2;
            soa_u[k * N + j] = aos_u[j * NI + k];
        }}
    }}
    {name}_step_batch(N, soa, NI ? soa_u : NULL, out);
    {name}_step_batch(N, soa, NI ? soa_u : NULL, soa);   /* in place */
    for (j = 0; j < N; ++j) {{
        {name}_step(aos + j * NM, NI ? aos_u + j * NI : NULL, one);
        printf("step");
        for (k = 0; k < NM; ++k) printf(" %.17g", one[k]);
        printf("\nbatch");
        for (k = 0; k < NM; ++k) printf(" %.17g", out[k * N + j]);
        printf("\ninplace");
        for (k = 0; k < NM; ++k) printf(" %.17g", soa[k * N + j]);
        printf("\n");
    }}
    return 0;
}}
"""

BATCH_CXX = r"""
#include <cstdio>
#include <vector>
#include "{name}.hpp"
namespace P = {name};

int main()
{{
    std::size_t ni = P::kNumInputs;   // a variable: no always-false comparison without inputs
    const std::size_t n = {n}, nm = P::kNumMoments;
    std::vector<double> aos(n * nm), soa(n * nm), out(n * nm), one(nm), aos_u(n * ni + 1), soa_u(n * ni + 1);
    for (std::size_t j = 0; j < n; ++j) {{
        for (std::size_t k = 0; k < nm; ++k) {{
            if (std::scanf("%lf", &aos[j * nm + k]) != 1) return 2;
            soa[k * n + j] = aos[j * nm + k];
        }}
        for (std::size_t k = 0; k < ni; ++k) {{
            if (std::scanf("%lf", &aos_u[j * ni + k]) != 1) return 2;
            soa_u[k * n + j] = aos_u[j * ni + k];
        }}
    }}
    const double *u = ni ? soa_u.data() : nullptr;
    P::step_batch(n, soa.data(), u, out.data());
    P::step_batch(n, soa.data(), u, soa.data());
    for (std::size_t j = 0; j < n; ++j) {{
        P::step(aos.data() + j * nm, ni ? aos_u.data() + j * ni : static_cast<const double *>(nullptr), one.data());
        std::printf("step");
        for (std::size_t k = 0; k < nm; ++k) std::printf(" %.17g", one[k]);
        std::printf("\nbatch");
        for (std::size_t k = 0; k < nm; ++k) std::printf(" %.17g", out[k * n + j]);
        std::printf("\ninplace");
        for (std::size_t k = 0; k < nm; ++k) std::printf(" %.17g", soa[k * n + j]);
        std::printf("\n");
    }}
    return 0;
}}
"""


def _batch_against_step(tmp_path, system, language: str, n: int, must_contain: str, flags=("-O2",)) -> None:
    """step_batch over n trajectories (out of place and in place) against step trajectory by trajectory, bit for
    bit, in the table step's C or C++ (`must_contain`: a text the generated step_batch has) built with `flags`."""
    options = Options(central=system.central, step_style="table")
    for generated in render(system, language, options=options):
        (tmp_path / generated.name).write_text(generated.content, encoding="utf-8")
        if generated.name.endswith((".c", ".hpp")):
            assert must_contain in generated.content and "step_tile_" in generated.content
    if language == "c":
        (tmp_path / "driver.c").write_text(BATCH_C.format(name=system.name, P=system.name.upper(), n=n))
        command = [h.compiler("gcc"), *h.C_FLAGS, *flags, "-I", str(tmp_path), str(tmp_path / f"{system.name}.c"),
                   str(tmp_path / "driver.c")]
    else:
        (tmp_path / "driver.cpp").write_text(BATCH_CXX.format(name=system.name, n=n))
        command = [h.compiler("g++"), *h.CXX_FLAGS, *flags, "-I", str(tmp_path), str(tmp_path / "driver.cpp")]
    if command[0] is None:
        pytest.skip("no compiler")
    executable = h.compile_cached(command + ["-o", str(tmp_path / "driver"), "-lm"])
    rng = np.random.default_rng(3)
    values = np.hstack([rng.uniform(0.2, 1.2, (n, system.n_moments)), rng.uniform(-0.5, 0.5, (n, len(system.inputs)))])
    result = subprocess.run([str(executable)], input=" ".join(map(repr, values.ravel().tolist())) + "\n",
                            capture_output=True, text=True, timeout=60, check=True)
    rows = {"step": [], "batch": [], "inplace": []}
    for line in result.stdout.splitlines():
        tag, _, rest = line.partition(" ")
        rows[tag].append([float(x) for x in rest.split()])
    step = np.array(rows["step"])
    assert step.shape == (n, system.n_moments)
    np.testing.assert_array_equal(np.array(rows["batch"]), step)
    np.testing.assert_array_equal(np.array(rows["inplace"]), step)


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("coordinates", sorted(COORDINATES))
def test_tiled_table_step_batch_equals_the_step_trajectory_by_trajectory(tmp_path, coordinates, language):
    """The car's forced table step is small enough to run step_batch over tiles of c_table.TILE trajectories
    side by side (C and C++ alike, shared/c_table_tile.jinja): two whole tiles and a part give the step's
    moments bit for bit, out of place and in place."""
    from treeringc.backends.shared import c_table

    system = system_of(ROOT / "specs" / "dubins.yaml", Options(central=COORDINATES[coordinates]))
    _batch_against_step(tmp_path, system, language, 2 * c_table.TILE + 3, f"tiles of {c_table.TILE}")


def _aliased_rows(n: int, n_moments: int) -> int:
    """The rows of a tile (besides the first) within a line of the first modulo c_table.ALIAS_PERIOD, as the
    generated step_batch counts them for doubles."""
    from treeringc.backends.shared import c_table

    offsets = (k * n * 8 % c_table.ALIAS_PERIOD for k in range(1, n_moments))
    return sum(o < c_table.LINE_BYTES or o > c_table.ALIAS_PERIOD - c_table.LINE_BYTES for o in offsets)


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("spec, n", [("dubins", 256), ("dubins", 1022), ("dubins-central", 256),
                                     ("unicycle_inputs", 512), ("unicycle_inputs", 1022)])
def test_blocked_table_step_batch_equals_the_step_trajectory_by_trajectory(tmp_path, spec, n, language):
    """Where the columns' stride aliases (256 or 512 trajectories: a power of two; 1022: 16 bytes short of two
    4 KiB pages, and neither a multiple of the tile nor of the block), step_batch copies blocks of
    c_table.BLOCK (or half as many) trajectories in and out row by row and steps them tile by tile: each trajectory is still the
    step's, bit for bit, out of place and in place, with inputs (weights per tile) and without."""
    from treeringc.backends.shared import c_table

    path = ROOT / "tests" / "data" / "unicycle_inputs.yaml" if spec == "unicycle_inputs" else ROOT / "specs" / "dubins.yaml"
    system = system_of(path, Options(central=spec.endswith("central")))
    assert _aliased_rows(n, system.n_moments) >= c_table.BLOCK_ALIASED_ROWS    # the blocks' path runs ...
    compiler = h.compiler("gcc" if language == "c" else "g++")
    if compiler is None:
        pytest.skip("no compiler")
    if not _targets(compiler, "-march=native", c_table.BLOCK_CONDITION):
        pytest.skip(f"the blocks are compiled where {c_table.BLOCK_CONDITION}; this machine's -march=native lacks it")
    # ... compiled in where the target has BLOCK_CONDITION (AVX): this machine's own, without contracting
    # multiply-adds into FMAs (g++ contracts the step and the tile differently, 3e-17 apart)
    _batch_against_step(tmp_path, system, language, n, "trajectories copied in row by row",
                        ("-O2", "-march=native", "-ffp-contract=off"))


def _targets(compiler: str, flag: str, condition: str) -> bool:
    """Whether `compiler flag` meets the preprocessor condition."""
    probe = f"#if {condition}\nint met;\n#else\n#error unmet\n#endif\n"
    language = "c++" if compiler.endswith("++") else "c"
    return subprocess.run([compiler, flag, "-x", language, "-fsyntax-only", "-"], input=probe, text=True,
                          capture_output=True).returncode == 0


def test_block_sizes_fit_the_scratch():
    """Whole blocks where the stride is a page or more and half blocks below it while both fit the scratch; half
    blocks alone where only they fit; none beyond (the step's arithmetic, not the layout, bounds it there)."""
    from treeringc.backends.shared import c_table

    whole, half = c_table.BLOCK, c_table.BLOCK // 2
    assert c_table.block_sizes(c_table.BLOCK_SCRATCH // whole) == [(whole, c_table.ALIAS_PERIOD), (half, 0)]
    assert c_table.block_sizes(c_table.BLOCK_SCRATCH // whole + 1) == [(half, 0)]
    assert c_table.block_sizes(c_table.BLOCK_SCRATCH // half + 1) == []
