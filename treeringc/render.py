"""Stage 8: template rendering. One strict Jinja environment; templates only loop over prepared data."""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Tuple

import jinja2

from .errors import Location, SpecError
from .ir import MomentSystem

LANGUAGES = ("python", "c", "cpp", "jax")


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


def environment(directories) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader([str(d) for d in directories]),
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
           precision: str = "double") -> Tuple[GeneratedFile, ...]:
    module = backend(language)
    directories = []
    if templates is not None:
        directories.append(Path(templates) / module.TEMPLATE_DIR)
        directories.append(Path(templates))
    directories.append(builtin_template_dir() / module.TEMPLATE_DIR)
    directories.append(builtin_template_dir())   # templates shared between languages, e.g. shared/*.jinja
    env = environment(directories)
    context = module.context(system, precision)
    files = []
    for template_name, pattern in module.TEMPLATES:
        try:
            text = env.get_template(template_name).render(**context)
        except jinja2.TemplateError as exc:
            where = getattr(exc, "filename", None) or template_name
            line = getattr(exc, "lineno", None) or 1
            raise SpecError(Location(str(where), line, 1), f"template error: {exc.message}") from None
        files.append(GeneratedFile(pattern.format(name=system.name), text))
    return tuple(files)
