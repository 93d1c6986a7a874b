"""A large Python-family module's tables in a file beside it (backends/tables_file.py, issue 29): past
python_table.TABLES_FILE_ABOVE bytes of table arrays the numpy and JAX modules map `<module>_tables.bin` at
import instead of decoding base64 literals. Here the threshold is lowered to 0 (a paper-size system stands in
for the central order-8 car): the module with the tables file equals the inline one bit for bit over a
propagate (a batch and one trajectory, the conversions), both files are reproducible byte for byte, a
missing or foreign tables file is a clear error, and the build layer treats the file as an output of the
module (written with it, up to date with it, beside a module named by -o, refused by -o -)."""
from __future__ import annotations

import hashlib
import importlib.util
import itertools
import os
import pickle
import re
import struct
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import ROOT, system_of
from treeringc import render
from treeringc.backends import tables_file
from treeringc.backends.shared import python_table
from treeringc.cli import main
from treeringc.errors import EXIT_USER_ERROR
from treeringc.options import Options
from treeringc.tools import verify

DUBINS = ROOT / "specs" / "dubins.yaml"
INPUTS = ROOT / "specs" / "unicycle_inputs.yaml"
PROGRAM = ROOT / "tests" / "data" / "runtime_coefficients" / "bike_rtc_params.yaml"
STEPS = 30
_names = itertools.count()


@pytest.fixture
def every_table_in_a_file(monkeypatch):
    monkeypatch.setattr(python_table, "TABLES_FILE_ABOVE", 0)


def written(files, directory):
    directory.mkdir(parents=True, exist_ok=True)
    for generated in files:
        data = generated.content
        (directory / generated.name).write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return directory / files[0].name


