"""The README's first commands work for a new user: the main job writes where `pip install .` does not
(setuptools leaves its own build/), and CI installs every extra so that no test skips for a missing package."""
from __future__ import annotations

import contextlib
import io
import re
import shlex
import tomllib

from click.testing import CliRunner

from conftest import ROOT
from treeringc.cli import main

README = (ROOT / "README.md").read_text()
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_main_job_writes_outside_setuptools_build_directory(tmp_path, monkeypatch):
    (setup,) = re.findall(r"^pip install \. && (treeringc compile .*)$", README, re.M)
    args = shlex.split(setup)[1:]
    output = args[args.index("-o") + 1]
    assert output.rstrip("/") not in ("build", ".", "") and not output.startswith("build/")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "dubins.yaml").write_bytes((ROOT / "specs" / "dubins.yaml").read_bytes())
    assert CliRunner().invoke(main, args).exit_code == 0
    assert (tmp_path / output / "dubins.py").is_file()
    assert not re.search(r"-o build\b", README)


def test_the_test_extra_holds_every_optional_test_dependency():
    test_extra = " ".join(PYPROJECT["project"]["optional-dependencies"]["test"])
    for package in ("pytest", "pytest-xdist", "hypothesis", "scipy", "matplotlib", "jsonschema"):
        assert package in test_extra
    assert "pip install -e '.[test]' && python -m pytest -q -n auto" in README


def test_ci_installs_every_extra(monkeypatch):
    script = (ROOT / ".ci" / "run").read_text()
    snippet = script.split("<<'PY'\n", 1)[1].split("\nPY\n", 1)[0]
    out = io.StringIO()
    monkeypatch.chdir(ROOT)
    with contextlib.redirect_stdout(out):
        exec(compile(snippet, ".ci/run", "exec"), {})
    assert out.getvalue().strip().split(",") == list(PYPROJECT["project"]["optional-dependencies"])
    assert 'pip install -q -e ".[${extras}]"' in script
