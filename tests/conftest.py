"""Shared test helpers: compile a spec (a path or YAML text) and import the generated Python module."""
from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path

import pytest

from treeringc import build_system, load_spec, load_spec_text

from treeringc import render
from treeringc.pipeline import Options

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.yaml"))
_counter = itertools.count()


def system_of(spec_or_text, options: Options = Options()):
    if isinstance(spec_or_text, Path):
        spec = load_spec(str(spec_or_text), options.limits)
    else:
        spec = load_spec_text(spec_or_text.encode(), "test.yaml", options.limits)
    return build_system(spec, options)


def import_generated(system, directory: Path, language: str = "python"):
    """Render the Python (or JAX) target of `system` into `directory` and import it under a unique name."""
    (generated,) = render(system, language)
    path = directory / generated.name
    path.write_text(generated.content)
    spec = importlib.util.spec_from_file_location(f"generated_{system.name}_{next(_counter)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def compile_python(tmp_path):
    def build(spec_or_text, options: Options = Options()):
        return import_generated(system_of(spec_or_text, options), tmp_path)
    return build
