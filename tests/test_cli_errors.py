"""The error paths of the command line: budgets, Ctrl-C, internal errors, and outputs that cannot be
written. Each leaves existing outputs exactly as they were and no temporary file behind."""
from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import BLOCKING_CLI, ROOT, wait_until_blocked
from error_catalog import GROWING, spec
from treeringc import TreeringcError, build_system, load_spec_text
from treeringc import render
from treeringc.cli import main
from treeringc.build.writer import PlannedFile, check_distinct_targets, plan, write

OLD = "old contents\n"


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A spec.yaml and an out/demo.py holding old contents, with the working directory there."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spec.yaml").write_text(spec())
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "demo.py").write_text(OLD)
    return tmp_path


def untouched(directory: Path, names=("demo.py",)) -> bool:
    return sorted(p.name for p in directory.iterdir()) == sorted(names) and all(
        (directory / name).read_text() == OLD for name in names)


def run(*args):
    return CliRunner().invoke(main, list(args))


# --- no finite closure -------------------------------------------------------------------------------------

@pytest.mark.parametrize("flags, limit", [
    (("--max-moments", "3"), "within more than 3 moments"),
    (("--max-degree", "10"), "within a moment of degree above 10"),
    (("--max-seconds", "0.3", "--max-degree", "100000", "--max-moments", "100000"), "within 0.3 seconds"),
])
def test_no_closure_stops_on_each_budget_naming_the_growing_chain(workdir, flags, limit):
    # a small bounded noise keeps the chain's coefficients inside the double range for the whole time
    # budget (with a unit normal, x^300 overflows before 0.3 s on a fast run)
    (workdir / "spec.yaml").write_text(GROWING.replace("{dist: normal, std: 1}", "{dist: uniform, low: -0.01, high: 0.01}"))
    started = time.monotonic()
    result = run("compile", "spec.yaml", "-o", "out", "--raw", *flags)   # the raw chain x -> x^2 -> x^4
    assert result.exit_code == 2, result.output
    first = result.output.splitlines()[0]
    if "--max-seconds" in flags and "did not finish" in first:
        # on a loaded machine the seconds can run out inside one moment's expansion: the same budget, met
        # earlier (the time budget also covers lifting), reported at the same position
        assert first.startswith("spec.yaml:7:11: error: expanding the update of moment ") and limit in first, first
    else:
        assert first.startswith("spec.yaml:7:11: error: no finite moment closure found " + limit), first
        assert "the degree keeps growing along x -> x^2 -> x^4" in first
    assert "note: raise the limit with --max-" in result.output
    assert "Traceback" not in result.output
    assert untouched(workdir / "out")
    if "--max-seconds" in flags:
        # the time budget is checked after each moment, and one moment of this chain takes well under 5 s
        assert time.monotonic() - started < 5


def test_no_closure_error_shows_the_requested_moment_line(workdir):
    (workdir / "spec.yaml").write_text(GROWING)
    result = run("basis", "spec.yaml", "--max-moments", "3")
    assert result.output.splitlines()[1:3] == ["    7 | moments: [x]", "      |           ^"]


def test_time_budget_holds_inside_one_huge_moment(workdir):
    """E[a^40] with a' = (a + b + c + d + e)^2 + w expands a polynomial of degree 80 in six variables: the
    budget must stop that expansion itself, not wait for it to end."""
    states = "states:\n  a: (a + b + c + d + e)^2 + w\n" + "".join(f"  {v}: {v} + w\n" for v in "bcde")
    (workdir / "spec.yaml").write_text(spec(states=states, moments="moments: [a^40]\n"))
    started = time.monotonic()
    result = run("compile", "spec.yaml", "-o", "out", "--max-seconds", "0.5")
    assert time.monotonic() - started < 10
    assert result.exit_code == 2, result.output
    assert result.output.startswith("spec.yaml:11:11: error: expanding the update of moment a^40 did not finish "
                                    "within 0.5 seconds"), result.output
    assert untouched(workdir / "out")


# --- Ctrl-C ------------------------------------------------------------------------------------------------

