"""The command line: a thin click layer over the Python API in `treeringc.pipeline`.

Exit codes: 0 success; 1 outputs out of date (--check); 2 usage or spec error; 3 internal error;
130 interrupted.

Start-up matters (Makefiles with many specs, --check in CI): this module imports only what every command
needs; the compiler (SymPy, numpy, Jinja) is imported by the commands that use it, and not at all by a
compile whose outputs are already current (treeringc.uptodate).
"""
from __future__ import annotations

import dataclasses
import errno
import math
import os
import signal
import time
import sys
import traceback
from pathlib import Path
from typing import Optional

import click

from ._version import __version__
from .errors import (EXIT_INTERNAL_ERROR, EXIT_INTERRUPTED, EXIT_USER_ERROR, INTERRUPTED_MESSAGE, OutputError,
                     Terminated, TreeringcError, handle_termination_signals)
from .options import (FORMS, LANGUAGES, LIMIT_HELP, STEP_STYLES, TABLES_FILE_MODES, TABLES_FILE_TARGETS, TARGETS,
                      Budget, Limits, Options, limit_flag)
from .progress import completion_progress
from .build.buildmeta import Report
from .build.writer import InterruptedAfterCommit, write

STDIN = "-"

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
        _attach_spec_sources(exc)
        raise UserError(exc.format()) from None
    except InterruptedAfterCommit as exc:
        click.echo("treeringc: interrupted; every output had already been written", err=True)
        ctx.exit(EXIT_INTERRUPTED if exc.signum == signal.SIGINT else 128 + exc.signum)
    except Terminated as exc:
        click.echo(exc.message, err=True)
        ctx.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo(INTERRUPTED_MESSAGE, err=True)
        ctx.exit(EXIT_INTERRUPTED)
    except (click.ClickException, click.exceptions.Exit):
        raise
    except OSError as exc:
        if exc.errno not in _STREAM_ERRORS:
            raise _internal(ctx, exc, debug)
        # click.echo to a full disk or a closed pipe (treeringc basis > /dev/full, ... | head)
        _silence_stdout()
        raise UserError(OutputError("<stdout>", f"cannot write to standard output: {exc.strerror}").format()) from None
    except Exception as exc:  # noqa: BLE001 - the one place internal errors are turned into a report
        raise _internal(ctx, exc, debug)


def _internal(ctx: click.Context, exc: BaseException, debug: bool):
    if debug:
        traceback.print_exception(exc)
    click.echo(internal_error_message(exc, debug), err=True)
    return click.exceptions.Exit(EXIT_INTERNAL_ERROR)


_STREAM_ERRORS = (errno.EPIPE, errno.ENOSPC, errno.EIO, errno.EBADF, errno.EDQUOT)


def write_stdout(data: bytes) -> None:
    """`-o -`: the bytes to standard output; a closed or full one is an output error, not an internal one."""
    stream = getattr(sys.stdout, "buffer", None)
    if stream is None:
        raise OutputError("<stdout>", "cannot write to standard output: it is closed")
    try:
        stream.write(data)
        stream.flush()
    except OSError as exc:
        _silence_stdout()
        raise OutputError("<stdout>", f"cannot write to standard output: {exc.strerror}") from None


