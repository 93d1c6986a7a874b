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


# --tables-file auto|always|never (Options.tables_file): what --list-outputs names is what a compile writes


def listed_and_written(tmp_path, language, mode, *extra):
    """(the paths --list-outputs prints, the files a compile writes into an empty directory, the depfile's
    outputs) for DUBINS under `--tables-file mode`."""
    out = tmp_path / f"{language}-{mode}"
    args = ["compile", str(DUBINS), "--lang", language, "--tables-file", mode, "-o", str(out), *extra]
    listing = CliRunner().invoke(main, args + ["--list-outputs"])
    assert listing.exit_code == 0, listing.output
    assert not out.exists()   # listing writes nothing
    depfile = tmp_path / f"{language}-{mode}.d"
    result = CliRunner().invoke(main, args + ["--depfile", str(depfile)])
    assert result.exit_code == 0, result.output
    rule = depfile.read_text().split(":", 1)[0].replace("\\\n", " ").split()
    return set(listing.output.split()), {str(p) for p in out.iterdir()}, set(rule)


def propagated(module_path):
    module = imported(module_path)
    moments = module.propagate(module.initial_moments(), 3)
    assert np.isfinite(moments).all()
    return moments


@pytest.mark.parametrize("mode", ["auto", "always", "never"])
@pytest.mark.parametrize("language", ["python", "jax"])
@pytest.mark.parametrize("large", [False, True], ids=["small", "past-threshold"])
def test_list_outputs_names_exactly_the_files_a_compile_writes(monkeypatch, tmp_path, mode, language, large):
    if language == "jax":
        pytest.importorskip("jax").config.update("jax_enable_x64", True)
    extra = ()
    if large:   # dubins with every function a table stands in for a module past 1 MiB of arrays
        monkeypatch.setattr(python_table, "TABLES_FILE_ABOVE", 0)
        extra = ("--step-style", "table")
    listed, written_files, rule = listed_and_written(tmp_path, language, mode, *extra)
    assert listed == written_files == rule
    module = tmp_path / f"{language}-{mode}" / ("dubins.py" if language == "python" else "dubins_jax.py")
    data = module.with_name(tables_file.file_name(module.name))
    assert data.exists() == (mode == "always" or (mode == "auto" and large))
    assert written_files == {str(module)} | ({str(data)} if data.exists() else set())
    propagated(module)


@pytest.mark.parametrize("language", ["c", "cpp", "casadi"])
def test_targets_without_tables_write_no_tables_file_in_any_mode(every_table_in_a_file, tmp_path, language):
    for mode in ("auto", "always", "never"):
        listed, written_files, rule = listed_and_written(tmp_path, language, mode, "--step-style", "table")
        assert listed == written_files == rule
        assert not any(name.endswith(tables_file.SUFFIX) for name in written_files)


@pytest.mark.parametrize("language, module_name", [("python", "dubins"), ("jax", "dubins_jax")])
def test_always_writes_a_tables_file_of_no_arrays_that_the_module_reads(tmp_path, language, module_name):
    system = system_of(DUBINS, Options(central=False))
    files = render(system, language, options=Options(tables_file="always"))   # straight-line: no table arrays
    assert [f.name for f in files] == [f"{module_name}.py", f"{module_name}_tables.bin"]
    data = files[1].content
    assert len(data) == tables_file.HEADER_BYTES
    name, digest, size = tables_file.referenced(files[0].content.encode("utf-8"))
    assert (name, size) == (f"{module_name}_tables.bin", len(data)) and tables_file.matches(data, digest, size)
    # the file is checked at import, and nothing that reads table arrays is printed with it
    for helper in ("def _table_array", "class _Deferred", "def _table_sum", "def _levels"):
        assert helper not in files[0].content
    (inline,) = render(system, language, options=Options(tables_file="never"))
    module = written(files, tmp_path / "always")
    assert np.array_equal(propagated(module), propagated(written([inline], tmp_path / "never")))
    (module.parent / f"{module_name}_tables.bin").unlink()
    with pytest.raises(FileNotFoundError, match=f"reads its tables from the file {module_name}_tables.bin"):
        imported(module)


