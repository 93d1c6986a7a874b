"""A step of more than c_family.SPLIT_ABOVE moments is emitted as chunk functions of c_family.CHUNK_SIZE
updates; the split C and C++ agree with the generated Python module like the unsplit ones.

Splitting is forced on small systems by lowering both constants: the car (no inputs, 20 moments in chunks
of 7, the last one shorter), the unicycle with inputs and cos/sin input atoms (20 moments in chunks of 6, so
the atoms are computed once and read by the chunks that need them, and some chunks read none), and a
system whose updates read no moment (chunks of 1)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import c_harness as h
from conftest import SPECS, Ahead, selected_params
from test_c_backends import DOUBLE_TOL, FLOAT_TOL, _make_case, check_against_python
from treeringc.backends.shared import c_family
DATA = Path(__file__).resolve().parent / "data"
FORCED = [(next(p for p in SPECS if p.stem == "dubins"), 7), (DATA / "unicycle_inputs.yaml", 6),
          (DATA / "edge_constant_updates.yaml", 1)]


def forced(patch, chunk_size):
    patch.setattr(c_family, "SPLIT_ABOVE", chunk_size)
    patch.setattr(c_family, "CHUNK_SIZE", chunk_size)


@pytest.fixture(scope="module")
def split_cases(tmp_path_factory):
    def make(param):
        path, chunk_size = param
        case = _make_case(path, tmp_path_factory.mktemp(f"split_python_{path.stem}"))
        with pytest.MonkeyPatch.context() as patch:
            forced(patch, chunk_size)
            c_dir, cpp_dir = tmp_path_factory.mktemp("split_c"), tmp_path_factory.mktemp("split_cpp")
            h.write_generated(case.system, "c", c_dir)
            h.write_generated(case.system, "cpp", cpp_dir)
        return case, chunk_size, c_dir, cpp_dir
    return Ahead(make)


@pytest.fixture(scope="module")
def split_builds(request, split_cases, tmp_path_factory):
    """(directory, c_harness.Pending) of each (case, compiler) build the selected tests use, all submitted
    when the module starts, so that they compile beside the tests; None without the compiler."""
    def make(key):
        param, kind = key
        tool = h.compiler(kind)
        if tool is None:
            return None
        case, chunk_size, _, _ = split_cases(param)
        directory = tmp_path_factory.mktemp(f"split_{kind.strip('+')}")
        with pytest.MonkeyPatch.context() as patch:
            forced(patch, chunk_size)
            if kind in ("gcc", "clang"):
                return directory, h.submit(h.prepare_c(case.system, case.problem, directory, tool,
                                                       extra=("-O2", "-fopenmp-simd")))
            return directory, h.submit(h.prepare_cpp(case.system, case.problem, directory, tool))
    made = Ahead(make)
    for params in selected_params(request):
        if "kind" in params and "split_case" in params:
            made.ahead((params["split_case"], params["kind"]))
    return made


@pytest.fixture(scope="module", params=FORCED, ids=lambda p: f"{p[0].stem}_chunk{p[1]}")
def split_case(request, split_cases):
    return split_cases(request.param)


def _built(request, split_builds, kind):
    made = split_builds((request.node.callspec.params["split_case"], kind))
    if made is None:
        pytest.skip(f"{kind} is not installed")
    directory, pending = made
    return directory, pending.result()


def test_large_steps_are_split_into_chunks_of_the_chunk_size(split_case):
    case, chunk_size, c_dir, cpp_dir = split_case
    source = (c_dir / f"{case.system.name}.c").read_text()
    chunks = re.findall(rf"^static \w+ void {case.system.name}_chunk\d+_\(.*?^}}", source, flags=re.S | re.M)
    expected = -(-case.system.n_moments // chunk_size)
    assert len(chunks) == expected
    written = [sorted(int(k) for k in re.findall(r"^    next\[(\d+)\] =", chunk, flags=re.M)) for chunk in chunks]
    assert sum(written, []) == list(range(case.system.n_moments))
    assert max(len(w) for w in written) == chunk_size
    assert "_advance_" not in source
    header = (cpp_dir / f"{case.system.name}.hpp").read_text()
    assert len(re.findall(r"void batch_chunk\d+<?", header)) == expected


@pytest.mark.parametrize("kind", ["gcc", "clang"])
def test_split_c_agrees_with_python(request, split_case, kind, split_builds):
    case, chunk_size, c_dir, _ = split_case
    directory, executable = _built(request, split_builds, kind)
    result = h.run(executable, case.problem)
    assert "_chunk" in (directory / f"{case.system.name}.c").read_text()
    check_against_python(result, case, DOUBLE_TOL, f"split C ({kind})")
    np.testing.assert_array_equal(result["inplace"], result["step"])
    np.testing.assert_array_equal(result["batch_inplace"], result["batch"])


@pytest.mark.parametrize("kind", ["g++", "clang++"])
def test_split_cpp_agrees_with_python(request, split_case, kind, split_builds):
    case, chunk_size, _, _ = split_case
    directory, driver = _built(request, split_builds, kind)
    assert "batch_chunk" in (directory / f"{case.system.name}.hpp").read_text()
    for scalar, tol in (("double", DOUBLE_TOL), ("long", DOUBLE_TOL), ("float", FLOAT_TOL), ("dual", DOUBLE_TOL)):
        result = h.run(driver, case.problem, scalar)
        check_against_python(result, case, tol, f"split C++ <{scalar}> ({kind})")
        np.testing.assert_array_equal(result["inplace"], result["step"])