def _silence_stdout() -> None:
    """After a failed write, point descriptor 1 at /dev/null, so that the interpreter's final flush of what
    is still buffered neither fails again nor prints 'Exception ignored'."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
    except OSError:
        pass


def _attach_spec_sources(exc: TreeringcError) -> None:
    """Errors raised after loading (no closure) point into the spec too: show those lines as well."""
    from .errors import OutputError
    from .frontend.yamltree import MAX_SPEC_BYTES

    if isinstance(exc, OutputError):
        return
    for diagnostic in exc.diagnostics:
        name = diagnostic.location.file
        if name in exc.sources or name.startswith("<"):
            continue
        try:
            path = Path(name)
            if path.is_file() and path.stat().st_size <= MAX_SPEC_BYTES:
                exc.attach_source(name, path.read_bytes().decode("utf-8", errors="replace"))
        except OSError:
            pass


def internal_error_message(exc: BaseException, debug: bool) -> str:
    """One line: internal errors are bugs, so the message asks for a report."""
    detail = " ".join(str(exc).split())[:200]
    return (f"treeringc: internal error ({type(exc).__name__}: {detail}); please report it at {REPORT_URL}"
            f"{'' if debug else ' (rerun with --debug for a traceback)'}")


class PositiveFinite(click.FloatRange):
    """A positive, finite float: NaN passes every comparison of a plain range (and would switch a budget
    off), infinity is no budget at all."""

    name = "positive number"

    def __init__(self):
        super().__init__(0, min_open=True)

    def convert(self, value, param, ctx):
        result = super().convert(value, param, ctx)
        if not math.isfinite(result):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return result


class Orders(click.ParamType):
    """`2,4,6`: closure orders, each an integer >= 2 (the lowest order a closure has)."""

    name = "orders"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            orders = tuple(int(part) for part in str(value).split(","))
        except ValueError:
            self.fail(f"{value!r} is not a comma-separated list of integers, e.g. 2,4,6", param, ctx)
        if any(order < 2 for order in orders):
            self.fail(f"{value!r}: every closure order is at least 2", param, ctx)
        return orders


def budget_options(function):
    options = [
        click.option("--form", type=click.Choice(FORMS), default=None,
                     help="Moment update form (overrides the spec's `form`)."),
        click.option("--central/--raw", "central", default=None,
                     help="Moment coordinates (overrides the spec's `central`): --central (the default "
                          "wherever available) propagates means and central moments, exact far from the origin; "
                          "--raw the raw moments E[x^a...] of the paper."),
        click.option("--max-moments", type=click.IntRange(1), default=Budget.max_moments, show_default=True,
                     help="Stop TreeRing when the basis grows past this many moments."),
        click.option("--max-seconds", type=PositiveFinite(), default=Budget.max_seconds,
                     show_default=True, help="Stop the compile after this many seconds (every phase counts)."),
        click.option("--max-degree", type=click.IntRange(1), default=Budget.max_degree, show_default=True,
                     help="Stop TreeRing when a moment's total degree exceeds this."),
    ] + [click.option(limit_flag(f.name), f.name, type=click.IntRange(1), default=f.default, show_default=True,
                      help=LIMIT_HELP[f.name]) for f in dataclasses.fields(Limits)]
    for option in reversed(options):
        function = option(function)
    return function


def _options(form, central, max_moments, max_seconds, max_degree, **extra) -> Options:
    limits = Limits(**{f.name: extra.pop(f.name) for f in dataclasses.fields(Limits)})
    return Options(form=form, central=central, limits=limits, budget=Budget(max_moments, max_seconds, max_degree),
                   **extra)


def _print_warnings(spec) -> None:
    for warning in spec.warnings:
        click.echo(warning, err=True)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="treeringc")
@click.option("--debug", is_flag=True, help="Show tracebacks of internal errors.")
def main(debug: bool) -> None:
    """Compile stochastic (trigonometric) polynomial systems into exact moment propagators."""


STDOUT = "-"   # as -o: write the single output file to standard output


@main.command("compile", epilog="Exit codes: 0 ok; 1 some output out of date (--check, --diff); 2 usage or spec "
                                  "error; 3 internal error; 130 interrupted. Outputs are written together, and only when every SPEC compiled.")
@click.argument("spec_paths", metavar="SPEC...", nargs=-1, required=True,
                type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--lang", "language", type=click.Choice(LANGUAGES), default="python", show_default=True,
              help="Target language.")
@click.option("-o", "--output", default=".", show_default=True, metavar="DIR_OR_FILE",
              help="Output directory (or, for one spec and a single-file target, a file path; '-' is stdout).")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double", show_default=True,
              help="Scalar type of generated C code.")
@click.option("--templates", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None,
              help="Directory overriding the built-in templates (same names).")
@click.option("--step-style", type=click.Choice(STEP_STYLES), default="auto", show_default=True,
              help="The step (and, in Python and JAX, the other sums of terms): straight-line code, coefficient "
                   "tables driven by a loop (compiles and imports fast at any size), or chosen by size.")
@click.option("--tables-file", type=click.Choice(TABLES_FILE_MODES), default="auto", show_default=True,
              help="Where a numpy or JAX module's table arrays go: the file NAME_tables.bin beside it past 1 MiB "
                   "of them (auto: --list-outputs then compiles to know), always such a file (even of no "
                   "arrays: Makefiles that list the outputs want this), or never (inline; works with -o -).")
@click.option("--force", is_flag=True, help="Compile even when every output already carries the stamp of this "
                                           "spec content, treeringc version and options.")
@click.option("--check", is_flag=True,
              help="Write nothing; exit 1 if any output would change (naming it), 0 if all are up to date.")
@click.option("--diff", is_flag=True, help="Like --check, and print a unified diff of what would change.")
@click.option("--depfile", type=click.Path(dir_okay=False), default=None, metavar="FILE",
              help="Also write a Make rule: the outputs depend on the spec and the templates.")
@click.option("--depfile-target", "depfile_targets", multiple=True, metavar="TARGET",
              help="Name TARGET instead of the outputs as the depfile rule's target (repeatable; like cc -MT).")
@click.option("--list-outputs", is_flag=True, help="Print the paths a compile would write, one a line; write nothing.")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success (no summary line).")
@budget_options
@click.pass_context
def compile_command(ctx, spec_paths, language, output, precision, templates, step_style, tables_file, force, check,
                    diff, depfile, depfile_targets, list_outputs, quiet, **budget) -> None:
    """Compile each SPEC ('-' reads standard input) into a moment propagator."""
    started = time.monotonic()
    options = _options(**budget, precision=precision, templates=templates, step_style=step_style,
                       tables_file=tables_file)
    _check_compile_usage(spec_paths, language, output, check or diff, depfile, depfile_targets, list_outputs)
    if output == STDOUT and tables_file == "always" and language in TABLES_FILE_TARGETS:
        raise click.UsageError("-o - carries one file, and --tables-file always writes a second beside the module; "
                               "give an output directory or file with -o (or --tables-file never)")
    if precision != "double" and language != "c":
        hint = {"cpp": "the C++ header is a template over its scalar type: call NAME::step<float>(...) instead",
                "python": "the numpy module computes in float64", "jax": "the JAX module computes in the dtype "
                "JAX is configured for (float32 unless jax_enable_x64 is set)",
                "casadi": "CasADi computes in double; Function.generate writes casadi_real C"}.get(language, "")
        raise click.UsageError(f"--precision applies to --lang c only; {hint}")

    def action():
        from .build.uptodate import current_batch

        batch = None
        if not (force or list_outputs or output == STDOUT):
            batch = current_batch(spec_paths, language, output, options)
        writing, written = not (list_outputs or check or diff or output == STDOUT), None
        if batch is None:
            from .build.batch import compile_batch

            with completion_progress() as progress:   # the line covers every phase, writing included
                batch = compile_batch(spec_paths, language, output, options, names_only=list_outputs,
                                      warn=lambda text: click.echo(text, err=True), progress=progress)
                if writing:
                    written = _write_outputs(batch, depfile, depfile_targets, progress)
        elif writing:
            written = _write_outputs(batch, depfile, depfile_targets, None)
        if list_outputs:
            for item in batch.planned:
                click.echo(str(item.path))
        elif output == STDOUT:
            _check_one_stream(batch)
            write_stdout(batch.planned[0].data)
        elif check or diff:
            # the depfile is an output too: a missing or stale one is reported like any other
            extra = (batch.depfile(depfile, depfile_targets),) if depfile else ()
            report = Report.of(batch.planned + extra)
            if diff:
                click.echo(report.diff(), nl=False)
            for line in report.summary():
                click.echo(line, err=True)
            ctx.exit(report.exit_code)
        else:
            for note in batch.notes:     # after the outputs, so that no error follows a note
                click.echo(note, err=True)
            if not quiet:
                click.echo(batch.summary_line(written, time.monotonic() - started), err=True)

    _run(ctx, action)


def _write_outputs(batch, depfile, depfile_targets, progress):
    """Write the batch's outputs (and the depfile), under the progress line's last phase."""
    if progress is not None:
        progress.phase("writing the outputs")
    extra = (batch.depfile(depfile, depfile_targets),) if depfile else ()
    return write(batch.planned + extra, batch.protected())


def _check_one_stream(batch) -> None:
    """-o - carries one file: a module that reads its tables from a file beside it cannot go there."""
    if len(batch.planned) > 1:
        names = ", ".join(item.path.name for item in batch.planned[1:])
        raise OutputError("<stdout>", f"the module reads its tables from a file beside it ({names}), which standard "
                          "output cannot carry (a module of more than 1 MiB of tables, docs/build.md)",
                          "give an output directory or file with -o, or keep the tables inline with "
                          "--tables-file never")


def _check_compile_usage(spec_paths, language, output, checking, depfile, depfile_targets, list_outputs) -> None:
    """Option combinations that cannot work, rejected before any work (click.UsageError exits with 2)."""
    if depfile_targets and not depfile:
        raise click.UsageError("--depfile-target needs --depfile")
    if list(spec_paths).count(STDIN) > 1:
        raise click.UsageError("standard input ('-') can be read only once")
    if output == STDOUT:
        if len(spec_paths) != 1:
            raise click.UsageError("-o - writes one spec to standard output; give exactly one SPEC")
        if len(TARGETS[language]) != 1:
            raise click.UsageError(f"the {language} target is more than one file; give an output directory")
        if checking or depfile or list_outputs:
            raise click.UsageError("-o - cannot be combined with --check, --diff, --depfile or --list-outputs")
    elif len(spec_paths) > 1 and Path(output).suffix and not Path(output).is_dir():
        raise click.UsageError(f"several specs need an output directory, not the file '{output}'")
    if checking and list_outputs:
        raise click.UsageError("--list-outputs cannot be combined with --check or --diff")


@main.command("basis")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True)
@budget_options
@click.pass_context
def basis_command(ctx, spec_path, fmt, **budget) -> None:
    """Print the completed moment basis of SPEC and each moment's update."""
    options = _options(**budget)

    def action():
        from .tools import basis_report
        from .pipeline import build_system
        from .frontend.spec import load_spec

        spec = load_spec(spec_path, options.limits)
        _print_warnings(spec)
        with completion_progress() as progress:
            system = build_system(spec, options, progress)
        text = basis_report.as_json(system) if fmt == "json" else basis_report.as_text(system)
        click.echo(text, nl=False)

    _run(ctx, action)


