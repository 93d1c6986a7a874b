"""Stage 9: writing files. Atomic and quiet, so treeringc behaves inside Make, CMake and CI:

- every changed file is first written completely to a temporary file in its target directory, and only when
  all of them are ready are they renamed into place (`os.replace`, atomic on POSIX and Windows); a failure or
  Ctrl-C before that point removes the temporaries and leaves every existing output as it was;
- Ctrl-C during the renames themselves is held back until they are done, so a run never leaves a mixture of
  old and new outputs;
- a file whose bytes would not change is not touched at all (its mtime stays, so nothing is rebuilt).
"""
from __future__ import annotations

import os
import signal
import tempfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple, Union

from ..backends import tables_file
from ..errors import OutputError

if TYPE_CHECKING:
    from ..backends.stamps import GeneratedFile


@dataclass(frozen=True)
class PlannedFile:
    path: Path
    content: Union[str, bytes]     # text (generated code, JSON) or bytes (a PNG)

    @property
    def data(self) -> bytes:
        # surrogateescape: a depfile names paths as the bytes they are, UTF-8 or not (generated code is
        # always plain UTF-8, see treeringc/escape.py)
        return self.content.encode("utf-8", "surrogateescape") if isinstance(self.content, str) else self.content

    def existing(self) -> Optional[bytes]:
        """The bytes on disk now, or None when there is no readable file."""
        try:
            return self.path.read_bytes()
        except OSError:
            return None

    def is_current(self) -> bool:
        return self.existing() == self.data


class InterruptedAfterCommit(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM, SIGHUP) arrived while outputs were being renamed into place; they were all renamed
    first. `signum` is the signal that arrived."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signum)
        self.signum = signum


def target_paths(names: Sequence[str], output: str) -> Tuple[Path, ...]:
    """Where files called `names` go: `output` is a directory, or a file path when there is a single
    .py/.hpp file (its tables file, backends/tables_file.py, then goes beside it under its own name, the
    name the module reads)."""
    target = Path(output)
    code = [name for name in names if not name.endswith(tables_file.SUFFIX)]
    if len(code) == 1 and target.suffix == Path(code[0]).suffix and not target.is_dir():
        return tuple(target if name == code[0] else target.parent / name for name in names)
    return tuple(target / name for name in names)


def plan(files: Sequence[GeneratedFile], output: str) -> Tuple[PlannedFile, ...]:
    paths = target_paths([f.name for f in files], output)
    return tuple(PlannedFile(path, f.content) for path, f in zip(paths, files))


def check_plan(planned: Sequence[PlannedFile], protect: Sequence[Path] = ()) -> None:
    """Refuse plans that would overwrite an input or write one path twice, before anything is written."""
    protected = {os.path.realpath(p) for p in protect}
    seen = {}
    for item in planned:
        real = os.path.realpath(item.path)
        if real in protected:
            raise OutputError(str(item.path), "output path is an input of this run (the spec or a template)",
                              "choose another -o")
        if os.path.isdir(real):
            raise OutputError(str(item.path), "output path is a directory", "remove it or choose another -o")
        if real in seen:
            raise OutputError(str(item.path), "two outputs of this run would be written to this path",
                              "give the specs different names, or compile them into different directories")
        seen[real] = item


def check_distinct_targets(plans: Sequence[Tuple[str, Sequence[PlannedFile]]]) -> None:
    """Several specs compiled into one directory must not write the same file (two specs with the same
    `name`, or names equal but for case on a case-insensitive file system); `plans` pairs each spec path
    with its planned files."""
    owner = {}
    for spec_path, planned in plans:
        for item in planned:
            key = str(item.path.resolve()).lower()
            if key in owner and owner[key] != spec_path:
                raise OutputError(spec_path, f"{spec_path} and {owner[key]} would both write {item.path}",
                                  "give the specs different `name`s or compile them into different directories")
            owner[key] = spec_path


def write(planned: Sequence[PlannedFile], protect: Sequence[Path] = ()) -> Tuple[Path, ...]:
    """Write every planned file whose content changed, all or nothing; returns the paths written."""
    check_plan(planned, protect)
    changed = [item for item in planned if not item.is_current()]
    staged: List[Tuple[str, str]] = []   # (temporary, final) pairs, final with symlinks resolved
    try:
        for item in changed:
            final = os.path.realpath(item.path)   # write through a symlink, do not replace it
            staged.append((_stage(item.path, final, item.data), final))
    except BaseException:
        for temporary, _ in staged:
            _remove(temporary)
        raise
    with _sigint_deferred() as interrupted:
        done = 0
        try:
            for temporary, final in staged:
                os.replace(temporary, final)
                done += 1
        except OSError as exc:
            for temporary, _ in staged[done:]:
                _remove(temporary)
            raise OutputError(staged[done][1], f"cannot write output: {exc.strerror}") from None
    if interrupted:
        raise InterruptedAfterCommit(interrupted[0])
    return tuple(item.path for item in changed)


def _stage(shown: Path, final: str, data: bytes) -> str:
    """Write `data` to a new temporary file beside `final` (same file system, so the rename is atomic)."""
    directory = os.path.dirname(final) or "."
    if os.path.lexists(directory) and not os.path.isdir(directory):
        raise OutputError(str(shown.parent), "output directory is not a directory",
                          "-o names a directory (or, for a single-file target, a file with its suffix)")
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(shown.parent), f"cannot create output directory: {exc.strerror}") from None
    try:
        handle, temporary = tempfile.mkstemp(prefix=_temporary_prefix(final, directory), suffix=".tmp", dir=directory)
    except OSError as exc:
        raise OutputError(str(shown), f"cannot write output: {exc.strerror}",
                          "check that the output directory is writable") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, _mode_for(final))
    except BaseException as exc:
        _remove(temporary)
        if isinstance(exc, OSError):
            raise OutputError(str(shown), f"cannot write output: {exc.strerror}") from None
        raise
    return temporary


# mkstemp adds 8 random characters between the prefix and the suffix ".tmp"
_TEMPORARY_EXTRA = 8 + len(".tmp")


def _temporary_prefix(final: str, directory: str) -> str:
    """`.NAME.`, with NAME cut (at a character boundary) so that the temporary name is no longer than the file
    system allows: an output name of 244 to 255 bytes is legal, `.NAME.XXXXXXXX.tmp` would not be."""
    try:
        limit = os.pathconf(directory, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        limit = 255
    room = limit - _TEMPORARY_EXTRA - 2
    name = os.path.basename(final)
    while len(os.fsencode(name)) > room:
        name = name[:-1]
    return f".{name}."


def _mode_for(path: str) -> int:
    """Keep the permissions of the file being replaced; a new file gets the usual 0o666 minus umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


# The signals held back while outputs are renamed into place: Ctrl-C, and what build tools and terminals send.
DEFERRED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextmanager
def _sigint_deferred():
    """Hold SIGINT, SIGTERM and SIGHUP back for the block; yields a list of those that arrived."""
    received: List[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    previous = {number: signal.signal(number, lambda signum, frame: received.append(signum))
                for number in DEFERRED_SIGNALS}
    try:
        yield received
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler if handler is not None else signal.SIG_DFL)
