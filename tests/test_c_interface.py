"""The C/C++ interface contract beyond the numbers: symbol hygiene, C++ use of the C header, two systems in
one program, `nullptr` inputs and the scalar types the C++ templates accept."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

import c_harness as h
from conftest import ROOT, system_of

DATA = Path(__file__).resolve().parent / "data"
DUBINS = ROOT / "specs" / "dubins.yaml"
UNICYCLE = DATA / "unicycle_inputs.yaml"


def _run(command, **kwargs):
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{' '.join(map(str, command))}\n{result.stdout}{result.stderr}"
    return result.stdout


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Both test systems rendered for C and C++ into one directory, C compiled to objects."""
    if shutil.which("gcc") is None or shutil.which("g++") is None:
        pytest.skip("gcc and g++ are needed")
    directory = tmp_path_factory.mktemp("interface")
    systems = {}
    for path in (DUBINS, UNICYCLE):
        system = system_of(path)
        systems[system.name] = system
        h.write_generated(system, "c", directory)
        h.write_generated(system, "cpp", directory)
        _run(["gcc", *h.C_FLAGS, "-O2", "-c", directory / f"{system.name}.c", "-o", directory / f"{system.name}.o"],
             cwd=directory)
    return directory, systems


@pytest.mark.skipif(shutil.which("objdump") is None, reason="objdump is not installed")
def test_symbols_are_prefixed_read_only_and_use_no_allocation(generated):
    directory, systems = generated
    for name in systems:
        table = _run(["objdump", "-t", directory / f"{name}.o"])
        defined, undefined = [], []
        for line in table.splitlines():
            entry = re.match(r"^[0-9a-f]+ (.{7}) (\S+)\s+[0-9a-f]+\s+(\S+)$", line)
            if entry is None:
                continue
            flags, section, symbol = entry.groups()
            if section == "*UND*":
                undefined.append(symbol)
            elif flags.startswith("g"):
                defined.append((symbol, section))
        assert defined, table
        for symbol, section in defined:
            assert symbol.startswith(f"{name}_"), f"unprefixed external symbol {symbol}"
            assert section in (".text", ".rodata", ".data.rel.ro", ".data.rel.ro.local"), \
                f"{symbol} lives in writable section {section}"
        # exp: the normal start (initial_moments_gaussian) damps each frequency by exp(-t'S t / 2)
        assert set(undefined) <= {"cos", "sin", "sincos", "exp"}, f"unexpected external references {undefined}"


def test_two_systems_link_into_one_c_program_and_the_c_header_works_from_cpp(generated):
    directory, systems = generated
    main = directory / "both.cpp"
    main.write_text("""
#include <cstdio>
#include "dubins.h"
#include "unicycle.h"
int main()
{
    double x0[DUBINS_N_STATES] = {0.0, 0.0, 1.0, 0.1}, m[DUBINS_N_MOMENTS];
    double y0[UNICYCLE_N_STATES] = {0.0, 0.0, 1.0, 0.1}, n[UNICYCLE_N_MOMENTS], u[UNICYCLE_N_INPUTS] = {0.5, 0.1};
    dubins_initial_moments(x0, m);
    dubins_step(m, NULL, m);
    unicycle_initial_moments(y0, n);
    unicycle_step(n, u, n);
    std::printf("%s %.17g %s %.17g\\n", dubins_moment_names[0], m[0], unicycle_moment_names[0], n[0]);
    return 0;
}
""")
    _run(["g++", *h.CXX_FLAGS, "-O2", main, directory / "dubins.o", directory / "unicycle.o", "-o",
          directory / "both", "-lm"], cwd=directory)
    words = _run([directory / "both"]).split()
    assert words[0] == "x" and words[2] == "px"
    assert float(words[1]) == pytest.approx(0.9950041652780258, rel=1e-15)   # x1 = x0 + v cos(theta)


