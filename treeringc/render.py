"""Stage 8: template rendering. One strict Jinja environment; templates only loop over prepared data."""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Tuple

from .errors import Location, SpecError
from .options import LANGUAGES, Options  # noqa: F401 - LANGUAGES re-exported
from .uptodate import body_placeholder, options_key, seal

if TYPE_CHECKING:
    import jinja2

    from .ir import MomentSystem


@dataclass(frozen=True)
class GeneratedFile:
    name: str          # file name inside the output directory
    content: str


def builtin_template_dir() -> Path:
    """Templates ship inside the wheel as treeringc/templates; in a checkout they sit at the top level."""
    installed = Path(__file__).resolve().parent / "templates"
    if (installed / "python").is_dir():
        return installed
    return Path(__file__).resolve().parent.parent / "templates"


def backend(language: str):
    return importlib.import_module(f".printing.{language}", __package__)


def _python_tuple(values) -> str:
    values = tuple(values)
    return repr(values)


@functools.lru_cache(maxsize=16)
def environment(directories: Tuple[str, ...]) -> jinja2.Environment:
    """One environment per template search path, kept for the process, so each template is compiled once
    (Jinja reloads a template whose file changed on disk). Jinja is imported here, on first use: the
    package imports this module, and an up-to-date compile never renders."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(list(directories)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["tojson_tuple"] = _python_tuple
    env.filters["pystr"] = lambda value: repr(str(value))
    env.filters["pyfloat"] = lambda value: repr(float(value))
    return env


def render(system: MomentSystem, language: str, templates: Optional[Path] = None,
           precision: str = "double", options: Optional[Options] = None) -> Tuple[GeneratedFile, ...]:
    """The files of `language` for `system`; `options` (which then replaces `templates` and `precision`)
    carries every option a generated file depends on, and is named in its stamp."""
    import jinja2

    if options is None:
        options = Options(precision=precision, templates=templates)
    module = backend(language)
    directories = []
    if options.templates is not None:
        directories.append(Path(options.templates) / module.TEMPLATE_DIR)
        directories.append(Path(options.templates))
    directories.append(builtin_template_dir() / module.TEMPLATE_DIR)
    directories.append(builtin_template_dir())   # templates shared between languages, e.g. shared/*.jinja
    env = environment(tuple(str(d) for d in directories))
    context = module.context(system, options)
    placeholder = body_placeholder(system.source_sha256, options_key(options))
    files = []
    for template_name, pattern in module.TEMPLATES:
        try:
            text = env.get_template(template_name).render(**context)
        except jinja2.TemplateError as exc:
            where = getattr(exc, "filename", None) or template_name
            line = getattr(exc, "lineno", None) or 1
            raise SpecError(Location(str(where), line, 1), f"template error: {exc.message}") from None
        files.append(GeneratedFile(pattern.format(name=system.name), seal(text, placeholder)))
    return tuple(files)
