"""Stage 9: writing files. Atomic (temporary file in the target directory, then rename) and quiet (a file
whose content would not change is not touched, so its mtime stays and Make rebuilds nothing)."""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence, Tuple

from .errors import OutputError
from .render import GeneratedFile


@dataclass(frozen=True)
class PlannedFile:
    path: Path
    content: str

    def is_current(self) -> bool:
        try:
            return self.path.read_bytes() == self.content.encode("utf-8")
        except OSError:
            return False


def plan(files: Sequence[GeneratedFile], output: str) -> Tuple[PlannedFile, ...]:
    """Where each file goes: `output` is a directory, or a file path when there is a single .py/.hpp file."""
    target = Path(output)
    single_file = len(files) == 1 and target.suffix == Path(files[0].name).suffix and not target.is_dir()
    if single_file:
        return (PlannedFile(target, files[0].content),)
    return tuple(PlannedFile(target / f.name, f.content) for f in files)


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
    """Write every planned file that changed; returns the paths written.

    Every changed file is first written in full to a temporary file next to its target; only when all of
    them are on disk are they renamed into place, so a failure (disk full, permissions, Ctrl-C) leaves every
    existing output as it was and no temporary file behind."""
    protected = {p.resolve() for p in protect}
    for item in planned:
        if item.path.resolve() in protected:
            raise OutputError(str(item.path), "output path is the spec itself", "choose another -o")
    changed = [item for item in planned if not item.is_current()]
    staged = []
    try:
        for item in changed:
            _ensure_directory(item.path.parent)
            staged.append((_stage(item.path, item.content.encode("utf-8")), item.path))
        while staged:
            temporary, path = staged[0]
            try:
                os.replace(temporary, path)
            except OSError as exc:
                raise OutputError(str(path), f"cannot write output: {exc.strerror}") from None
            staged.pop(0)
    finally:
        for temporary, _ in staged:
            _remove(temporary)
    return tuple(item.path for item in changed)


def _ensure_directory(directory: Path) -> None:
    if directory.is_dir():
        return
    if directory.exists() or directory.is_symlink():
        raise OutputError(str(directory), "output directory is not a directory",
                          "-o names a directory (or, for a single-file target, a file with its suffix)")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(directory), f"cannot create output directory: {exc.strerror}") from None


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _stage(path: Path, data: bytes) -> str:
    """Write `data` to a new temporary file beside `path` (same permissions as `path`); returns its name."""
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    except OSError as exc:
        raise OutputError(str(path), f"cannot write output: {exc.strerror}",
                          "check that the output directory is writable") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        try:
            mode = os.stat(path).st_mode & 0o777
        except OSError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(temporary, mode)
    except BaseException as exc:
        _remove(temporary)
        if isinstance(exc, OSError):
            raise OutputError(str(path), f"cannot write output: {exc.strerror}") from None
        raise
    return temporary
