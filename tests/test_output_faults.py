"""Faults of the surroundings are user errors (exit 2, a message, nothing written), not internal errors: a full
or closed standard output, a closed standard input, a broken custom template, very long output names."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import ROOT
from treeringc.cli import main

DUBINS = ROOT / "specs" / "dubins.yaml"
TREERINGC = [sys.executable, "-m", "treeringc.cli"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
@pytest.mark.parametrize("args", [["compile", str(DUBINS), "-o", "-"], ["basis", str(DUBINS)]])
def test_a_full_standard_output_is_an_output_error(args):
    with open("/dev/full", "wb") as full:
        result = subprocess.run(TREERINGC + args, stdout=full, stderr=subprocess.PIPE, text=True)
    assert result.returncode == 2, result.stderr
    assert result.stderr == "<stdout>:1:1: error: cannot write to standard output: No space left on device\n"


def test_a_closed_standard_input_is_a_user_error(tmp_path):
    result = subprocess.run(TREERINGC + ["compile", "-", "-o", str(tmp_path / "x.py")], stdin=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, close_fds=True, preexec_fn=lambda: os.close(0))
    assert result.returncode == 2, result.stderr
    assert "<stdin>:1:1: error: cannot read the spec from standard input" in result.stderr
    assert "Traceback" not in result.stderr and list(tmp_path.iterdir()) == []


def test_errors_in_a_spec_from_stdin_show_the_line_and_caret(tmp_path):
    text = "treeringc: 1\nname: x\nstates:\n  x: x + z\nmoments: [x]\n"
    result = CliRunner().invoke(main, ["compile", "-", "-o", str(tmp_path / "x.py")], input=text)
    assert result.exit_code == 2
    assert result.stderr.splitlines()[:3] == ["<stdin>:4:10: error: undeclared name 'z' in update of state 'x'",
                                              "    4 |   x: x + z", "      |          ^"]


@pytest.mark.parametrize("body, line, message", [
    ("ok\n{{ 1/0 }}\n", 2, "ZeroDivisionError"),
    ("ok\nok\n{{ undefined_thing }}\n", 3, "'undefined_thing' is undefined"),
    ("{% for x in %}\n", 1, "Expected an expression"),
    ("{{ stamp }}\n", 1, "filter of its context"),
])
def test_a_failing_custom_template_is_reported_at_its_file_and_line(tmp_path, body, line, message):
    (tmp_path / "templates" / "python").mkdir(parents=True)
    template = tmp_path / "templates" / "python" / "module.py.jinja"
    template.write_text(body)
    result = CliRunner().invoke(main, ["compile", str(DUBINS), "-o", str(tmp_path / "out"),
                                       "--templates", str(tmp_path / "templates")])
    assert result.exit_code == 2, result.output
    first = result.stderr.splitlines()[0]
    assert first.startswith(f"{template}:{line}:1: error: template error: ") and message in first
    assert not (tmp_path / "out").exists()


def test_a_template_that_is_not_utf8_is_reported_at_the_bad_line(tmp_path):
    (tmp_path / "templates" / "c").mkdir(parents=True)
    template = tmp_path / "templates" / "c" / "source.c.jinja"
    template.write_bytes(b"/* fine */\n/* \xff */\n")
    result = CliRunner().invoke(main, ["compile", str(DUBINS), "--lang", "c", "-o", str(tmp_path / "out"),
                                       "--templates", str(tmp_path / "templates")])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"{template}:2:1: error: template error: the template is not valid UTF-8")


@pytest.mark.parametrize("length", [243, 244, 250, 255])
def test_output_names_up_to_the_file_system_limit_are_written(tmp_path, length):
    target = tmp_path / ("a" * (length - 3) + ".py")
    result = CliRunner().invoke(main, ["compile", str(DUBINS), "-o", str(target)])
    assert result.exit_code == 0, result.output
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_long_non_ascii_output_names_are_cut_at_a_character(tmp_path):
    target = tmp_path / ("é" * 126 + ".py")     # 252 + 3 bytes
    assert CliRunner().invoke(main, ["compile", str(DUBINS), "-o", str(target)]).exit_code == 0
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


@pytest.mark.parametrize("body, message", [
    ("import sys\nsys.exit(0)\n", "cannot load module: SystemExit"),
    ("STATES = 5\nMOMENTS = 3\n", "module's STATES differ"),
    ("raise RuntimeError('boom')\n", "cannot load module: RuntimeError: boom"),
])
def test_verify_module_that_exits_or_has_the_wrong_shape_is_a_user_error(tmp_path, body, message):
    module = tmp_path / "bad.py"
    module.write_text(body)
    result = CliRunner().invoke(main, ["verify", str(DUBINS), "--module", str(module), "--samples", "100",
                                       "--steps", "1"])
    assert result.exit_code == 2, result.output
    assert f"{module}:1:1: error: {message}" in result.stderr


def test_verify_module_whose_functions_misbehave_is_a_user_error(tmp_path):
    from conftest import system_of
    from treeringc import render

    (generated,) = render(system_of(DUBINS), "python")
    module = tmp_path / "wrong.py"
    module.write_text(generated.content + "\n\ndef propagate(m0, steps=None, inputs=None):\n    raise SystemExit(0)\n")
    result = CliRunner().invoke(main, ["verify", str(DUBINS), "--raw", "--module", str(module), "--samples", "100",
                                       "--steps", "1"])
    assert result.exit_code == 2, result.output
    assert "the module failed: SystemExit" in result.stderr


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "0"])
def test_budgets_and_thresholds_must_be_positive_finite_numbers(value):
    result = CliRunner().invoke(main, ["basis", str(DUBINS), "--max-seconds", value])
    assert result.exit_code == 2 and "--max-seconds" in result.output


def test_a_request_larger_than_max_moments_is_reported_as_such(tmp_path):
    spec = tmp_path / "lin.yaml"
    spec.write_text("treeringc: 1\nname: lin\nstates:\n  x: x + w\n  y: y + x\n  z: z + y\ndisturbances:\n"
                    "  w: {dist: normal, std: 1}\nmoments: [{order: 6, of: [x, y, z]}]\n")
    result = CliRunner().invoke(main, ["basis", str(spec), "--max-moments", "50"])
    assert result.exit_code == 2
    assert result.stderr.startswith(f"{spec}:9:27: error: the spec requests 83 moments, more than the limit of 50")
    assert "closure" not in result.stderr.splitlines()[0]


def test_writing_to_stdout_raises_no_deprecation_warning(tmp_path):
    """click.get_binary_stream is deprecated: `-o -` writes through sys.stdout.buffer."""
    result = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-m", "treeringc.cli", "compile",
                             str(DUBINS), "-o", "-"], capture_output=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(b'"""Exact moment propagator') and not result.stderr
