"""step_batch over blocks of trajectories (the path of bases too large for a tile) reads the step's own tables
(c_table.BATCH_READS_STEP): its results are bit for bit those of the form with tables of its own in row order
(the form before, BATCH_READS_STEP off), in C (double and float) and C++, with numeric and byte tables, for the
three ways it reads them: the step's units in the step's order (with the value rows), each row's terms through
their positions among the row group's entries (batch_offset; two columns a word, or column and group in one
word), and the terms in the step's order (no batch_offset). The generated code keeps no copy of the step's
coefficients, columns or rows, and where a row's units are not its terms and there are no value rows it keeps
the own tables."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from conftest import system_of
from test_c_blob import build, results
from test_c_table import ANGLE_INPUT, DATA
from treeringc import render
from treeringc.backends.shared import c_blob, c_table
from treeringc.options import Options

SPECS = Path(__file__).resolve().parent.parent / "specs"
# TILE_SCRATCH 0: blocks; RICH_SCRATCH 0: no value rows (weighted values, shared sums) in step_batch; and
# VALUES_ON_STACK 0: none in the step either, so that each row's units are its terms
BLOCKS = {"TILE_SCRATCH": 0}
TERMS = {"TILE_SCRATCH": 0, "RICH_SCRATCH": 0, "VALUES_ON_STACK": 0, "UNROLL_BELOW": -1}
# case -> (spec text, central, patches, how step_batch reads: "units", "offsets", "in order" or "own")
CASES = {
    "units": (ANGLE_INPUT, True, BLOCKS, "units"),
    "offsets-pair": ("car3", True, TERMS, "offsets"),
    "offsets-group": ((DATA / "linear_chain.yaml").read_text(), False, TERMS, "offsets"),
    "in-order": ("chain", False, TERMS, "in order"),
    "own": ((DATA / "linear_chain.yaml").read_text(), False, dict(BLOCKS, RICH_SCRATCH=0), "own"),
}
# a linear chain of three states: every row's terms in the order of its units
CHAIN = ("treeringc: 1\nname: chain\nstates:\n"
         + "".join(f"  x{i}: 0.5*x{i}{f' + 0.1*x{i - 1}' if i else ''} + w\n" for i in range(3))
         + "disturbances:\n  w: {dist: normal, std: 1}\ninitial:\n"
         + "".join(f"  x{i}: {{dist: normal, mean: 0.1, std: 0.5}}\n" for i in range(3))
         + "moments: [{order: 2, of: [x0, x1, x2]}]\n")


def spec_text(text: str) -> str:
    if text == "car3":   # the paper's car, every moment of x, y up to order 3: no input, two columns a word
        return re.sub(r"^moments:.*$", "moments: [{order: 3, of: [x, y]}]",
                      (SPECS / "dubins.yaml").read_text(), flags=re.M)
    return CHAIN if text == "chain" else text


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, tmp_path_factory):
    text, central, patches, reading = CASES[request.param]
    options = Options(central=central, step_style="table")
    path = tmp_path_factory.mktemp("spec") / "spec.yaml"
    path.write_text(spec_text(text))
    return system_of(path, options), central, patches, reading


def test_the_batch_reads_as_the_case_says(case, monkeypatch):
    system, central, patches, reading = case
    for key, value in patches.items():
        monkeypatch.setattr(c_table, key, value)
    text = "".join(g.content for g in render(system, "c", options=Options(central=central, step_style="table")))
    own = "_batch_coefficient_" in text
    assert own == (reading == "own")
    assert ("_batch_row_" in text) == own and ("_batch_column_" in text) == own
    assert ("_batch_offset_" in text) == (reading == "offsets")


@pytest.mark.parametrize("language, precision, blob_above", [
    ("c", "double", float("inf")), ("c", "double", 0), ("c", "float", float("inf")), ("cpp", "double", 0)],
    ids=["c-numbers", "c-bytes", "c-float", "cpp-bytes"])
def test_reading_the_step_tables_gives_the_own_tables_bits(case, language, precision, blob_above, tmp_path,
                                                           monkeypatch):
    if shutil.which("gcc" if language == "c" else "g++") is None:
        pytest.skip("no compiler")
    system, central, patches, reading = case
    options = Options(central=central, step_style="table", precision=precision)
    for key, value in patches.items():
        monkeypatch.setattr(c_table, key, value)
    if reading == "own":   # the switch cannot apply: the same file either way
        monkeypatch.setattr(c_blob, "BLOB_ABOVE", blob_above)
        reading_step = render(system, language, options=options)
        monkeypatch.setattr(c_table, "BATCH_READS_STEP", False)
        assert render(system, language, options=options) == reading_step
        return
    reads = results(build(system, options, language, blob_above, tmp_path / "reads", monkeypatch),
                    system, language, precision)
    monkeypatch.setattr(c_table, "BATCH_READS_STEP", False)
    own = results(build(system, options, language, blob_above, tmp_path / "own", monkeypatch),
                  system, language, precision)
    for key in ("propagate", "step_batch"):
        assert reads[key].any() and reads[key].tobytes() == own[key].tobytes(), key
