"""The writer's all-or-nothing promise, driven directly: failures while staging, Ctrl-C during the renames."""
from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from treeringc.build import writer
from treeringc.errors import OutputError
from treeringc.build.writer import InterruptedAfterCommit, PlannedFile, write


def files_below(directory: Path):
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def test_a_failure_while_staging_changes_nothing_and_leaves_no_temporaries(tmp_path):
    (tmp_path / "a.py").write_text("old a\n")
    (tmp_path / "blocker").write_text("a file where a directory would have to be\n")
    before = files_below(tmp_path)
    planned = [PlannedFile(tmp_path / "a.py", "new a\n"), PlannedFile(tmp_path / "blocker" / "b.py", "new b\n")]
    with pytest.raises(OutputError, match="cannot create output directory|output directory is not a directory"):
        write(planned)
    assert files_below(tmp_path) == before


def test_ctrl_c_during_the_renames_is_held_until_all_are_done(tmp_path, monkeypatch):
    real_replace = os.replace
    calls = []

    def replace_and_interrupt(source, target):
        if not calls:
            os.kill(os.getpid(), signal.SIGINT)   # arrives between the first and second rename
        calls.append(target)
        real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", replace_and_interrupt)
    planned = [PlannedFile(tmp_path / f"{name}.c", f"new {name}\n") for name in ("a", "b", "c")]
    with pytest.raises(InterruptedAfterCommit):
        write(planned)
    assert files_below(tmp_path) == {f"{n}.c": f"new {n}\n".encode() for n in ("a", "b", "c")}
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_only_changed_files_are_written(tmp_path):
    (tmp_path / "same.py").write_text("same\n")
    os.utime(tmp_path / "same.py", (1_000_000, 1_000_000))
    written = write([PlannedFile(tmp_path / "same.py", "same\n"), PlannedFile(tmp_path / "new.py", "new\n")])
    assert written == (tmp_path / "new.py",)
    assert (tmp_path / "same.py").stat().st_mtime == 1_000_000


def test_a_directory_in_the_way_is_refused_before_anything_is_renamed(tmp_path):
    (tmp_path / "a.py").write_text("old a\n")
    (tmp_path / "b.py").mkdir()
    before = files_below(tmp_path)
    with pytest.raises(OutputError, match="is a directory"):
        write([PlannedFile(tmp_path / "a.py", "new a\n"), PlannedFile(tmp_path / "b.py", "new b\n")])
    assert files_below(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ["a.py", "b.py"]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_while_staging_leaves_no_temporary_file(tmp_path, monkeypatch, signum):
    from treeringc.errors import Terminated, handle_termination_signals

    previous = signal.getsignal(signum)
    signal.signal(signum, signal.SIG_DFL)
    handle_termination_signals()
    real_fsync = os.fsync
    calls = []

    def fsync_and_terminate(fd):
        calls.append(fd)
        if len(calls) == 2:
            os.kill(os.getpid(), signum)    # while the second temporary file is being written
        real_fsync(fd)

    monkeypatch.setattr(writer.os, "fsync", fsync_and_terminate)
    try:
        with pytest.raises(Terminated):
            write([PlannedFile(tmp_path / f"{name}.c", f"new {name}\n") for name in ("a", "b", "c")])
    finally:
        signal.signal(signum, previous)
    assert files_below(tmp_path) == {}


def test_sigterm_during_the_renames_is_held_until_all_are_done(tmp_path, monkeypatch):
    real_replace = os.replace
    calls = []

    def replace_and_terminate(source, target):
        if not calls:
            os.kill(os.getpid(), signal.SIGTERM)
        calls.append(target)
        real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", replace_and_terminate)
    with pytest.raises(InterruptedAfterCommit) as info:
        write([PlannedFile(tmp_path / f"{name}.c", f"new {name}\n") for name in ("a", "b")])
    assert info.value.signum == signal.SIGTERM
    assert files_below(tmp_path) == {f"{n}.c": f"new {n}\n".encode() for n in ("a", "b")}
