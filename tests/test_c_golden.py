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
from treeringc import build_system, load_spec, render
from treeringc.options import Options

HERE = Path(__file__).resolve().parent
SPEC = HERE / "data" / "unicycle_inputs.yaml"
GOLDEN = HERE / "golden"
UPDATE = os.environ.get("TREERINGC_UPDATE_GOLDEN") == "1"


@pytest.mark.parametrize("language, step_style, central", [
    ("c", "auto", None), ("cpp", "auto", None), ("c", "table", None), ("cpp", "table", None),
    ("c", "auto", False), ("cpp", "auto", False)])
def test_generated_code_matches_golden(language, step_style, central):
    """The default compile (central coordinates; straight-line code for this small system), the table step,
    forced, and the raw moments (--raw) of the paper."""
    options = Options(step_style=step_style, central=central)
    files = render(build_system(load_spec(str(SPEC)), options), language, options=options)   # the CLI's default
    assert files, "no files rendered"
    folder = language + ("" if step_style == "auto" else f"-{step_style}") + ("-raw" if central is False else "")
    for generated in files:
        path = GOLDEN / folder / generated.name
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
