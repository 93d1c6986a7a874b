"""Stage 8: template rendering. One strict Jinja environment; templates only loop over prepared data."""
from __future__ import annotations

import functools
import importlib
import os
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Tuple

from .. import budget
from ..errors import Location, SpecError
from ..options import LANGUAGES, Options, for_target  # noqa: F401 - LANGUAGES re-exported
from .escape import FILTERS, refuse_raw_user_text
from .stamps import GeneratedFile, body_placeholder, checked_template_file, options_key, seal

if TYPE_CHECKING:
    import jinja2

    from ..ir.types import MomentSystem


def builtin_template_dir() -> Path:
    """The built-in templates: each backend's folder (treeringc/backends/<lang>/) holds its own, and
    treeringc/backends/shared/ the macros the targets share, so template names read `c/source.c.jinja`,
    `shared/c_family.jinja` relative to this directory."""
    return Path(__file__).resolve().parent


def backend(language: str):
    """The backend package of `language` (treeringc/backends/<language>/): TEMPLATE_DIR, TEMPLATES, context."""
    return importlib.import_module(f".{language}", __package__)


def _python_tuple(values) -> str:
    values = tuple(values)
    return repr(values)


def _checked_loader(directories):
    """A FileSystemLoader that reads only regular files of a sane size (stamps.checked_template_file)."""
    import jinja2

    class CheckedLoader(jinja2.FileSystemLoader):
        def get_source(self, environment, template):
            for directory in self.searchpath:
                path = Path(directory) / template
                if path.exists() or path.is_symlink():
                    checked_template_file(path)
                    break
            return super().get_source(environment, template)

    return CheckedLoader(list(directories))


def _bytecode_cache():
    """Jinja's compiled templates kept between runs (parsing and compiling the templates was most of a small
    compile's time after its imports, issue 29): in $TREERINGC_CACHE_DIR, else $XDG_CACHE_HOME/treeringc or
    ~/.cache/treeringc; TREERINGC_CACHE_DIR set to "" turns it off. An entry is used only while the template's
    source is unchanged (Jinja compares checksums), so the output never depends on it; a directory that cannot
    be written means no cache, not an error."""
    import jinja2

    directory = os.environ.get("TREERINGC_CACHE_DIR")
    if directory is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        directory = os.path.join(base, "treeringc")
    if not directory:
        return None

    class QuietCache(jinja2.FileSystemBytecodeCache):
        def load_bytecode(self, bucket):
            try:
                super().load_bytecode(bucket)
            except Exception:   # a damaged or foreign entry: compile afresh
                bucket.reset()

        def dump_bytecode(self, bucket):
            try:
                os.makedirs(self.directory, exist_ok=True)
                super().dump_bytecode(bucket)
            except OSError:
                pass

    return QuietCache(os.path.join(directory, "templates"), "%s.jinja-cache")


@functools.lru_cache(maxsize=16)
def environment(directories: Tuple[str, ...]) -> jinja2.Environment:
    """One environment per template search path, kept for the process, so each template is compiled once
    (Jinja reloads a template whose file changed on disk). Jinja is imported here, on first use: the
    package imports this module, and an up-to-date compile never renders."""
    import jinja2

    env = jinja2.Environment(
        loader=_checked_loader(directories),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
        finalize=refuse_raw_user_text,
        bytecode_cache=_bytecode_cache(),
    )
    env.filters["tojson_tuple"] = _python_tuple
    env.filters.update(FILTERS)
    env.filters["pystr"] = FILTERS["py_str"]   # its older name
    env.filters["pyfloat"] = lambda value: repr(float(value))
    return env


def _template_path(directories, template_name: str) -> str:
    """The file the loader reads for `template_name` (the first directory that has it)."""
    for directory in directories:
        candidate = Path(directory) / template_name
        if candidate.is_file():
            return str(candidate)
    return template_name


def template_error(exc: BaseException, directories, template_name: str) -> SpecError:
    """Any failure while loading or rendering a template, at the template file and line that caused it: Jinja
    errors carry them; a Python error raised by a template expression ({{ 1/0 }}) is found in the traceback,
    whose frames Jinja rewrites to template lines; undecodable bytes are counted to their line."""
    import jinja2

    if isinstance(exc, UnicodeDecodeError):
        where = _template_path(directories, template_name)
        try:
            line = Path(where).read_bytes()[:exc.start].count(b"\n") + 1
        except OSError:
            line = 1
        return SpecError(Location(where, line, 1), "template error: the template is not valid UTF-8")
    where, line = None, None
    if isinstance(exc, jinja2.TemplateError):
        where, line = getattr(exc, "filename", None), getattr(exc, "lineno", None)
    if where is None:
        known = {str(Path(d).resolve()) for d in directories}
        for frame in reversed(traceback.extract_tb(exc.__traceback__)):
            if frame.filename.endswith(".py"):
                continue    # the built-in template folders hold the backends' Python too (escape.py, printers)
            if str(Path(frame.filename).resolve().parent) in known or any(
                    str(Path(frame.filename).resolve()).startswith(k + "/") for k in known):
                where, line = frame.filename, frame.lineno
                break
    message = exc.message if isinstance(exc, jinja2.TemplateError) and exc.message else f"{type(exc).__name__}: {exc}"
    return SpecError(Location(str(where or _template_path(directories, template_name)), line or 1, 1),
                     f"template error: {message}")


def render(system: MomentSystem, language: str, templates: Optional[Path] = None,
           precision: str = "double", options: Optional[Options] = None) -> Tuple[GeneratedFile, ...]:
    """The files of `language` for `system`; `options` (which then replaces `templates` and `precision`)
    carries every option a generated file depends on, and is named in its stamp."""
    import jinja2

    if options is None:
        options = Options(precision=precision, templates=templates)
    options = for_target(options, language)
    module = backend(language)
    directories = []
    if options.templates is not None:
        directories.append(Path(options.templates) / module.TEMPLATE_DIR)
        directories.append(Path(options.templates))
    directories.append(builtin_template_dir() / module.TEMPLATE_DIR)
    directories.append(builtin_template_dir())   # templates shared between languages, e.g. shared/*.jinja
    env = environment(tuple(str(d) for d in directories))
    budget.check(f"rendering the {language} code")
    context = module.context(system, options)
    placeholder = body_placeholder(system.source_sha256, options_key(options))
    files = []
    for template_name, pattern in module.TEMPLATES:
        budget.check(f"rendering {template_name}")
        try:
            text = env.get_template(template_name).render(**context)
        except (RecursionError, budget.BudgetExceeded):
            raise
        except Exception as exc:  # noqa: BLE001 - whatever a (custom) template does wrong is the template's error
            raise template_error(exc, directories, template_name) from None
        files.append(GeneratedFile(pattern.format(name=system.name), seal(text, placeholder)))
    # data the files read, written beside them (a large Python module's tables file, backends/tables_file.py)
    return tuple(files) + tuple(context.get("data_files", ()))