@main.command("verify")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False))
@click.option("--steps", type=click.IntRange(0), default=None,
              help="Horizon T (default: the rows of --inputs, else 50).")
@click.option("--samples", type=click.IntRange(100), default=20_000, show_default=True,
              help="Monte Carlo sample paths (z-scores rely on the central limit theorem).")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True, help="Monte Carlo seed.")
@click.option("--inputs", "inputs_path", type=click.Path(dir_okay=False), default=None, metavar="FILE.csv",
              help="Input values: a header row of input names, then one row per step.")
@click.option("--point", "points", multiple=True, metavar="NAME=VALUE",
              help="Start state NAME at VALUE instead of its initial law (repeatable).")
@click.option("--param", "params", multiple=True, metavar="NAME=VALUE",
              help="Value of a run-time parameter of SPEC (repeatable; the others keep their defaults).")
@click.option("--constraint", "constraint_items", multiple=True, metavar="NAME[:ARG=VALUE,...]",
              help="Also check this chance constraint's E[g], Var[g] and risk bounds (Cantelli; at `order: 4` also markov4, moment4, best) at these args "
              "(repeatable; constraints without args are always checked).")
@click.option("--threshold", type=PositiveFinite(), default=None,
              help="Fail when the worst |z| reaches this (default: max(5, Bonferroni bound)).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None, metavar="FILE.png",
              help="Draw mean +/- 2 sigma and variance of the outputs (needs matplotlib).")
