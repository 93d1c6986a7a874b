"""The table step (c_table: the update as static const tables driven by loops) of the C and C++ targets agrees
with the generated Python module like the straight-line step does, and with the straight-line C step to
1e-13 relative; it compiles warning-free (-Wall -Wextra -Werror -pedantic, C99 and C++17 for four scalar
types), its step_batch vectorises, and `--step-style` / the size threshold choose it.

The table step is forced on small systems (the car; the unicycle with cos/sin input atoms; a system whose
updates read no moment; a car with an input inside cos/sin and a cross term, also in central coordinates; a
linear chain with an additive input, unrolled, with its loops and with the large-base paths forced) by lowering
c_table.TABLE_ABOVE, and on the order-4 car (145 moments, its loops kept) by the option."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import c_harness as h
from conftest import SPECS, Ahead, selected_params, system_of
from test_c_backends import DOUBLE_TOL, FLOAT_TOL, _make_case, assert_close, check_against_python
from treeringc import render
from treeringc.options import Options
from treeringc.backends.shared import c_table
HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
ANGLE_INPUT = """\
treeringc: 1
name: angles
inputs: [u, r]
states:
  x: x + 0.1*v*cos(th + 0.2*u)
  y: y + 0.1*v*sin(th + 0.2*u)
  v: 0.9*v + r + w
  th: th + 0.1*r + e
disturbances:
  w: {dist: normal, mean: 0.0, var: 0.01}
  e: {dist: normal, mean: 0.0, var: 0.001}
initial:
  x: {dist: normal, mean: 1.0, var: 0.1}
  y: {dist: normal, mean: 0.0, var: 0.1}
  v: {dist: normal, mean: 0.5, var: 0.01}
  th: {dist: normal, mean: 0.3, var: 0.01}
moments: [x, y, x*y, x^2, y^2]
"""
# tests/data/linear_chain.yaml, a linear chain with an additive input: few (input monomial, value) pairs against
# many weighted terms, so that step and step_batch compute the weighted values w[g] * v[c] once. Small, its
# table is unrolled and step_batch runs step over tiles of trajectories side by side ("linear"); "linear-sweeps"
# keeps the unrolled step but sweeps over blocks in step_batch (TILE_SCRATCH: the path of bases too large for
# a tile); "linear-loops" keeps the step's loops (UNROLL_BELOW: the tiles of a large table); "linear-terms" also
# forbids weighted values, shared sums, tiles and the batch's value rows (VALUES_ON_STACK, RICH_SCRATCH): the
# paths of the largest bases.
LOOPS = {"UNROLL_BELOW": -1}
BLOCKS = {"TILE_SCRATCH": 0}
PATCHES = {"linear-sweeps": BLOCKS, "linear-loops": LOOPS,
           "linear-terms": dict(LOOPS, **BLOCKS, VALUES_ON_STACK=0, RICH_SCRATCH=0)}
CASES = [next(p for p in SPECS if p.stem == "dubins"), DATA / "unicycle_inputs.yaml",
         DATA / "edge_constant_updates.yaml", "angles", "angles-central", "linear", "linear-sweeps", "linear-loops",
         "linear-terms"]


def spec_path(case, directory: Path) -> Path:
    if case in ("angles", "angles-central", "linear", "linear-sweeps", "linear-loops", "linear-terms"):
        path = directory / f"{case}.yaml"
        path.write_text(ANGLE_INPUT if case.startswith("angles") else (DATA / "linear_chain.yaml").read_text())
        return path
    return case


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    def make(param):
        directory = tmp_path_factory.mktemp("table_python")
        return _make_case(spec_path(param, directory), directory, central=param == "angles-central")
    return Ahead(make)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: c if isinstance(c, str) else c.stem)
def table_case(request, cases):
    """Each case in raw coordinates; the angle car also in central ones (means and central moments, whose
    table step reads the same kind of terms)."""
    return cases(request.param)


def forced(patch):
    patch.setattr(c_table, "TABLE_ABOVE", -1)


def prepare(case, language, directory, cc, table=True, **kwargs):
    """Write the case's C or C++ (the table step, or the straight-line one) and submit its build."""
    with pytest.MonkeyPatch.context() as patch:
        if table:
            forced(patch)
        for name, value in PATCHES.get(case.path.stem, {}).items():
            patch.setattr(c_table, name, value)
        prepare_function = h.prepare_c if language == "c" else h.prepare_cpp
        return h.submit(prepare_function(case.system, case.problem, directory, cc, **kwargs))


