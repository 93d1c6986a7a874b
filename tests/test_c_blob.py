"""Byte tables (c_blob): past BLOB_ABOVE elements the C and C++ tables are little-endian bytes in string
literals. The same system under both forms (BLOB_ABOVE forced to 0: every table bytes, against infinity: every
table numeric) gives bit-identical results from step, propagate, step_batch (its tiles and its blocks of
trajectories), to_raw and from_raw, in C (double and float) and C++, with the loaders' memcpy and their shifts
(TREERINGC_SHIFT_LOADS); all compile warning-free under -Wall -Wextra -Werror -pedantic. The literal spelling and the float rounding are checked on their own."""
from __future__ import annotations

import ctypes
import re
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from c_harness import C_FLAGS, CXX_FLAGS
from conftest import system_of
from test_c_table import ANGLE_INPUT
from treeringc import render
from treeringc.backends.shared import c_blob, c_table
from treeringc.options import Options

STEPS, BATCH = 5, 19   # 19 trajectories: two full tiles and blocks and a partial one

# C: ctypes calls the functions themselves; C++: one extern "C" wrapper per function, for double, the only
# symbols the library exports (both forms' inline tables have the same names: exported, g++ makes them unique
# process-wide, and the second library loaded would read the first one's)
CPP_WRAPPER = """#include "{name}.hpp"
extern "C" {{
#pragma GCC visibility push(default)
int w_propagate(const double *m0, std::size_t steps, const double *u, double *traj);
int w_step_batch(std::size_t n, const double *m, const double *u, double *out);
void w_to_raw(const double *m, double *raw);
void w_from_raw(const double *raw, double *m);
int w_propagate(const double *m0, std::size_t steps, const double *u, double *traj) {{ (void){name}::propagate(m0, steps, u, traj); return 0; }}
int w_step_batch(std::size_t n, const double *m, const double *u, double *out) {{ (void){name}::step_batch(n, m, u, out); return 0; }}
void w_to_raw(const double *m, double *raw) {{ {name}::to_raw(m, raw); }}
void w_from_raw(const double *raw, double *m) {{ {name}::from_raw(raw, m); }}
#pragma GCC visibility pop
}}
"""