@click.option("--compare-orders", "orders", type=Orders(), default=None, metavar="K,K,...",
              help="An approximate closure: also compile it at these orders and report (and plot) each beside "
                   "linearisation and the unscented transform against the same Monte Carlo.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None, metavar="FILE",
              help="Write every figure as JSON.")
@click.option("--module", "module_path", type=click.Path(dir_okay=False, exists=True), default=None,
              metavar="FILE.py", help="Check this generated Python module (e.g. one on disk) instead of "
              "compiling SPEC afresh; it must have SPEC's basis.")
@budget_options
@click.pass_context
def verify_command(ctx, spec_path, steps, samples, seed, inputs_path, points, params, constraint_items, threshold,
                   plot_path, orders, json_path, module_path, **budget) -> None:
    """Check SPEC's compiled moments against Monte Carlo of the original system (exit 1 on a mismatch)."""
    from .tools import verify
    from .pipeline import build_system
    from .frontend.spec import load_spec
    from .build.writer import PlannedFile

    options = _options(**budget)
    if plot_path is not None:
        from .tools.plot import INSTALL_HINT, have_matplotlib
        if not have_matplotlib():
            raise UserError(f"treeringc: error: --plot needs matplotlib, which is not installed\n"
                            f"treeringc: note: {INSTALL_HINT}")

    def action():
        spec = load_spec(spec_path, options.limits)
        _print_warnings(spec)
        try:
            scenario = verify.scenario_of(spec, steps, inputs_path, points, params)
            constraints = verify.parse_constraints(constraint_items, spec)
        except verify.OptionError as exc:
            raise click.BadParameter(str(exc), param_hint=f"'{exc.option}'") from None
        system = build_system(spec, options)
        module = verify.load_module_file(module_path, system) if module_path is not None else None
        try:
            if sys.stderr.isatty() and scenario.steps:
                with click.progressbar(length=scenario.steps, label="Monte Carlo", file=sys.stderr) as bar:
                    report = verify.run(spec, system, scenario, samples, seed, threshold, module, bar.update,
                                        constraints, orders or (), options)
            else:
                report = verify.run(spec, system, scenario, samples, seed, threshold, module,
                                    constraints=constraints, orders=orders or (), options=options)
        except verify.OptionError as exc:
            raise click.BadParameter(str(exc), param_hint=f"'{exc.option}'") from None
        click.echo(verify.format_report(report), nl=False)
        outputs = []
        if json_path is not None:
            outputs.append(PlannedFile(Path(json_path), verify.as_json(report)))
        if plot_path is not None:
            from .tools.plot import png_bytes
            outputs.append(PlannedFile(Path(plot_path), png_bytes(report)))
        write(outputs, protect=[Path(spec_path)] if spec_path != "-" else [])
        return report.passed

    if not _run(ctx, action):
        ctx.exit(verify.EXIT_MISMATCH)


@main.command("schema")
def schema_command() -> None:
    """Print the JSON Schema (draft-07) of the spec format, for editors and CI checks."""
    from .frontend.schema import schema_text

    click.echo(schema_text(), nl=False)


def run(argv: Optional[list] = None) -> int:
    handle_termination_signals()
    try:
        main.main(args=argv, prog_name="treeringc", standalone_mode=True)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