def test_up_to_date_check_and_check_follow_the_mode(tmp_path):
    runner, out = CliRunner(), tmp_path / "out"

    def compile_dubins(mode, *extra):
        return runner.invoke(main, ["compile", str(DUBINS), "-o", str(out), "--tables-file", mode, *extra])

    assert compile_dubins("always").exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == ["dubins.py", "dubins_tables.bin"]
    again = compile_dubins("always", "--depfile", str(tmp_path / "d.d"))   # the stamp check: nothing compiled
    assert again.exit_code == 0 and "up to date" in again.output, again.output
    assert "dubins_tables.bin" in (tmp_path / "d.d").read_text()
    assert compile_dubins("always", "--check").exit_code == 0
    stale = compile_dubins("auto", "--check")   # the auto module is inline: another module, another stamp
    assert stale.exit_code == 1 and "dubins.py" in stale.output and "dubins_tables.bin" not in stale.output
    assert compile_dubins("never").exit_code == 0
    assert compile_dubins("always", "--check").exit_code == 1
    (out / "dubins_tables.bin").unlink()
    assert compile_dubins("never", "--check").exit_code == 0   # no longer an output
    diff = compile_dubins("always", "--diff")
    assert diff.exit_code == 1 and "dubins_tables.bin" in diff.output and "missing:" in diff.output, diff.output


def test_a_module_named_by_o_lists_its_tables_file_beside_it(tmp_path):
    args = ["compile", str(DUBINS), "-o", str(tmp_path / "car.py"), "--tables-file", "always"]
    listing = CliRunner().invoke(main, args + ["--list-outputs"])
    assert listing.output.split() == [str(tmp_path / "car.py"), str(tmp_path / "dubins_tables.bin")]
    assert CliRunner().invoke(main, args).exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["car.py", "dubins_tables.bin"]
    propagated(tmp_path / "car.py")


@pytest.mark.parametrize("language", ["python", "jax"])
def test_standard_output_with_always_is_a_usage_error(tmp_path, language):
    result = CliRunner().invoke(main, ["compile", str(DUBINS), "--lang", language, "-o", "-", "--tables-file",
                                       "always"])
    assert result.exit_code == EXIT_USER_ERROR and "--tables-file always writes a second" in result.output
    assert "def propagate" not in result.output


def test_standard_output_with_never_carries_a_module_past_the_threshold(every_table_in_a_file, tmp_path):
    refused = CliRunner().invoke(main, compile_args("-o", "-"))
    assert refused.exit_code == EXIT_USER_ERROR and "--tables-file never" in refused.output
    result = CliRunner().invoke(main, compile_args("-o", "-", "--tables-file", "never"))
    assert result.exit_code == 0, result.output
    assert "_tables_file(" not in result.stdout and "_decode(" in result.stdout
    (tmp_path / "dubins.py").write_text(result.stdout)
    propagated(tmp_path / "dubins.py")
    cpp = CliRunner().invoke(main, ["compile", str(DUBINS), "--lang", "cpp", "-o", "-", "--tables-file", "always"])
    assert cpp.exit_code == 0 and "namespace" in cpp.stdout   # C++ writes no tables file: one stream is enough


def test_the_option_is_documented_in_help_and_options_keep_the_booleans():
    text = CliRunner().invoke(main, ["compile", "--help"]).output
    assert "--tables-file [auto|always|never]" in text and "--list-outputs then compiles" in " ".join(text.split())
    assert Options(tables_file=True).tables_file == "auto" == Options().tables_file
    assert Options(tables_file=False).tables_file == "never"
    assert Options(tables_file=False) == Options(tables_file="never")
    with pytest.raises(ValueError, match="Options.tables_file is 'sometimes'; expected one of auto, always, never"):
        Options(tables_file="sometimes")