def test_sigint_during_a_long_completion_exits_130_with_outputs_untouched(workdir):
    # a small bounded noise keeps every coefficient of the endless chain inside the range of a double, so the
    # compile works until interrupted (a unit-variance noise overflows at x^300, which the compiler reports)
    (workdir / "spec.yaml").write_text(GROWING.replace("{dist: normal, std: 1}", "{dist: uniform, low: -0.01, high: 0.01}"))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    process = subprocess.Popen(
        [sys.executable, "-c", BLOCKING_CLI, "demo", "compile", "spec.yaml", "-o", "out", "--max-seconds", "600",
         "--max-degree", "1000000", "--max-moments", "1000000"],
        cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "ready"
        wait_until_blocked(process)  # TreeRing waits inside the completion (the chain has no end)
        assert process.poll() is None, "the completion ended before the interrupt"
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    assert "interrupted; no output was changed" in stderr
    assert "Traceback" not in stderr
    assert untouched(workdir / "out")


# --- internal errors -----------------------------------------------------------------------------------------

def _explode(*args, **kwargs):
    raise RuntimeError("a bug\nspanning lines")


def test_internal_error_is_one_line_asking_for_a_report_with_exit_3(workdir, monkeypatch):
    monkeypatch.setattr("treeringc.build.batch.build_system", _explode)
    result = run("compile", "spec.yaml", "-o", "out")
    assert result.exit_code == 3
    lines = result.output.splitlines()
    assert len(lines) == 1, result.output
    assert lines[0].startswith("treeringc: internal error (RuntimeError: a bug spanning lines); please report it")
    assert "--debug" in lines[0]
    assert untouched(workdir / "out")


def test_debug_shows_the_traceback_of_an_internal_error(workdir, monkeypatch):
    monkeypatch.setattr("treeringc.build.batch.build_system", _explode)
    result = run("--debug", "compile", "spec.yaml", "-o", "out")
    assert result.exit_code == 3
    assert "Traceback (most recent call last)" in result.output
    assert "RuntimeError: a bug" in result.output


def test_user_errors_never_show_a_traceback_even_with_debug(workdir):
    (workdir / "spec.yaml").write_text(spec(states="states:\n  x: x + z\n"))
    result = run("--debug", "compile", "spec.yaml", "-o", "out")
    assert result.exit_code == 2
    assert "Traceback" not in result.output


# --- outputs ---------------------------------------------------------------------------------------------------

def test_output_equal_to_the_spec_is_refused(workdir):
    (workdir / "demo.py").write_text(spec())  # a spec whose file name is the output's
    result = run("compile", "demo.py", "-o", "demo.py")
    assert result.exit_code == 2
    assert result.output.startswith("demo.py:1:1: error: output path is an input of this run (the spec or a template)")
    assert (workdir / "demo.py").read_text() == spec()
    (workdir / "out" / "demo.py").write_text(spec())
    result = run("compile", "out/demo.py", "-o", "out")
    assert result.exit_code == 2 and "output path is an input of this run" in result.output
    assert (workdir / "out" / "demo.py").read_text() == spec()


def test_output_directory_that_is_a_file_is_refused(workdir):
    (workdir / "taken").write_text(OLD)
    result = run("compile", "spec.yaml", "-o", "taken")
    assert result.exit_code == 2
    assert result.output.startswith("taken:1:1: error: output directory is not a directory")
    assert (workdir / "taken").read_text() == OLD


def test_output_directory_under_a_file_cannot_be_created(workdir):
    (workdir / "taken").write_text(OLD)
    result = run("compile", "spec.yaml", "-o", "taken/sub")
    assert result.exit_code == 2
    assert result.output.startswith("taken/sub:1:1: error: cannot create output directory: Not a directory")


def test_missing_output_directory_is_created(workdir):
    result = run("compile", "spec.yaml", "-o", "new/dir")
    assert result.exit_code == 0, result.output
    assert (workdir / "new" / "dir" / "demo.py").read_text().startswith('"""Exact moment propagator')


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_output_directory(workdir):
    os.chmod(workdir / "out", 0o555)
    try:
        result = run("compile", "spec.yaml", "-o", "out")
    finally:
        os.chmod(workdir / "out", 0o755)
    assert result.exit_code == 2
    assert "cannot write output: Permission denied" in result.output
    assert untouched(workdir / "out")


def test_unwritable_output_directory_simulated(workdir, monkeypatch):
    """The same as above for any user (root ignores permissions): mkstemp fails as it would."""
    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr("treeringc.build.writer.tempfile.mkstemp", refuse)
    result = run("compile", "spec.yaml", "-o", "out")
    assert result.exit_code == 2
    assert result.output.startswith("out/demo.py:1:1: error: cannot write output: Permission denied")
    assert "note: check that the output directory is writable" in result.output
    assert untouched(workdir / "out")


class _FullDisk:
    """A file object whose writes fail with ENOSPC after `allowed` successful opens."""

    def __init__(self, real_fdopen, allowed: int):
        self.real_fdopen, self.allowed = real_fdopen, allowed

    def __call__(self, fd, *args, **kwargs):
        stream = self.real_fdopen(fd, *args, **kwargs)
        if self.allowed > 0:
            self.allowed -= 1
            return stream

        class Full:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                stream.close()
                return False

            def write(self, data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        return Full()


def test_disk_full_leaves_old_output_and_no_temporary_file(workdir, monkeypatch):
    monkeypatch.setattr("treeringc.build.writer.os.fdopen", _FullDisk(os.fdopen, 0))
    result = run("compile", "spec.yaml", "-o", "out")
    assert result.exit_code == 2
    assert result.output.startswith("out/demo.py:1:1: error: cannot write output: No space left on device")
    assert untouched(workdir / "out")


def test_a_failure_on_the_second_file_leaves_the_first_untouched(workdir, monkeypatch):
    """Multi-file targets (C: .h and .c) are replaced only once every file is written out."""
    out = workdir / "out"
    (out / "demo.h").write_text(OLD)
    planned = (PlannedFile(out / "demo.py", "new python\n"), PlannedFile(out / "demo.h", "new header\n"))
    monkeypatch.setattr("treeringc.build.writer.os.fdopen", _FullDisk(os.fdopen, 1))
    with pytest.raises(TreeringcError, match="No space left on device"):
        write(planned)
    assert untouched(out, ("demo.py", "demo.h"))
    monkeypatch.undo()
    assert write(planned) == (out / "demo.py", out / "demo.h")
    assert (out / "demo.h").read_text() == "new header\n"


def test_unchanged_output_is_not_rewritten(workdir):
    files = render(build_system(load_spec_text(spec().encode(), "spec.yaml")), "python")
    planned = plan(files, "out")
    assert write(planned) == (Path("out/demo.py"),)
    before = os.stat("out/demo.py").st_mtime_ns
    assert write(planned) == ()
    assert os.stat("out/demo.py").st_mtime_ns == before


def test_two_specs_writing_the_same_file_are_refused(tmp_path):
    out = tmp_path / "out"
    a = ("a.yaml", (PlannedFile(out / "demo.py", "a\n"),))
    b = ("b.yaml", (PlannedFile(out / "Demo.py", "b\n"),))
    c = ("c.yaml", (PlannedFile(out / "other.py", "c\n"),))
    check_distinct_targets([a, c])
    with pytest.raises(TreeringcError, match="b.yaml and a.yaml would both write"):
        check_distinct_targets([a, c, b])
