"""A compile whose outputs already carry the stamp it would write is a no-op that imports neither SymPy nor
numpy nor Jinja (treeringc.build.uptodate); anything else that reaches the outputs (spec content, version, every
option, the files themselves) makes it compile."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from treeringc.build import uptodate
from treeringc.cli import main
from treeringc.errors import EXIT_OK, EXIT_OUT_OF_DATE
from treeringc.options import Budget, Options

ROOT = Path(__file__).resolve().parent.parent
DUBINS = ROOT / "specs" / "dubins.yaml"
HEAVY = ("sympy", "numpy", "jinja2", "mpmath")

# Runs the command line in a fresh interpreter and reports which heavy modules it imported.
PROBE = """
import json, sys
from treeringc.cli import run
code = run(sys.argv[1:])
print(json.dumps({"code": code, "imported": sorted(m for m in %r if m in sys.modules)}))
""" % (HEAVY,)


def probe(*args):
    result = subprocess.run([sys.executable, "-c", PROBE, *map(str, args)], capture_output=True, text=True,
                            check=False, env=dict(os.environ, PYTHONHASHSEED="0"))
    return json.loads(result.stdout.strip().splitlines()[-1]), result.stderr


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.mark.parametrize("language, extra", [("python", ()), ("c", ("--check",)), ("cpp", ("--diff",)),
                                             ("c", ("--depfile", "{out}/car.d")), ("python", ("--check",)),
                                             # CasADi once stamped the style it forces, never the user's options
                                             ("casadi", ()), ("casadi", ("--check",)), ("jax", ("--check",))])
def test_an_up_to_date_compile_imports_no_sympy(tmp_path, language, extra):
    extra = tuple(a.format(out=tmp_path) for a in extra)
    args = ("compile", DUBINS, "--lang", language, "-o", tmp_path, "--max-moments", "900")
    first, _ = probe(*args, *(a for a in extra if a not in ("--check", "--diff")))
    assert first["code"] == 0 and "sympy" in first["imported"]    # the probe sees a real compile's imports
    assert "numpy" not in first["imported"]                         # not even a real compile needs numpy
    before = {p: p.read_bytes() for p in tmp_path.iterdir()}
    again, stderr = probe(*args, *extra)
    assert again == {"code": 0, "imported": []}, stderr
    assert {p: p.read_bytes() for p in tmp_path.iterdir()} == before
    if "--check" in extra or "--diff" in extra:
        assert "up to date" in stderr


def test_float_literals_need_no_numpy(tmp_path):
    result, _ = probe("compile", DUBINS, "--lang", "c", "--precision", "float", "-o", tmp_path)
    assert result["code"] == 0 and "numpy" not in result["imported"]
    assert b"0.5f" in (tmp_path / "dubins.c").read_bytes() or b"f *" in (tmp_path / "dubins.c").read_bytes()


def test_a_stale_output_is_compiled_and_reported(tmp_path):
    args = ("compile", DUBINS, "--lang", "c", "-o", tmp_path)
    assert run(*args).exit_code == EXIT_OK
    source = tmp_path / "dubins.c"
    data = source.read_bytes()
    source.write_bytes(data[:len(data) // 2] + b"/* a hand edit */\n" + data[len(data) // 2:])
    result, stderr = probe(*args, "--check")
    assert result["code"] == EXIT_OUT_OF_DATE and "out of date" in stderr and "sympy" in result["imported"]
    assert run(*args).exit_code == EXIT_OK
    assert probe(*args, "--check")[0] == {"code": EXIT_OK, "imported": []}


@pytest.mark.parametrize("option", [("--max-moments", "800"), ("--max-seconds", "30"), ("--max-degree", "40"),
                                    ("--max-exponent", "32"), ("--form", "unreduced"), ("--precision", "float"),
                                    ("--step-style", "table"), ("--step-style", "straight")])
def test_every_option_is_part_of_the_stamp(tmp_path, option):
    args = ("compile", DUBINS, "--lang", "c", "-o", tmp_path)
    assert run(*args).exit_code == EXIT_OK
    assert run(*args, "--check").exit_code == EXIT_OK
    assert run(*args, *option, "--check").exit_code == EXIT_OUT_OF_DATE
    assert run(*args, *option).exit_code == EXIT_OK
    assert b", options " in (tmp_path / "dubins.c").read_bytes()[:400]
    assert run(*args, *option, "--check").exit_code == EXIT_OK
    assert run(*args, "--check").exit_code == EXIT_OUT_OF_DATE


def test_template_content_counts_not_the_template_directory(tmp_path):
    templates = tmp_path / "tpl"
    (templates / "python").mkdir(parents=True)
    module = templates / "python" / "module.py.jinja"
    module.write_text("# {{ stamp|py_comment }}\n# one\n")
    args = ("compile", DUBINS, "-o", tmp_path / "out", "--templates", templates)
    assert run(*args).exit_code == EXIT_OK
    assert probe(*args, "--check")[0] == {"code": EXIT_OK, "imported": []}
    module.write_text("# {{ stamp|py_comment }}\n# two\n")
    assert run(*args, "--check").exit_code == EXIT_OUT_OF_DATE
    assert run(*args).exit_code == EXIT_OK and (tmp_path / "out" / "dubins.py").read_text().endswith("# two\n")
    moved = tmp_path / "elsewhere"
    templates.rename(moved)
    assert run("compile", DUBINS, "-o", tmp_path / "out", "--templates", moved, "--check").exit_code == EXIT_OK


def test_spec_content_and_version_count_but_comments_do_not(tmp_path, monkeypatch):
    spec = tmp_path / "car.yaml"
    text = DUBINS.read_text()
    spec.write_text(text)
    options = Options()
    assert run("compile", spec, "-o", tmp_path).exit_code == EXIT_OK
    assert uptodate.current_batch([str(spec)], "python", str(tmp_path), options) is not None
    spec.write_text("# a comment\n" + text)
    assert uptodate.current_batch([str(spec)], "python", str(tmp_path), options) is not None
    spec.write_text(text.replace("var: 0.03", "var: 0.05"))
    assert uptodate.current_batch([str(spec)], "python", str(tmp_path), options) is None
    spec.write_text(text)
    monkeypatch.setattr(uptodate, "__version__", "99.0")
    assert uptodate.current_batch([str(spec)], "python", str(tmp_path), options) is None


def test_the_no_op_leaves_what_a_forced_compile_writes(tmp_path):
    args = ("compile", DUBINS, "--lang", "cpp", "-o", tmp_path / "a", "--max-degree", "50")
    assert run(*args).exit_code == EXIT_OK
    assert run(*args).exit_code == EXIT_OK        # the no-op
    assert run("compile", DUBINS, "--lang", "cpp", "-o", tmp_path / "b", "--max-degree", "50", "--force").exit_code == 0
    assert (tmp_path / "a" / "dubins.hpp").read_bytes() == (tmp_path / "b" / "dubins.hpp").read_bytes()


def test_options_key_is_empty_for_defaults_and_covers_every_field():
    assert uptodate.options_key(Options()) == ""
    keys = {uptodate.options_key(o) for o in (Options(form="reduced"), Options(budget=Budget(max_moments=1)),
                                              Options(precision="float"), Options(step_style="table"))}
    assert len(keys) == 4 and "" not in keys


@pytest.mark.parametrize("language, option", [("c", ("--tables-file", "never")), ("cpp", ("--tables-file", "always")),
                                              ("casadi", ("--tables-file", "always")),
                                              ("casadi", ("--step-style", "table"))])
def test_an_option_that_cannot_change_a_target_leaves_its_outputs_current(tmp_path, language, option):
    """options.IGNORED_OPTIONS: C, C++ and CasADi write no tables file and CasADi prints one style, so
    switching those options neither recompiles nor changes a byte (it once recompiled every time)."""
    args = ("compile", DUBINS, "--lang", language, "-o", tmp_path)
    assert run(*args).exit_code == EXIT_OK
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert probe(*args, *option, "--check")[0] == {"code": EXIT_OK, "imported": []}
    assert run(*args, *option, "--force").exit_code == EXIT_OK
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


@pytest.mark.parametrize("language", ["python", "jax"])
def test_the_tables_file_option_counts_where_it_can_change_the_files(tmp_path, language):
    args = ("compile", DUBINS, "--lang", language, "-o", tmp_path)
    assert run(*args).exit_code == EXIT_OK
    assert run(*args, "--tables-file", "always", "--check").exit_code == EXIT_OUT_OF_DATE
