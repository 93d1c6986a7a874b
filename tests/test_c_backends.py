"""The generated C99 and C++17 propagators agree with the generated Python module.

Every spec in specs/ (and, from tests/data, unicycle_inputs.yaml, which has inputs, input atoms cos/sin(dt*u_w)
and an uncertain heading, and edge_constant_updates.yaml, whose updates read no moment) is compiled with the strict flags (-Wall -Wextra -Werror -pedantic), run by a driver
over a 200-step horizon, and compared with the Python target, itself checked against Monte Carlo and closed
forms elsewhere. Each file is compiled once, all of them submitted when the module starts (the `builds`
fixture), so that the compilers run on both cores beside the tests.

Agreement is relative: |c - p| <= tol * scale_k, with scale_k the largest |p| of moment k over the compared
rows (a moment that passes near zero is compared against its own magnitude, not against 0).
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import c_harness as h
from conftest import SPECS, Ahead, import_generated, selected_params, system_of
from treeringc.pipeline import Options

DATA = Path(__file__).resolve().parent / "data"
SPEC_PATHS = list(SPECS) + [DATA / "unicycle_inputs.yaml", DATA / "edge_constant_updates.yaml"]
# The central form (means and central moments) of the three systems of tests/test_central.py.
CENTRAL_PATHS = [SPECS[0].parent / f"{name}.yaml" for name in ("dubins", "linear_gaussian", "unicycle_inputs")]
CASES = [(path, False) for path in SPEC_PATHS] + [(path, True) for path in CENTRAL_PATHS]
STEPS = 200
BATCH = 131          # odd and above 2 x 64: remainders of the vectorised loop and of the atom blocks
DOUBLE_TOL = 1e-12
FLOAT_TOL = 5e-5     # float32 arithmetic over 200 steps (eps = 6e-8): measured drift about 7e-6
# The bicycle's raw moments of size 1 (E[cos(theta)^2]) sit beside ones of 1e-4 (E[x^2 y^2]) that float
# recovers only through their cancellations: float keeps about 3 digits of those over 200 steps.
FLOAT_TOL_OF = {"bicycle": 1e-3}


@dataclass
class Case:
    path: Path
    system: object
    python: object
    problem: h.Problem
    reference: np.ndarray          # Python propagate from m0, (STEPS + 1, n_moments)
    point: np.ndarray              # Python initial_moments at the point x0
    batch_reference: np.ndarray    # Python step of each batch row


def _point(system, x0):
    return {name: float(v) for name, v in zip(system.declared_states, x0)}


def _python_traj(python, system, m0, u):
    if system.inputs:
        return python.propagate(m0, STEPS, u)
    return python.propagate(m0, STEPS)


def _make_case(path: Path, directory: Path, central: bool = False) -> Case:
    system = system_of(path, Options(central=central))
    python = import_generated(system, directory)
    rng = np.random.default_rng(20240611)
    n_states, n_inputs = len(system.declared_states), len(system.inputs)
    x0 = rng.uniform(-1.0, 1.0, n_states)
    lawless = {s.name: float(x) for s, x in zip(system.initial_states, x0) if s.law_values is None and s.needed}
    m0 = python.initial_moments(**lawless)
    u = rng.uniform(-1.0, 1.0, (STEPS, n_inputs))
    reference = _python_traj(python, system, m0, u)
    batch_m = reference[np.linspace(0, STEPS - 1, BATCH).astype(int)]
    batch_u = rng.uniform(-1.0, 1.0, (BATCH, n_inputs))
    batch_reference = python.step(batch_m, batch_u) if n_inputs else python.step(batch_m)
    angles = [i for i, s in enumerate(system.initial_states) if s.is_angle]
    problem = h.Problem(x0, m0, u, batch_m, batch_u, seed=angles[0] if angles else 0)
    point = python.initial_moments(**_point(system, x0))
    return Case(path, system, python, problem, reference, point, batch_reference)


def _param_of(case: Case):
    return case.path, case.system.coordinates == "central"


def _case_id(param) -> str:
    path, central = param
    return path.stem + ("-central" if central else "")


# The C build (gcc, clang; "float": gcc in float) or C++ driver (g++, clang++) of a case that a test needs.
C_BUILDS, CPP_BUILDS = ("gcc", "clang"), ("g++", "clang++")
# The C++ driver instantiates every function for four scalar types; for a large basis g++ -O2 would take
# half a minute even for the double functions alone (the order-4 car: 33 s for four), so large systems are
# compiled without optimisation only; the others as c_harness.prepare_cpp builds by default (g++: run at -O0,
# the double functions checked for warnings at -O2, or one -O2 build when small; clang++ at -O0).
LARGE_SYSTEM = 64


def _needed(params):
    """The (case, build) pairs a selected test uses."""
    if "case" not in params:
        return []
    float_build = "float" if params["test"] == "test_c_float_precision" else None
    build = params.get("c_result") or params.get("cpp_driver") or float_build
    return [(params["case"], build)] if build else []


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    def make(param):
        path, central = param
        return _make_case(path, tmp_path_factory.mktemp(f"python_{_case_id(param)}"), central)
    return Ahead(make)


@pytest.fixture(scope="module")
def builds(request, cases, tmp_path_factory):
    """(directory, c_harness.Pending) of each case's builds, all submitted when the module starts (in the order
    of its selected tests) so that they compile beside the tests; None when the compiler is missing."""
    def make(key):
        param, build = key
        case = cases(param)
        tool = h.compiler("gcc" if build == "float" else build)
        if tool is None:
            return None
        stem = f"{case.path.stem}_{case.system.coordinates}"
        if build in CPP_BUILDS:
            level = None if case.system.n_moments <= LARGE_SYSTEM else ("-O0",)
            directory = tmp_path_factory.mktemp(f"cpp_{build.strip('+')}_{stem}")
            return directory, h.submit(h.prepare_cpp(case.system, case.problem, directory, tool, extra=level))
        directory = tmp_path_factory.mktemp(f"c_{build}_{stem}")
        precision = "float" if build == "float" else "double"
        return directory, h.submit(h.prepare_c(case.system, case.problem, directory, tool, precision=precision))
    made = Ahead(make)
    for params in selected_params(request):
        for key in _needed(params):
            made.ahead(key)
    return made


@pytest.fixture(scope="module", params=CASES, ids=_case_id)
def case(request, cases) -> Case:
    return cases(request.param)


def assert_close(actual, expected, tol, what):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = np.max(np.abs(expected.reshape(-1, expected.shape[-1])), axis=0)
    error = np.abs(actual - expected)
    bad = error > tol * scale
    if bad.any():
        where = np.argwhere(bad)[0]
        raise AssertionError(f"{what}: {bad.sum()} values differ by more than {tol:g} relative; first at "
                             f"{tuple(where)}: {actual[tuple(where)]!r} vs {expected[tuple(where)]!r} "
                             f"(scale {scale[where[-1]]!r})")


def check_against_python(result, case: Case, tol: float, label: str) -> None:
    assert result["names"] == list(case.python.MOMENTS), f"{label}: moment names"
    assert_close(result["initial"], case.point[None, :], tol, f"{label} initial_moments")
    assert_close(result["propagate"], case.reference, tol, f"{label} propagate")
    assert_close(result["step"], case.reference[1:], tol, f"{label} chained step")
    assert_close(result["inplace"], case.reference[1:], tol, f"{label} in-place step")
    assert_close(result["batch"], case.batch_reference, tol, f"{label} step_batch")
    assert_close(result["batch_inplace"], case.batch_reference, tol, f"{label} in-place step_batch")


# --- C -----------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=C_BUILDS)
def c_result(request, case, builds):
    built = builds((_param_of(case), request.param))
    if built is None:
        pytest.skip(f"{request.param} is not installed")
    return h.run(built[1].result(), case.problem)


def test_c_agrees_with_python(c_result, case):
    check_against_python(c_result, case, DOUBLE_TOL, "C")


def test_c_in_place_step_is_the_step(c_result):
    np.testing.assert_array_equal(c_result["inplace"], c_result["step"])
    np.testing.assert_array_equal(c_result["batch_inplace"], c_result["batch"])


def gcc():
    cc = h.compiler("gcc")
    if cc is None:
        pytest.skip("gcc is not installed")
    return cc


def test_c_float_precision(case, builds):
    gcc()
    directory, built = builds((_param_of(case), "float"))
    result = h.run(built.result(), case.problem)
    for suffix in (".c", ".h"):
        code = (directory / f"{case.system.name}{suffix}").read_text()
        code = re.sub(r"/\*.*?\*/|\"(?:\\.|[^\"\\])*\"", " ", code, flags=re.S)  # comments, strings
        assert not re.search(r"\bdouble\b", code), f"double left in the float {suffix} file"
        assert not re.search(r"\b(cos|sin)\(", code), f"double-precision math call in the float {suffix} file"
    check_against_python(result, case, FLOAT_TOL_OF.get(case.system.name, FLOAT_TOL), "C float")
    # float arithmetic really happened: the result is not the double one rounded at the end
    assert np.max(np.abs(result["propagate"] - case.reference)) > 0


def test_c_under_sanitizers(tmp_path):
    cc = gcc()
    (tmp_path / "python").mkdir()
    the_case = _make_case(DATA / "unicycle_inputs.yaml", tmp_path / "python")
    flags = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
    try:
        executable = h.build_c(the_case.system, the_case.problem, tmp_path / "c", cc, extra=flags)
    except AssertionError as exc:   # the generated code is checked elsewhere; here a missing runtime skips
        if "cannot find" in str(exc) and "san" in str(exc):
            pytest.skip("the sanitizer runtimes (libasan, libubsan) are not installed")
        raise
    result = h.run(executable, the_case.problem)
    assert "runtime error" not in result["stderr"] and "Sanitizer" not in result["stderr"], result["stderr"]
    check_against_python(result, the_case, DOUBLE_TOL, "C (sanitized)")


# An out-of-bounds loop and a maybe-uninitialised value: g++ finds the first only at -O2, clang++ at every level.
OPTIMISER_WARNINGS = """\
static int maybe(int n) { int x; if (n > 3) x = 2; return x; }
int copied(const int *a) { int b[4]; for (int i = 0; i <= 4; ++i) b[i] = a[i]; return b[3]; }
int main(int argc, char **) { int a[5] = {0}; return maybe(argc) + copied(a); }
"""


@pytest.mark.parametrize("cxx", ["clang++", "g++"])
def test_only_gxx_needs_an_optimised_build_for_its_warnings(cxx, tmp_path):
    """c_harness builds the C++ programs of clang++ at -O0 alone (prepare_cpp) because its warnings do not
    depend on the optimisation level, while g++ finds some only at -O2: the premise, checked on this
    compiler."""
    path = h.compiler(cxx)
    if path is None:
        pytest.skip(f"{cxx} is not installed")
    source = tmp_path / "warnings.cpp"
    source.write_text(OPTIMISER_WARNINGS)

    def warnings(level):
        flags = [flag for flag in h.CXX_FLAGS if flag != "-Werror"]
        done = subprocess.run([path, *flags, level, "-c", str(source), "-o", str(tmp_path / f"w{level}.o")],
                              capture_output=True, text=True)
        return sorted(set(re.findall(r"\[(-W[\w-]+)\]", done.stderr)))
    unoptimised, optimised = warnings("-O0"), warnings("-O2")
    assert optimised and (unoptimised == optimised) == h.warns_only_from_its_front_end(path), (unoptimised, optimised)


# --- C++ ---------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=CPP_BUILDS)
def cpp_driver(request, case, builds):
    built = builds((_param_of(case), request.param))
    if built is None:
        pytest.skip(f"{request.param} is not installed")
    return built[1].result()


@pytest.mark.parametrize("scalar, tol", [("double", DOUBLE_TOL), ("long", DOUBLE_TOL), ("float", FLOAT_TOL)])
def test_cpp_agrees_with_python(cpp_driver, case, scalar, tol):
    if scalar == "float":
        tol = FLOAT_TOL_OF.get(case.system.name, tol)
    if scalar == "long" and case.system.computed_atoms:
        # run-time coefficients (v*tan(delta)/L) are computed in long double there and in double in Python:
        # 1e-16 apart per coefficient, which the near-zero moments of 100 steps amplify to ~1e-12 of their scale
        tol = 1e-10
    result = h.run(cpp_driver, case.problem, scalar)
    check_against_python(result, case, tol, f"C++ <{scalar}>")
    np.testing.assert_array_equal(result["inplace"], result["step"])
    if scalar != "double":   # the scalar type is really used, not converted back to double inside
        assert np.max(np.abs(result["propagate"] - case.reference)) > 0


def test_cpp_dual_numbers_differentiate(cpp_driver, case):
    """An automatic-differentiation scalar instantiates, gives the double values and the derivative of the
    trajectory with respect to one point-start state, checked against central differences of Python."""
    result = h.run(cpp_driver, case.problem, "dual")
    check_against_python(result, case, DOUBLE_TOL, "C++ <Dual>")
    system, python, x0, seed = case.system, case.python, case.problem.x0, case.problem.seed
    step = 1e-5

    def traj(shift):
        x = x0.copy()
        x[seed] += shift
        return _python_traj(python, system, python.initial_moments(**_point(system, x)), case.problem.u)

    plus, minus = traj(step), traj(-step)
    finite = (plus - minus) / (2 * step)
    scale = np.max(np.abs(plus), axis=0) + np.max(np.abs(finite), axis=0)
    derivative = result["dpropagate"]
    assert derivative.shape == finite.shape
    assert np.max(np.abs(finite)) > 1e-3, "the seeded state should move the trajectory"
    error = np.abs(derivative - finite)
    assert np.all(error <= 1e-6 * scale), f"largest derivative error {np.max(error / scale):.3g} (relative)"