def check_text(case, language, directory, table=True):
    name = f"{case.system.name}.{'c' if language == 'c' else 'hpp'}"
    text = (directory / name).read_text()
    assert (f"{case.system.name}_coefficient" if language == "c" else "kCoefficient") in text or not table
    if table and case.path.stem.startswith("linear"):   # the path each linear case is there for
        weighted_values = ("linear_weighted_column_" if language == "c" else "kWeightedColumn") in text
        assert weighted_values == (case.path.stem != "linear-terms")
        assert ("_UNROLL_" in text) == (case.path.stem in ("linear", "linear-sweeps"))
        # the blocks only where a tile does not fit, in C and C++ alike, reading the step's tables (no own copies)
        batch_rows, tile = ("linear_batch_row_", "linear_step_tile_") if language == "c" else ("kBatchRow", "step_tile_")
        assert ("/* Blocks of " in text) == (case.path.stem in ("linear-sweeps", "linear-terms"))
        assert batch_rows not in text
        assert (tile in text) == (case.path.stem in ("linear", "linear-loops"))


SIMD_FLAGS = ("-O2", "-fopenmp-simd")


def _needed(params):
    """The builds a selected test uses: (case, language, compiler, step style)."""
    case, test = params.get("table_case"), params["test"]
    if test == "test_table_c_agrees_with_python_and_with_the_straight_line_step":
        return [(case, "c", params["kind"], style) for style in ("table", "straight")]
    if test == "test_table_c_in_float":
        return [(case, "c", "gcc", "float")]
    if test == "test_table_cpp_agrees_with_python":
        return [(case, "cpp", params["kind"], "table")]
    return []


@pytest.fixture(scope="module")
def built(request, cases, tmp_path_factory):
    """(directory, c_harness.Pending) of each build the module's selected tests use, all submitted when the
    module starts (in the order of its tests), so that they compile beside the tests; None without the
    compiler."""
    def make(key):
        param, language, kind, style = key
        cc = h.compiler(kind)
        if cc is None:
            return None
        directory = tmp_path_factory.mktemp(f"table_{language}_{kind.strip('+')}_{style}")
        case = cases(param)
        if language == "cpp":
            return directory, prepare(case, "cpp", directory, cc)
        if style == "float":
            return directory, prepare(case, "c", directory, cc, precision="float")
        return directory, prepare(case, "c", directory, cc, table=style == "table", extra=SIMD_FLAGS)
    made = Ahead(make)
    for params in selected_params(request):
        for key in _needed(params):
            made.ahead(key)
    return made


def _result(request, built, case, language, kind, style):
    """Wait for the build of the test's case, with the checks of its generated text."""
    made = built((request.node.callspec.params["table_case"], language, kind, style))
    if made is None:
        pytest.skip(f"{kind} is not installed")
    directory, pending = made
    executable = pending.result()
    check_text(case, language, directory, table=style != "straight")
    return executable