def build(system, options: Options, language: str, blob_above, directory: Path, monkeypatch, extra=()) -> Path:
    """The shared library of `system` with every table numeric (blob_above infinite) or bytes (0)."""
    monkeypatch.setattr(c_blob, "BLOB_ABOVE", blob_above)
    directory.mkdir(parents=True)
    files = render(system, language, options=options)
    for generated in files:
        (directory / generated.name).write_text(generated.content)
    text = "".join(generated.content for generated in files)
    assert ("unsigned char" in text and "load_" in text) == (blob_above == 0)
    if language == "c":
        command = [shutil.which("gcc"), *C_FLAGS, "-O2", "-shared", "-fPIC", f"{system.name}.c"]
    else:
        wrapper = CPP_WRAPPER.format(name=system.name).splitlines(keepends=True)
        # a system in raw coordinates has no conversions
        (directory / "wrap.cpp").write_text("".join(line for line in wrapper if system.central or "_raw" not in line))
        command = [shutil.which("g++"), *CXX_FLAGS, "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "wrap.cpp"]
    subprocess.run(command + [*extra, "-o", "lib.so", "-lm"], cwd=directory, check=True, capture_output=True, text=True)
    return directory / "lib.so"


def results(library: Path, system, language: str, precision: str) -> dict:
    lib = ctypes.CDLL(str(library))
    scalar = np.float32 if precision == "float" else np.float64
    pointer = ctypes.POINTER(ctypes.c_float if precision == "float" else ctypes.c_double)
    n, k = system.n_moments, len(system.inputs)
    rng = np.random.default_rng(7)
    m0 = (0.1 + rng.random(n)).astype(scalar)
    u = (0.2 * rng.random((STEPS, k))).astype(scalar)
    batch_m = (0.1 + rng.random((n, BATCH))).astype(scalar)     # structure of arrays: moment-major
    batch_u = (0.2 * rng.random((k, BATCH))).astype(scalar)
    traj = np.zeros((STEPS + 1, n), scalar)
    out = np.zeros((n, BATCH), scalar)
    raw, back = np.zeros(n, scalar), np.zeros(n, scalar)

    def p(a):
        return a.ctypes.data_as(pointer)

    name = system.name + "_" if language == "c" else "w_"
    getattr(lib, name + "propagate")(p(m0), ctypes.c_size_t(STEPS), p(u), p(traj))
    getattr(lib, name + "step_batch")(ctypes.c_size_t(BATCH), p(batch_m), p(batch_u), p(out))
    if not system.central:   # no conversions (tests/test_c_block_batch.py)
        return {"propagate": traj, "step_batch": out}
    getattr(lib, name + "to_raw")(p(m0), p(raw))
    getattr(lib, name + "from_raw")(p(raw), p(back))
    return {"propagate": traj, "step_batch": out, "to_raw": raw, "from_raw": back}


@pytest.fixture(scope="module")
def central_angle_car():
    options = Options(central=True, step_style="table")
    return system_of(ANGLE_INPUT, options), options


@pytest.mark.parametrize("tiles", [True, False], ids=["tiles", "blocks"])
@pytest.mark.parametrize("language, precision", [("c", "double"), ("c", "float"), ("cpp", "double")])
def test_bytes_and_numbers_give_the_same_bits(central_angle_car, language, precision, tiles, tmp_path, monkeypatch):
    if shutil.which("gcc" if language == "c" else "g++") is None:
        pytest.skip("no compiler")
    system, options = central_angle_car
    options = Options(central=True, step_style="table", precision=precision)
    if not tiles:   # step_batch over blocks of trajectories: the batch's own tables
        monkeypatch.setattr(c_table, "TILE_SCRATCH", 0)
    numeric = results(build(system, options, language, float("inf"), tmp_path / "numbers", monkeypatch),
                      system, language, precision)
    blob = results(build(system, options, language, 0, tmp_path / "bytes", monkeypatch), system, language, precision)
    # the loaders' portable path (shifts), which big-endian hosts take
    shifted = results(build(system, options, language, 0, tmp_path / "shifts", monkeypatch, ["-DTREERINGC_SHIFT_LOADS"]),
                      system, language, precision)
    for key, values in numeric.items():
        assert np.isfinite(values).all() and np.any(values != 0), key
        assert values.tobytes() == blob[key].tobytes() == shifted[key].tobytes(), key


def c_literal_bytes(text: str) -> bytes:
    """The bytes a C compiler makes of the inside of a string literal with octal escapes only."""
    out, k = bytearray(), 0
    while k < len(text):
        if text[k] == "\\":
            digits = re.match(r"[0-7]{1,3}", text[k + 1:]).group(0)
            out.append(int(digits, 8))
            k += 1 + len(digits)
        else:
            out.append(ord(text[k]))
            k += 1
    return bytes(out)


def test_literal_text_spells_every_byte():
    data = bytes(range(256)) + b"\x001\x07" + b"7??=" + b"\x3f\x3f" + bytes([0, 48, 9, 55, 92, 34])
    text = c_blob.literal_text(data)
    assert c_literal_bytes(text) == data
    assert "?" not in text and '"' not in text.replace('\\"', "")   # no trigraph, no end of the literal
    assert all(32 <= ord(ch) < 127 for ch in text)
    assert c_blob.literal_text(b"\x00a") == "\\0a" and c_blob.literal_text(b"\x001") == "\\0001"


@pytest.mark.parametrize("text", ["0.1", "1e-45", "3.4028235e38", "16777217", "0.30000001192092896", "-2.5e-39"])
def test_float32_bits_round_as_a_compiler(text):
    expected = np.array([text], dtype=np.float64)   # a double first: only where that cannot double-round
    bits = c_blob.float32_bits(text)
    value = struct.unpack("<f", struct.pack("<I", bits))[0]
    if text == "16777217":
        assert value == 16777216.0   # the tie rounds to even
    else:
        assert value == np.float32(expected[0])


def test_declared_size_past_the_values_is_zero_filled(monkeypatch):
    monkeypatch.setattr(c_blob, "BLOB_ABOVE", 0)
    table = c_blob.Tables("c", "s").make("s_x_", "unsigned short", 4, ["1", "300"])
    body = table.declaration("static const").split("s_x_[9] =\n", 1)[1]
    assert c_literal_bytes(body.split('"')[1]) == struct.pack("<4H", 1, 300, 0, 0)
    assert table.at("k") == "s_load_u16(s_x_ + 2 * (k))"


LOADER_PROGRAM = """{includes}
{body}
int main(void)
{{
    printf("%.17g %.9g %u %u %lu\\n", {reads});
    return 0;
}}
"""


@pytest.mark.parametrize("language", ["c", "cpp"])
@pytest.mark.parametrize("shifts", [False, True], ids=["memcpy", "shifts"])
def test_loaders_are_written_by_the_template_from_python_decisions(language, shifts, tmp_path, monkeypatch):
    """Tables.loaders gives decisions only (no C text), shared/c_blob.jinja writes the loaders of every kind,
    and they read back each table's values, by memcpy and by shifts."""
    compiler = shutil.which("g++" if language == "cpp" else "gcc") or pytest.skip("needs gcc/g++")
    monkeypatch.setattr(c_blob, "BLOB_ABOVE", 0)
    tables = c_blob.Tables(language, "probe")
    made = [tables.make(tables.name(key), ctype, 3, values) for key, ctype, values in (
        ("f64", "double", ["0.1", "-2.5e300", "3.0"]), ("f32", "float", ["0.1f", "1.5f", "-7.25f"]),
        ("u8", "unsigned char", ["1", "200", "3"]), ("u16", "unsigned short", ["4", "65000", "6"]),
        ("u32", "unsigned", ["7", "4000000000", "9"]))]
    assert [t.kind for t in made] == ["f64", "f32", "u8", "u16", "u32"]
    decisions = tables.loaders()
    assert [f["name"] for f in decisions["functions"]] == [f"{tables.loader}{kind}" for kind in c_blob.KINDS]
    texts = [value for f in decisions["functions"] for value in f.values() if isinstance(value, str)]
    assert not any(mark in text for text in texts for mark in "(){};\n")   # names and types, no C text
    scope = "" if language == "c" else "detail::"   # C++: the tables and their loaders in namespace detail
    reads = [f"({cast}){t.at(1, scope)}" for t, cast in zip(made, ("double", "double", "unsigned", "unsigned",
                                                                    "unsigned long"))]
    declare = "static const" if language == "c" else "inline constexpr"
    body = "\n".join(t.declaration(declare) for t in made) + "\n" + tables.loaders_text()
    if language == "cpp":
        body = f"namespace detail {{\n{body}}}\n"
    program = LOADER_PROGRAM.format(
        includes="#include <stdio.h>\n#include <stdint.h>\n#include <string.h>" if language == "c"
        else "#include <cstdio>\n#include <cstdint>\n#include <cstring>\nusing std::printf;",
        body=body, reads=", ".join(reads))
    source = tmp_path / ("probe.c" if language == "c" else "probe.cpp")
    source.write_text(program)
    flags = (C_FLAGS if language == "c" else CXX_FLAGS) + (["-DTREERINGC_SHIFT_LOADS"] if shifts else [])
    subprocess.run([compiler, *flags, str(source), "-o", str(tmp_path / "probe")], check=True,
                   capture_output=True, text=True)
    out = subprocess.run([str(tmp_path / "probe")], check=True, capture_output=True, text=True).stdout.split()
    assert out == ["%.17g" % -2.5e300, "1.5", "200", "65000", "4000000000"]
