"""One `treeringc compile` run over several specs: every spec is compiled in memory first, and only when all of
them succeeded is anything written, so a failing spec leaves every existing output (of every spec) as it was."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple

from .buildmeta import Rule, depfile_text, template_inputs
from .errors import TreeringcError
from .pipeline import Options, build_system
from .render import GeneratedFile, backend, render
from .spec import load_spec
from .writer import PlannedFile, check_plan, plan

STDIN = "-"


@dataclass(frozen=True)
class Batch:
    planned: Tuple[PlannedFile, ...]       # every output of every spec, in command-line order
    rules: Tuple[Rule, ...]                # one depfile rule per spec
    template_files: Tuple[str, ...]        # --templates and the files below it (inputs of every rule)

    def depfile(self, path: str, targets: Sequence[str] = ()) -> PlannedFile:
        """The Make rules of this run; `targets` (like `cc -MT`) replaces the outputs as the targets."""
        rules = self.rules
        if targets:
            prerequisites = tuple(dict.fromkeys(p for rule in self.rules for p in rule.prerequisites))
            rules = (Rule(tuple(targets), prerequisites),)
        return PlannedFile(Path(path), depfile_text(rules, self.template_files[1:]))

    def protected(self) -> Tuple[Path, ...]:
        """Inputs that no output may overwrite."""
        specs = [p for rule in self.rules for p in rule.prerequisites]
        return tuple(Path(p) for p in specs) + tuple(Path(p) for p in self.template_files)


def output_names(spec_name: str, language: str) -> Tuple[str, ...]:
    """The file names `render` gives the outputs of a spec called `spec_name`, without compiling it."""
    return tuple(pattern.format(name=spec_name) for _, pattern in backend(language).TEMPLATES)


def is_single_file(language: str) -> bool:
    return len(backend(language).TEMPLATES) == 1


def compile_batch(spec_paths: Sequence[str], language: str, output: str, options: Options,
                  names_only: bool = False, warn: Callable[[str], None] = lambda text: None,
                  progress: Optional[Callable[[int, int], None]] = None) -> Batch:
    """Compile (or, with `names_only`, only load and name) every spec; raise every spec error found together."""
    planned: List[PlannedFile] = []
    rules: List[Rule] = []
    diagnostics = []
    sources = {}
    templates = template_inputs(options.templates)
    for path in spec_paths:
        try:
            spec = load_spec(path, options.limits)
            for warning in spec.warnings:
                warn(warning)
            if names_only:
                files = tuple(GeneratedFile(name, "") for name in output_names(spec.name, language))
            else:
                files = render(build_system(spec, options, progress), language, options.templates, options.precision)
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
    batch = Batch(tuple(planned), tuple(rules), templates)
    check_plan(batch.planned, batch.protected())
    return batch