@pytest.mark.parametrize("kind", ["gcc", "clang"])
def test_table_c_agrees_with_python_and_with_the_straight_line_step(request, table_case, kind, built):
    table = h.run(_result(request, built, table_case, "c", kind, "table"), table_case.problem)
    straight = h.run(_result(request, built, table_case, "c", kind, "straight"), table_case.problem)
    check_against_python(table, table_case, DOUBLE_TOL, f"table C ({kind})")
    for what in ("propagate", "step", "batch"):
        assert_close(table[what], straight[what], 1e-13, f"table vs straight-line C {what}")
    np.testing.assert_array_equal(table["inplace"], table["step"])
    np.testing.assert_array_equal(table["batch_inplace"], table["batch"])
    # step and step_batch multiply in the same order: one trajectory of a batch is the step, bit for bit
    m, u = table_case.problem.batch_m, table_case.problem.batch_u
    assert table["batch"].shape == (m.shape[0], m.shape[1])


def test_table_c_in_float(request, table_case, built):
    result = h.run(_result(request, built, table_case, "c", "gcc", "float"), table_case.problem)
    check_against_python(result, table_case, FLOAT_TOL, "table C float")


@pytest.mark.parametrize("kind", ["g++", "clang++"])
def test_table_cpp_agrees_with_python(request, table_case, kind, built):
    driver = _result(request, built, table_case, "cpp", kind, "table")
    for scalar, tol in (("double", DOUBLE_TOL), ("long", DOUBLE_TOL), ("float", FLOAT_TOL), ("dual", DOUBLE_TOL)):
        result = h.run(driver, table_case.problem, scalar)
        check_against_python(result, table_case, tol, f"table C++ <{scalar}> ({kind})")
        np.testing.assert_array_equal(result["inplace"], result["step"])


def test_table_step_batch_vectorises(tmp_path):
    cc = h.compiler("gcc")
    if cc is None:
        pytest.skip("gcc is not installed")
    system = system_of(DATA / "unicycle_inputs.yaml")
    with pytest.MonkeyPatch.context() as patch:   # the sweeps over blocks of a large table, not unrolled
        patch.setattr(c_table, "UNROLL_BELOW", -1)
        patch.setattr(c_table, "TILE_SCRATCH", 0)
        generated_files = render(system, "c", options=Options(step_style="table"))
    for generated in generated_files:
        (tmp_path / generated.name).write_text(generated.content)
    result = subprocess.run([cc, "-std=c99", *h.WARNINGS, "-O3", "-fopenmp-simd", "-fopt-info-vec-optimized", "-c",
                             str(tmp_path / "unicycle.c"), "-o", str(tmp_path / "unicycle.o")],
                            capture_output=True, text=True, check=True)
    source = (tmp_path / "unicycle.c").read_text().splitlines()
    vectorised = {int(n) for n in re.findall(r"unicycle\.c:(\d+):\d+: optimized: loop vectorized", result.stderr)}
    term_loops = [k + 1 for k, line in enumerate(source) if "; ++j) o[j] " in line]
    assert term_loops and all(any(abs(line - v) <= 1 for v in vectorised) for line in term_loops), result.stderr


def test_step_style_option_and_threshold_choose_the_table():
    system = system_of(DATA / "unicycle_inputs.yaml")
    straight = render(system, "c")[1].content
    table = render(system, "c", options=Options(step_style="table"))[1].content
    assert "unicycle_coefficient_" in table and "unicycle_coefficient_" not in straight
    assert "_advance_" in straight and "_advance_" not in table
    assert c_table.size(system) <= c_table.TABLE_ABOVE     # small: auto keeps straight-line code
    assert render(system, "c", options=Options(step_style="straight"))[1].content.split("\n", 1)[1] == \
        straight.split("\n", 1)[1]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(c_table, "TABLE_ABOVE", c_table.size(system) - 1)
        assert "unicycle_coefficient_" in render(system, "c")[1].content


