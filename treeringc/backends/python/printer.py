"""The numpy backend's context: the Python family's (shared/python_family.py) with numpy as the array library.

Takes a MomentSystem and the Options; gives the dict python/module.py.jinja renders."""
from __future__ import annotations

from ...ir.types import MomentSystem
from ...options import TARGETS, Options
from ..shared.python_family import ArrayLibrary, ProgramPrinter, PythonPrinter
from ..shared.python_family import context as family_context

TEMPLATE_DIR = "python"
TEMPLATES = TARGETS["python"]
# Above this many terms a function is printed as data (shared/python_table.py): bench/bench_python_step.py
# measured the straight-line module's import and the table's run time (README, "Python speed").
TABLE_ABOVE = 1000


def library() -> ArrayLibrary:
    """numpy: a single-trajectory fast path on Python floats, and `_law_tables` checks its own params."""
    return ArrayLibrary(printer=PythonPrinter(), program_printer=ProgramPrinter(), stamp_tag=None,
                        scalar_fast_path=True, tables_check_params=True, array_type="np.ndarray",
                        file_name=TEMPLATES[0][1], cancellation_warning=True, propagate_checks_closure=True,
                        table_above=TABLE_ABOVE)


def context(system: MomentSystem, options: Options = Options()) -> dict:
    """What python/module.py.jinja (shared/python_module.jinja with numpy's parts) reads."""
    return family_context(system, options, library())
