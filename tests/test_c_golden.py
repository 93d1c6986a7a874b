"""Golden files of the C and C++ targets for one small spec with inputs, so that every change to the
generated code shows up as a reviewable diff.

Regenerate after an intended change with:  TREERINGC_UPDATE_GOLDEN=1 python -m pytest tests/test_c_golden.py
(then review `git diff tests/golden`).
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path

import pytest

from conftest import system_of
from treeringc import render
from treeringc.options import Options

HERE = Path(__file__).resolve().parent
SPEC = HERE / "data" / "unicycle_inputs.yaml"
GOLDEN = HERE / "golden"
UPDATE = os.environ.get("TREERINGC_UPDATE_GOLDEN") == "1"


@pytest.mark.parametrize("language, step_style", [("c", "auto"), ("cpp", "auto"), ("c", "table"), ("cpp", "table")])
def test_generated_code_matches_golden(language, step_style):
    """The default step (straight-line code for this small system) and the table step, forced."""
    files = render(system_of(SPEC), language, options=Options(step_style=step_style))
    assert files, "no files rendered"
    for generated in files:
        path = GOLDEN / (language if step_style == "auto" else f"{language}-{step_style}") / generated.name
        if UPDATE:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(generated.content, encoding="utf-8")
            continue
        assert path.exists(), f"{path} is missing: run with TREERINGC_UPDATE_GOLDEN=1 to create it"
        expected = path.read_text(encoding="utf-8")
        if generated.content != expected:
            diff = "".join(difflib.unified_diff(expected.splitlines(True), generated.content.splitlines(True),
                                                f"golden/{language}/{generated.name}", "generated", n=2))
            pytest.fail(f"generated {generated.name} differs from the golden file (rerun with "
                        f"TREERINGC_UPDATE_GOLDEN=1 if intended):\n{diff[:6000]}", pytrace=False)


def test_rendering_is_reproducible():
    system = system_of(SPEC)
    for language in ("c", "cpp"):
        assert render(system, language) == render(system_of(SPEC), language)