def test_order4_car_table_agrees_with_python(tmp_path):
    """145 moments through the option rather than the threshold (C, gcc -O1)."""
    cc = h.compiler("gcc")
    if cc is None:
        pytest.skip("gcc is not installed")
    case = _make_case(HERE.parent / "bench" / "specs" / "dubins_order4.yaml", tmp_path)
    with pytest.MonkeyPatch.context() as patch:   # its loops, shared sums and batch tiles (not unrolled)
        forced(patch)
        patch.setattr(c_table, "UNROLL_BELOW", -1)
        table_build = h.submit(h.prepare_c(case.system, case.problem, tmp_path / "c", cc, extra=("-O1",)))
    straight_build = h.submit(h.prepare_c(case.system, case.problem, tmp_path / "straight", cc, extra=("-O1",)))
    result = h.run(table_build.result(), case.problem)
    text = (tmp_path / "c" / f"{case.system.name}.c").read_text()
    assert "_UNROLL_" not in text and "dubins4_sum_member_" in text and "dubins4_step_tile_" in text
    check_against_python(result, case, DOUBLE_TOL, "order-4 car table C")
    straight = h.run(straight_build.result(), case.problem)
    assert "_advance_" in (tmp_path / "straight" / f"{case.system.name}.c").read_text()
    for what in ("propagate", "step", "batch"):
        assert_close(result[what], straight[what], 1e-13, f"order-4 car: table vs straight-line C {what}")


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_table_initial_moments_equal_the_straight_ones(language, tmp_path):
    """With the table step, initial_moments_default and initial_moments (a point start) are tables too; their
    moments are the straight-line ones bit for bit (the same literals; the same products, left to right)."""
    cc = h.compiler("gcc" if language == "c" else "g++")
    if cc is None:
        pytest.skip("no gcc/g++")
    system = system_of(next(p for p in SPECS if p.stem == "dubins"))
    assert system.initial_default is not None
    printed = {}
    for style in ("straight", "table"):
        directory = tmp_path / style
        directory.mkdir()
        for generated in render(system, language, options=Options(step_style=style)):
            (directory / generated.name).write_text(generated.content)
        if language == "c":
            text = (directory / "dubins.c").read_text()
            assert ("dubins_default_moments_" in text) == ("dubins_point_factor_" in text) == (style == "table")
            (directory / "main.c").write_text(
                '#include <stdio.h>\n#include "dubins.h"\nint main(void)\n{\n    double m[DUBINS_N_MOMENTS];\n'
                '    const double x0[4] = {0.3, -1.7, 1.1, 0.7};\n    int k;\n    dubins_initial_moments_default(m);\n'
                '    for (k = 0; k < DUBINS_N_MOMENTS; ++k) printf("%.17g\\n", m[k]);\n'
                '    dubins_initial_moments(x0, m);\n'
                '    for (k = 0; k < DUBINS_N_MOMENTS; ++k) printf("%.17g\\n", m[k]);\n    return 0;\n}\n')
            sources, flags = [str(directory / "main.c"), str(directory / "dubins.c")], h.C_FLAGS
        else:
            (directory / "main.cpp").write_text(
                '#include <cstdio>\n#include "dubins.hpp"\nint main()\n{\n    double m[dubins::kNumMoments];\n'
                '    float f[dubins::kNumMoments];\n    dubins::initial_moments_default(m);\n'
                '    dubins::initial_moments_default<float>(f);\n'
                '    for (double v : m) std::printf("%.17g\\n", v);\n'
                '    const double x0[4] = {0.3, -1.7, 1.1, 0.7};\n    dubins::initial_moments(x0, m);\n'
                '    for (double v : m) std::printf("%.17g\\n", v);\n'
                '    for (float v : f) std::printf("%.9g\\n", static_cast<double>(v));\n    return 0;\n}\n')
            sources, flags = [str(directory / "main.cpp")], h.CXX_FLAGS
        h.compile_cached([cc, *flags, "-O1", "-I", str(directory), *sources, "-o", str(directory / "run"), "-lm"])
        printed[style] = subprocess.run([str(directory / "run")], check=True, capture_output=True, text=True).stdout
    assert printed["table"] == printed["straight"] and len(printed["table"].split()) >= 2 * system.n_moments
    assert len(set(printed["table"].split()[system.n_moments:2 * system.n_moments])) > system.n_moments // 2
