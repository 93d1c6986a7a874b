"""One `treeringc compile` run over several specs: every spec is compiled in memory first, and only when all of
them succeeded is anything written, so a failing spec leaves every existing output (of every spec) as it was."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple

from .buildmeta import Batch, Rule, template_inputs
from .. import budget
from ..errors import Location, TreeringcError
from ..options import TABLES_FILE_TARGETS, TARGETS, Options
from ..pipeline import build_system
from ..backends import tables_file
from ..backends.render import GeneratedFile, render
from ..frontend.spec import load_spec
from .uptodate import output_names
from .writer import PlannedFile, check_plan, plan

STDIN = "-"


def is_single_file(language: str) -> bool:
    return len(TARGETS[language]) == 1


def named_outputs(spec_name: str, language: str, options: Options) -> Optional[Tuple[str, ...]]:
    """The names of the files a compile of the spec called `spec_name` writes, in the order `render` gives
    them, or None when only the built system can tell: a numpy or JAX module under `--tables-file auto`
    writes its tables file only past python_table.TABLES_FILE_ABOVE bytes of table arrays."""
    names = output_names(spec_name, language)
    if language not in TABLES_FILE_TARGETS or options.tables_file == "never":
        return names
    if options.tables_file == "always":
        return names + (tables_file.file_name(names[0]),)
    return None


def compile_batch(spec_paths: Sequence[str], language: str, output: str, options: Options,
                  names_only: bool = False, warn: Callable[[str], None] = lambda text: None,
                  progress: Optional[Callable[[int, int], None]] = None) -> Batch:
    """Compile (or, with `names_only`, only load and name) every spec; raise every spec error found together.
    With `names_only`, a numpy or JAX module under `--tables-file auto` is compiled all the same: whether it
    has a tables file depends on the size of its tables."""
    planned: List[PlannedFile] = []
    rules: List[Rule] = []
    diagnostics = []
    notes = []      # said only when every spec compiled: an error should not come after a note
    summaries = []  # one phrase per compiled spec, for the line a successful compile prints
    sources = {}
    templates = template_inputs(options.templates)
    for path in spec_paths:
        try:
            with budget.running(options.budget.max_seconds, progress):   # the budget covers the reading too
                budget.locate(Location(path if path != STDIN else "<stdin>"))
                budget.phase("reading the spec")
                spec = load_spec(path, options.limits)
                for warning in spec.warnings:
                    warn(warning)
                notes += spec.notes
                names = named_outputs(spec.name, language, options) if names_only else None
                if names is not None:
                    files = tuple(GeneratedFile(name, "") for name in names)
                else:
                    system = build_system(spec, options, progress)
                    budget.phase("rendering the code")
                    files = render(system, language, options=options)
                    notes += system.compile_notes
                    summaries.append(f"{system.name}: {system.n_moments} moments, {system.coordinates}, "
                                     f"{system.form}")
        except TreeringcError as exc:
            diagnostics += exc.diagnostics
            sources.update(exc.sources)   # the text of a spec read from '-' cannot be read again later
            continue
        outputs = plan(files, output)
        planned += outputs
        rules.append(Rule(tuple(str(p.path) for p in outputs), ((path,) if path != STDIN else ()) + templates))
    if diagnostics:
        error = TreeringcError(diagnostics)
        error.sources.update(sources)
        raise error
    batch = Batch(tuple(planned), tuple(rules), templates, tuple(notes), tuple(summaries))
    check_plan(batch.planned, batch.protected())
    return batch

