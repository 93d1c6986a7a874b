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


def write(planned: Sequence[PlannedFile], protect: Sequence[Path] = ()) -> Tuple[Path, ...]:
    """Write every planned file that changed; returns the paths written. All or nothing per file."""
    protected = {p.resolve() for p in protect}
    for item in planned:
        if item.path.resolve() in protected:
            raise OutputError(str(item.path), "output path is the spec itself", "choose another -o")
    written = []
    for item in planned:
        if item.is_current():
            continue
        directory = item.path.parent
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(str(directory), f"cannot create output directory: {exc.strerror}") from None
        _atomic_write(item.path, item.content.encode("utf-8"))
        written.append(item.path)
    return tuple(written)


def _atomic_write(path: Path, data: bytes) -> None:
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    except OSError as exc:
        raise OutputError(str(path), f"cannot write output: {exc.strerror}") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        mode = 0o644
        try:
            mode = os.stat(path).st_mode & 0o777
        except OSError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException as exc:
        try:
            os.unlink(temporary)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(str(path), f"cannot write output: {exc.strerror}") from None
        raise