def test_cpp_headers_accept_nullptr_and_every_scalar_type(generated):
    directory, _ = generated
    main = directory / "templates.cpp"
    main.write_text("""
#include "dubins.hpp"
#include "unicycle.hpp"
static_assert(dubins::kNumMoments == 20 && dubins::kNumInputs == 0 && dubins::kNumStates == 4, "sizes");
static_assert(unicycle::kNumInputs == 2, "inputs");
template <class S>
static S exercise()
{
    S x0[dubins::kNumStates] = {S(0), S(0), S(1), S(0.1)};
    S m[dubins::kNumMoments], traj[3 * dubins::kNumMoments], batch[2 * dubins::kNumMoments] = {};
    dubins::initial_moments(x0, m);
    dubins::step(m, nullptr, m);
    dubins::propagate(m, 2, nullptr, traj);
    dubins::step_batch(2, batch, nullptr, batch);
    S y0[unicycle::kNumStates] = {S(0), S(0), S(1), S(0.1)}, n[unicycle::kNumMoments], u[2] = {S(0.5), S(0.1)};
    unicycle::initial_moments(y0, n);
    unicycle::step(n, u, n);
    return traj[2 * dubins::kNumMoments] + n[0];
}
int main()
{
    double d = exercise<double>() + exercise<float>() + static_cast<double>(exercise<long double>());
    double defaulted[dubins::kNumMoments] = {};
    dubins::step<>(defaulted, nullptr, defaulted);
    return d > 0.0 && defaulted[5] > 0.0 ? 0 : 1;
}
""")
    _run(["g++", *h.CXX_FLAGS, "-O2", main, "-o", directory / "templates"], cwd=directory)
    _run([directory / "templates"])


EXTRA_WARNINGS = ["-Wconversion", "-Wshadow", "-Wdouble-promotion", "-Wcast-qual", "-Wfloat-equal", "-Wundef"]


@pytest.mark.parametrize("precision", ["double", "float"])
def test_c_is_clean_under_stricter_warnings(tmp_path, precision):
    """Users build with more than -Wall -Wextra: conversions, shadowing and float promotion stay clean."""
    for path in (DUBINS, UNICYCLE, DATA / "edge_constant_updates.yaml"):
        system = system_of(path)
        h.write_generated(system, "c", tmp_path, precision)
        for cc in filter(None, (h.compiler("gcc"), h.compiler("clang"))):
            _run([cc, *h.C_FLAGS, *EXTRA_WARNINGS, "-Wstrict-prototypes", "-Wmissing-prototypes", "-O2", "-c",
                  tmp_path / f"{system.name}.c", "-o", tmp_path / f"{system.name}.o"])


def test_cpp_is_clean_under_stricter_warnings(generated):
    directory, _ = generated
    main = directory / "strict.cpp"
    main.write_text("""
#include "dubins.hpp"
#include "unicycle.hpp"
template <class S>
static bool exercise()
{
    S m[unicycle::kNumMoments] = {}, u[unicycle::kNumInputs] = {S(0.5), S(0.1)}, traj[2 * unicycle::kNumMoments];
    const S x0[unicycle::kNumStates] = {S(0), S(0), S(1), S(0.1)};
    unicycle::initial_moments(x0, m);
    unicycle::step_batch(1, m, u, m);
    unicycle::propagate(m, 1, u, traj);
    S d[dubins::kNumMoments] = {};
    dubins::step(d, nullptr, d);
    return traj[0] < S(0) && d[0] < S(0);
}
int main() { return exercise<double>() || exercise<float>() || exercise<long double>(); }
""")
    for cxx in filter(None, (h.compiler("g++"), h.compiler("clang++"))):
        extra = ["-Wold-style-cast"] + (["-Wuseless-cast"] if "clang" not in cxx else [])
        _run([cxx, *h.CXX_FLAGS, *EXTRA_WARNINGS, *extra, "-O2", "-c", main, "-o", directory / "strict.o"])
