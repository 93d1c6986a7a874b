"""The command line: a thin click layer over the Python API in `treeringc.pipeline`.

Exit codes: 0 success; 1 outputs out of date (--check); 2 usage or spec error; 3 internal error;
130 interrupted.
"""
from __future__ import annotations

import sys
import traceback
from pathlib import Path
from typing import Optional

import click

from . import basis_report
from ._version import __version__
from .errors import EXIT_INTERNAL_ERROR, EXIT_INTERRUPTED, EXIT_USER_ERROR, TreeringcError
from .expr import Limits
from .pipeline import Options, build_system
from .progress import completion_progress
from .render import LANGUAGES, render
from .spec import FORMS, load_spec
from .treering import Budget
from .writer import plan, write

REPORT_URL = "https://github.com/treeringc/treeringc/issues"


class UserError(click.ClickException):
    """A spec or usage error: already formatted as FILE:LINE:COL: error: ..."""

    exit_code = EXIT_USER_ERROR

    def show(self, file=None):
        click.echo(self.message, err=True)


def _run(ctx: click.Context, action):
    """Run `action`, mapping every failure to its documented exit code."""
    debug = ctx.find_root().params.get("debug", False)
    try:
        return action()
    except TreeringcError as exc:
        raise UserError(exc.format()) from None
    except KeyboardInterrupt:
        click.echo("treeringc: interrupted; no output was changed", err=True)
        ctx.exit(EXIT_INTERRUPTED)
    except (click.ClickException, click.exceptions.Exit):
        raise
    except Exception as exc:  # noqa: BLE001 - the one place internal errors are turned into a report
        if debug:
            traceback.print_exc()
        click.echo(f"treeringc: internal error ({type(exc).__name__}: {exc}); please report it at "
                   f"{REPORT_URL}{'' if debug else ' (rerun with --debug for a traceback)'}", err=True)
        ctx.exit(EXIT_INTERNAL_ERROR)


def budget_options(function):
    options = [
        click.option("--form", type=click.Choice(FORMS), default=None,
                     help="Moment update form (overrides the spec's `form`)."),
        click.option("--max-moments", type=click.IntRange(1), default=Budget.max_moments, show_default=True,
                     help="Stop TreeRing when the basis grows past this many moments."),
        click.option("--max-seconds", type=click.FloatRange(0, min_open=True), default=Budget.max_seconds,
                     show_default=True, help="Stop TreeRing after this many seconds."),
        click.option("--max-degree", type=click.IntRange(1), default=Budget.max_degree, show_default=True,
                     help="Stop TreeRing when a moment's total degree exceeds this."),
        click.option("--max-exponent", type=click.IntRange(1), default=Limits.max_exponent, show_default=True,
                     help="Largest exponent allowed in spec expressions."),
    ]
    for option in reversed(options):
        function = option(function)
    return function


def _options(form, max_moments, max_seconds, max_degree, max_exponent, **extra) -> Options:
    return Options(form=form, limits=Limits(max_exponent=max_exponent),
                   budget=Budget(max_moments, max_seconds, max_degree), **extra)


def _print_warnings(spec) -> None:
    for warning in spec.warnings:
        click.echo(warning, err=True)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="treeringc")
@click.option("--debug", is_flag=True, help="Show tracebacks of internal errors.")
def main(debug: bool) -> None:
    """Compile stochastic (trigonometric) polynomial systems into exact moment propagators."""


@main.command("compile")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--lang", "language", type=click.Choice(LANGUAGES), default="python", show_default=True,
              help="Target language.")
@click.option("-o", "--output", default=".", show_default=True, metavar="DIR_OR_FILE",
              help="Output directory (or, for a single-file target, a file path).")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double", show_default=True,
              help="Scalar type of generated C code.")
@click.option("--templates", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Directory overriding the built-in templates (same names).")
@budget_options
@click.pass_context
def compile_command(ctx, spec_path, language, output, precision, templates, **budget) -> None:
    """Compile SPEC into a moment propagator."""
    options = _options(**budget, precision=precision, templates=templates)

    def action():
        spec = load_spec(spec_path, options.limits)
        _print_warnings(spec)
        with completion_progress() as progress:
            system = build_system(spec, options, progress)
        files = render(system, language, options.templates, options.precision)
        planned = plan(files, output)
        write(planned, protect=[Path(spec_path)] if spec_path != "-" else [])

    _run(ctx, action)


@main.command("basis")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True)
@budget_options
@click.pass_context
def basis_command(ctx, spec_path, fmt, **budget) -> None:
    """Print the completed moment basis of SPEC and each moment's update."""
    options = _options(**budget)

    def action():
        spec = load_spec(spec_path, options.limits)
        _print_warnings(spec)
        with completion_progress() as progress:
            system = build_system(spec, options, progress)
        text = basis_report.as_json(system) if fmt == "json" else basis_report.as_text(system)
        click.echo(text, nl=False)

    _run(ctx, action)


def run(argv: Optional[list] = None) -> int:
    try:
        main.main(args=argv, prog_name="treeringc", standalone_mode=True)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