def imported(path):
    spec = importlib.util.spec_from_file_location(f"tables_{next(_names)}_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def both(system, language, tmp_path, central):
    """The module of `system` with its tables in a file and with them inline (Options(tables_file=False))."""
    with_file = render(system, language, options=Options(central=central, step_style="table"))
    inline = render(system, language, options=Options(central=central, step_style="table", tables_file=False))
    assert [f.name for f in with_file] == [inline[0].name, tables_file.file_name(inline[0].name)]
    assert len(inline) == 1 and "_tables_file(" not in inline[0].content and "_decode(" in inline[0].content
    assert "_decode(" not in with_file[0].content and "import base64" not in with_file[0].content
    return (imported(written(with_file, tmp_path / "file")), imported(written(inline, tmp_path / "inline")),
            with_file)


def start(module, batch):
    m0 = np.asarray(module.initial_moments())
    return m0 if batch is None else np.broadcast_to(m0, (batch,) + m0.shape) * (1.0 + 0.01 * np.arange(batch))[:, None]


def inputs_of(module, batch):
    if not module.INPUTS:
        return {"steps": STEPS}
    rng = np.random.default_rng(1)
    shape = (STEPS,) + (() if batch is None else (batch,)) + (len(module.INPUTS),)
    return {"inputs": rng.uniform(0.2, 1.0, shape)}   # positive: the run-time coefficients read sqrt(v)


@pytest.mark.parametrize("spec, central", [(DUBINS, False), (DUBINS, True), (INPUTS, True)],
                         ids=["dubins-raw", "dubins-central", "inputs-central"])
def test_numpy_module_with_a_tables_file_equals_the_inline_one_bit_for_bit(every_table_in_a_file, spec, central,
                                                                         tmp_path):
    system = system_of(spec, Options(central=central))
    with_file, inline, _ = both(system, "python", tmp_path, central)
    assert type(with_file._STEP).__name__ == "_Deferred"   # built on first use: the import read no table
    for batch in (None, 3):
        m0, kwargs = start(inline, batch), inputs_of(inline, batch)
        want = inline.propagate(m0, **kwargs)
        assert np.isfinite(want).all() and np.array_equal(with_file.propagate(m0, **kwargs), want)
        if central:
            assert np.array_equal(with_file.to_raw(want), inline.to_raw(want))
            assert np.array_equal(with_file.from_raw(inline.to_raw(want)), inline.from_raw(inline.to_raw(want)))
    assert "_build" not in vars(with_file._STEP) and not hasattr(with_file._STEP, "no_such_attribute")


@pytest.mark.parametrize("spec, central", [(DUBINS, True), (PROGRAM, True)], ids=["dubins-central", "program"])
def test_jax_module_with_a_tables_file_equals_the_inline_one_bit_for_bit(every_table_in_a_file, spec, central,
                                                                       tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(spec, Options(central=central))
    with_file, inline, files = both(system, "jax", tmp_path, central)
    if spec == PROGRAM:   # the run-time coefficients' program is read from the tables file too
        assert "_COEFFICIENTS = _Deferred(lambda: _Program(" in files[0].content
    params = {} if not getattr(inline, "PARAMETERS", ()) else {"params": None}
    for batch in (None, 2):
        m0, kwargs = start(inline, batch), inputs_of(inline, batch)
        want = np.asarray(inline.propagate(m0, **kwargs, **params))
        assert np.isfinite(want).all() and np.array_equal(np.asarray(with_file.propagate(m0, **kwargs, **params)), want)


def test_the_tables_file_is_reproducible_and_as_documented(every_table_in_a_file):
    system = system_of(DUBINS, Options(central=True))
    options = Options(central=True, step_style="table")
    first, second = render(system, "python", options=options), render(system, "python", options=options)
    assert [f.content for f in first] == [f.content for f in second]
    module, data = first[0].content, first[1].content
    name, digest, size = tables_file.referenced(module.encode("utf-8"))
    assert (name, size) == ("dubins_tables.bin", len(data)) and tables_file.matches(data, digest, size)
    assert data[:16] == b"treeringc tables" and data[16:48].hex() == digest
    assert digest == hashlib.sha256(data[tables_file.HEADER_BYTES:]).hexdigest()
    assert struct.unpack("<Q", data[48:56]) == (len(data),) and data[56:64] == bytes(8)
    offsets = [int(o) for o in re.findall(r"_table_array\('\w+', (\d+), \d+\)", module)]
    assert offsets and all(o % tables_file.ALIGN == 0 for o in offsets) and offsets == sorted(offsets)
    assert "in the file dubins_tables.bin beside this module" in module   # the docstring says where


def test_the_threshold_counts_the_bytes_of_every_array():
    system = system_of(DUBINS, Options(central=True))
    (inline,) = render(system, "python", options=Options(central=True, step_style="table"))
    assert "_tables_file(" not in inline.content   # the default threshold keeps paper-size modules inline
    tables = [t for t in python_table.tables(system, "table", 0, str).values() if t is not None]
    size = sum(len(a.data) for t in tables for a in t.arrays)
    assert python_table.with_tables_file(tables, "m.py", size)[1] is None
    placed, packed = python_table.with_tables_file(tables, "m.py", size - 1)
    assert packed.name == "m_tables.bin" and all(t.in_tables_file for t in placed)
    assert [a.data for t in placed for a in t.arrays] == [a.data for t in tables for a in t.arrays]


def test_casadi_prints_no_tables_and_writes_no_tables_file(every_table_in_a_file):
    system = system_of(DUBINS, Options(central=True))
    files = render(system, "casadi", options=Options(central=True, step_style="table"))
    assert [f.name for f in files] == ["dubins_casadi.py"] and "_tables_file(" not in files[0].content


def test_a_missing_or_foreign_tables_file_is_a_clear_error(every_table_in_a_file, tmp_path):
    system = system_of(DUBINS, Options(central=False))
    files = render(system, "python", options=Options(step_style="table"))
    module = written(files, tmp_path / "a")
    data_path = module.parent / "dubins_tables.bin"
    data_path.unlink()
    with pytest.raises(FileNotFoundError, match=r"reads its tables from the file dubins_tables\.bin beside it"):
        imported(module)
    other = render(system_of(DUBINS, Options(central=True)), "python", options=Options(central=True,
                                                                                       step_style="table"))
    data_path.write_bytes(other[1].content)   # another compile's tables file
    with pytest.raises(ValueError, match=r"is not the tables file of module .*: copy the dubins_tables\.bin"):
        imported(module)
    data_path.write_bytes(files[1].content[:-8])   # cut short
    with pytest.raises(ValueError, match="is not the tables file"):
        imported(module)


def test_verify_runs_a_module_from_its_text_with_its_tables_inline(every_table_in_a_file, tmp_path):
    system = system_of(DUBINS, Options(central=False))
    assert "_tables_file(" not in verify.generated_source(system)
    path = written(render(system, "python", options=Options(step_style="table")), tmp_path)
    module = verify.load_module_file(str(path), system)   # `verify --module`: read beside its file
    (inline,) = render(system, "python", options=Options(step_style="table", tables_file=False))
    want = verify.load_module(inline.content, "inline").propagate(module.initial_moments(), 5)
    assert np.array_equal(module.propagate(module.initial_moments(), 5), want)


def compile_args(*args):
    return ["compile", str(DUBINS), "--lang", "python", "--step-style", "table", *args]


def test_compile_writes_the_tables_file_with_the_module_and_keeps_it_current(every_table_in_a_file, tmp_path):
    runner, out = CliRunner(), tmp_path / "out"
    result = runner.invoke(main, compile_args("-o", str(out), "--depfile", str(tmp_path / "d.d")))
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["dubins.py", "dubins_tables.bin"]
    assert "dubins_tables.bin" in (tmp_path / "d.d").read_text()   # an output of the rule
    data = (out / "dubins_tables.bin").read_bytes()
    assert np.isfinite(imported(out / "dubins.py").propagate(imported(out / "dubins.py").initial_moments(), 3)).all()
    again = runner.invoke(main, compile_args("-o", str(out)))
    assert again.exit_code == 0 and "up to date" in again.output, again.output
    damaged = bytearray(data)
    damaged[-1] ^= 1
    (out / "dubins_tables.bin").write_bytes(bytes(damaged))   # the header still matches: the payload does not
    check = runner.invoke(main, compile_args("-o", str(out), "--diff"))
    assert check.exit_code == 1 and "Binary files a/" in check.output and "dubins_tables.bin" in check.output
    fixed = runner.invoke(main, compile_args("-o", str(out)))
    assert fixed.exit_code == 0 and "wrote" in fixed.output and "dubins_tables.bin" in fixed.output, fixed.output
    assert (out / "dubins_tables.bin").read_bytes() == data
    (out / "dubins_tables.bin").unlink()
    missing = runner.invoke(main, compile_args("-o", str(out), "--check"))
    assert missing.exit_code == 1 and "missing:" in missing.output and "dubins_tables.bin" in missing.output


def test_a_module_named_by_o_gets_its_tables_file_beside_it(every_table_in_a_file, tmp_path):
    result = CliRunner().invoke(main, compile_args("-o", str(tmp_path / "car.py")))
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["car.py", "dubins_tables.bin"]
    module = imported(tmp_path / "car.py")
    assert module.propagate(module.initial_moments(), 2).shape[0] == 3


def test_standard_output_refuses_a_module_with_a_tables_file(every_table_in_a_file, tmp_path):
    result = CliRunner().invoke(main, compile_args("-o", "-"))
    assert result.exit_code == EXIT_USER_ERROR
    assert "standard output cannot carry" in result.output and "dubins_tables.bin" in result.output
    assert "def propagate" not in result.output


def test_a_failing_spec_writes_neither_the_module_nor_its_tables_file(every_table_in_a_file, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nstates: [x]\ndynamics: {x: x +}\n")
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["compile", str(DUBINS), str(bad), "--lang", "python", "--step-style", "table",
                                       "-o", str(out)])
    assert result.exit_code == EXIT_USER_ERROR and not out.exists()


def test_the_bench_compares_the_two_forms_of_a_pickled_system(tmp_path):
    """bench/bench_python_import.py --pickles at a smoke size (README's issue-29 figures come from it)."""
    pickled = tmp_path / "dubins.pkl"
    pickled.write_bytes(pickle.dumps(system_of(DUBINS, Options(central=True))))
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_python_import.py"), "--pickles", str(pickled),
                          "--tables-file-above", "0", "--trials", "1", "--batch", "2", "--steps", "1"],
                         capture_output=True, text=True, check=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    rows = [line for line in out.stdout.splitlines() if line.startswith("| dubins |")]
    assert len(rows) == 2 and "python tables file" in rows[1] and rows[1].endswith("| yes |"), out.stdout
