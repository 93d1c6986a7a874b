"""The build documentation and hook stay true: docs/templates.md documents exactly the variables each backend
passes to its templates, and the pre-commit hook's command behaves as docs/build.md says."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from conftest import system_of
from treeringc.cli import main
from treeringc.backends.render import backend

ROOT = Path(__file__).resolve().parent.parent
SPECS = (ROOT / "specs" / "dubins.yaml", Path(__file__).parent / "data" / "build" / "unicycle.yaml")
TEMPLATES_DOC = (ROOT / "docs" / "templates.md").read_text()
COMMON = {"system", "stamp", "description"}   # documented once, for every template


def _section(title: str) -> str:
    start = TEMPLATES_DOC.index(f"## {title}")
    end = TEMPLATES_DOC.find("\n## ", start + 1)
    return TEMPLATES_DOC[start:end if end >= 0 else None]


def _documented(title: str) -> set:
    """Names in the first column of the section's variable table."""
    return {name for line in _section(title).splitlines() if line.startswith("| `")
            for name in re.findall(r"`(\w+)`", line.split("|")[1])}


@pytest.fixture(scope="module")
def systems():
    return [system_of(spec) for spec in SPECS]


def _keys(language: str, systems) -> set:
    return {key for system in systems for key in backend(language).context(system)}


def test_python_template_variables_are_documented(systems):
    assert _keys("python", systems) == _documented("Python") | COMMON


def test_jax_template_receives_the_python_variables(systems):
    extra = _keys("jax", systems) - _keys("python", systems)
    assert _keys("python", systems) <= _keys("jax", systems) and extra == _documented("JAX")
    assert "exactly the Python template's variables" in _section("JAX")


def test_casadi_template_receives_the_python_variables(systems):
    extra = _keys("casadi", systems) - _keys("python", systems)
    assert _keys("python", systems) <= _keys("casadi", systems) and extra == _documented("CasADi")
    assert "exactly the Python template's variables" in _section("CasADi")


def test_c_family_template_variables_are_documented(systems):
    assert _keys("c", systems) | _keys("cpp", systems) == _documented("C and C++") | COMMON


def test_ir_attributes_are_documented():
    from dataclasses import fields

    from treeringc.ir import MomentSystem
    documented = set(re.findall(r"`system\.(\w+)`", _section("Variables every template receives")))
    assert documented == {f.name for f in fields(MomentSystem)} | {"n_moments"}


def test_pre_commit_hook_command_passes_when_current_and_fails_when_stale(tmp_path, monkeypatch):
    (hook,) = [h for h in yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text()) if h["id"] == "treeringc-check"]
    assert hook["pass_filenames"] is False and hook["language"] == "python"
    command = shlex.split(hook["entry"])
    assert command[0] == "treeringc"
    monkeypatch.chdir(tmp_path)
    Path("dubins.yaml").write_bytes(SPECS[0].read_bytes())
    args = command[1:] + ["dubins.yaml", "--lang", "c", "-o", "gen"]   # the documented use
    runner = CliRunner()
    assert runner.invoke(main, args).exit_code == 1                   # nothing generated yet
    assert runner.invoke(main, [a for a in args if a != "--check"]).exit_code == 0
    assert runner.invoke(main, args).exit_code == 0
    Path("gen/dubins.c").write_text(Path("gen/dubins.c").read_text() + "/* hand edit */\n")
    stale = runner.invoke(main, args)
    assert stale.exit_code == 1 and "gen/dubins.c" in stale.stderr
