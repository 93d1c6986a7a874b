"""User text cannot inject code: the spec's file name and description reach every generated file only
through treeringc/backends/escape.py, whatever bytes they hold.

The fuzzer renders a fixed system under arbitrary file names (any bytes a Linux file name may hold, so not
always UTF-8) and descriptions, and checks that the code did not change: the Python module's syntax tree
equals the baseline's but for the docstring, and the C and C++ files preprocess (comments removed) to the
baseline's tokens and compile warning-free. The CLI tests run the red team's names end to end."""
from __future__ import annotations

import ast
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from c_harness import C_FLAGS, CXX_FLAGS, compiler
from conftest import ROOT, system_of
from treeringc import render
from treeringc.cli import main
from treeringc.backends.escape import UserText, c_comment, c_str, py_doc, visible

SPEC = """treeringc: 1
name: inject
description: a car
inputs: [u]
states:
  x: x + cos(th)
  th: th + u + w
disturbances:
  w: {dist: normal, std: 0.1}
initial:
  x: {dist: normal, std: 1}
  th: {dist: uniform, low: 0, high: 1}
moments: [{order: 2, of: [x, cos(th), sin(th)]}]
"""
EXAMPLES = int(os.environ.get("TREERINGC_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)

# Any bytes a Linux file name may hold (no '/', no NUL), as Python sees them: os.fsdecode's surrogateescape.
file_names = st.binary(min_size=1, max_size=40).filter(lambda b: b"/" not in b and b"\0" not in b).map(os.fsdecode)
_NASTY = ['"""', "'''", "*/", "/*", "??/", "\\", "\\N", "\\x", "\n", "\r", "\u2028", "\u0085", "\u202e", "\x00",
          "#", "//", "%", "{{", "}}", "{%", "\udcff", "$", "`"]
descriptions = st.one_of(st.text(max_size=120),
                         st.lists(st.sampled_from(_NASTY + ["a", " ", "é"]), max_size=30).map("".join))
HOSTILE_NAMES = ['x""";__import__("os").system("touch PWNED");"""y.yaml', "back\\N.yaml", "trail\\",
                 os.fsdecode(b"\xff\xfe caf\xc3\xa9 \xed\xa0\x80.yaml"), 'x"; int pwned; \"*.yaml', "a??=b??.yaml",
                 "bidi\u202egnp.yaml", "line\u2028break.yaml"]


@pytest.fixture(scope="module")
def baseline():
    system = system_of(SPEC)
    return system, {language: render(system, language) for language in ("python", "c", "cpp")}


def _code_of_module(text: str) -> str:
    """The module's syntax tree without its docstring: what importing it executes."""
    tree = ast.parse(text)
    assert isinstance(tree.body[0], ast.Expr) and isinstance(tree.body[0].value, ast.Constant)
    return ast.dump(ast.Module(body=tree.body[1:], type_ignores=[]))


def _check_python(text: str, expected_code: str, name: str) -> None:
    compile(text, "inject.py", "exec")
    assert _code_of_module(text) == expected_code
    namespace: dict = {"__name__": "inject"}
    exec(compile(text, "inject.py", "exec"), namespace)   # the code is the baseline's: importing is safe
    assert f"from {visible(name)} (sha256" in namespace["__doc__"]


def _preprocessed(path: Path, tool: str, flags) -> str:
    result = subprocess.run([tool, *flags, "-E", "-P", str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result.stdout


def _check_c_family(files, baseline_files, directory: Path) -> None:
    for (generated, original) in zip(files, baseline_files):
        for content, stem in ((generated.content, "new"), (original.content, "old")):
            (directory / stem).mkdir(exist_ok=True)
            (directory / stem / generated.name).write_text(content, encoding="utf-8")
    for generated in files:
        suffix = Path(generated.name).suffix
        if suffix == ".h":
            continue
        tool, flags = (compiler("cc"), C_FLAGS) if suffix == ".c" else (compiler("c++"), CXX_FLAGS + ["-x", "c++"])
        new, old = directory / "new" / generated.name, directory / "old" / generated.name
        result = subprocess.run([tool, *flags, "-fsyntax-only", str(new)], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        assert _preprocessed(new, tool, flags) == _preprocessed(old, tool, flags)


@FUZZ
@given(name=file_names, description=descriptions)
def test_no_file_name_or_description_changes_the_python_code(baseline, name, description):
    system, files = baseline
    hostile = dataclasses.replace(system, source_name=name, description=description)
    (generated,) = render(hostile, "python")
    generated.content.encode("utf-8")     # always writable
    _check_python(generated.content, _code_of_module(files["python"][0].content), name)


@pytest.mark.skipif(not compiler("cc") or not compiler("c++"), reason="needs a C and a C++ compiler")
@settings(FUZZ, max_examples=max(10, EXAMPLES // 3))
@given(name=file_names, description=descriptions)
def test_no_file_name_or_description_changes_the_c_or_cpp_code(baseline, tmp_path_factory, name, description):
    system, files = baseline
    hostile = dataclasses.replace(system, source_name=name, description=description)
    directory = tmp_path_factory.mktemp("inject")
    for language in ("c", "cpp"):
        generated = render(hostile, language)
        for item in generated:
            item.content.encode("utf-8")
        _check_c_family(generated, files[language], directory)


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_hostile_spec_file_names_compile_to_harmless_code(tmp_path, name):
    directory = tmp_path / "work"
    directory.mkdir()
    os.chdir(directory)
    try:
        spec_path = directory / name
        spec_path.write_text(SPEC)
        for language in ("python", "c", "cpp"):
            result = CliRunner().invoke(main, ["compile", name, "--lang", language, "-o", "gen"])
            assert result.exit_code == 0, result.output
        module = subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, 'gen'); import inject; "
                                 "print(inject.__doc__.splitlines()[2])"], capture_output=True, text=True)
        assert module.returncode == 0, module.stderr
        assert f"from {visible(name)} (sha256" in module.stdout
        if compiler("cc"):
            subprocess.run([compiler("cc"), *C_FLAGS, "-c", "gen/inject.c", "-o", "inject.o"], check=True)
        if compiler("c++"):
            subprocess.run([compiler("c++"), *CXX_FLAGS, "-fsyntax-only", "-x", "c++", "gen/inject.hpp"], check=True)
        assert sorted(p.name for p in directory.iterdir() if p.name not in ("gen", "inject.o")) == [name]
    finally:
        os.chdir(ROOT)


def test_each_context_filter_reads_back_as_the_visible_text():
    hostile = 'a"""b\\N*/c/*??/\n\udcff\u202e'
    shown = visible(hostile)
    assert "\n" not in shown and "\u202e" not in shown and "\\xff" in shown
    assert ast.literal_eval('"""' + py_doc(hostile) + '"""') == shown
    assert ast.literal_eval(c_str(hostile).replace("\\?", "?")) is not None
    assert "*/" not in c_comment(hostile) and "??" not in c_comment(hostile)
    assert not c_comment("ends in a backslash \\").endswith("\\")


def test_templates_cannot_print_user_text_without_a_filter(tmp_path):
    system = system_of(SPEC)
    for raw in ("{{ stamp }}", "{{ description }}", "{% for line in description %}{{ line }}{% endfor %}"):
        (tmp_path / "python").mkdir(exist_ok=True)
        (tmp_path / "python" / "module.py.jinja").write_text('"""' + raw + '"""\n')
        with pytest.raises(Exception, match="filter of its context"):
            render(system, "python", templates=tmp_path)
    assert isinstance(visible("x"), str) and not isinstance(visible(UserText("x")), UserText)
