"""Error types shared by every stage.

User errors carry a source location and print GNU style (`FILE:LINE:COL: error: message`); the CLI maps
them to exit code 2. Anything else escaping the pipeline is an internal error (exit code 3).
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Dict, Iterable, List, Optional, Sequence

from ._interrupt import EXIT_INTERRUPTED, INTERRUPTED_MESSAGE  # noqa: F401 - re-exported

EXIT_OK = 0
EXIT_OUT_OF_DATE = 1
EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (make -j, ninja, CI time-outs, a closed terminal): handled like Ctrl-C, so that the
    same clean-up runs; the exit code is 128 + the signal number, as a shell reports a signal."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def message(self) -> str:
        import signal

        return f"treeringc: terminated by {signal.Signals(self.signum).name}; no output was changed"


def raise_terminated(signum, frame):
    raise Terminated(signum)


def handle_termination_signals() -> None:
    """Turn SIGTERM and SIGHUP into `Terminated` (the main thread only, where handlers can be installed)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    for name in ("SIGTERM", "SIGHUP"):
        number = getattr(signal, name, None)
        if number is not None and signal.getsignal(number) in (signal.SIG_DFL, None):
            signal.signal(number, raise_terminated)


@dataclass(frozen=True)
class Location:
    """A 1-based position in a spec file."""

    file: str
    line: int = 1
    col: int = 1

    def shifted(self, columns: int) -> "Location":
        return Location(self.file, self.line, self.col + columns)

    def __str__(self) -> str:
        # a file name is user text too: an escape sequence in it must not reach the terminal
        return f"{printable(self.file)}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Diagnostic:
    location: Location
    message: str
    hint: Optional[str] = None
    severity: str = "error"

    def format(self, source_lines: Optional[Sequence[str]] = None) -> str:
        """GNU style first line; with the file's lines, the offending line and a caret under the column."""
        text = f"{self.location}: {self.severity}: {printable(self.message)}"
        if source_lines is not None and 1 <= self.location.line <= len(source_lines):
            text += "\n" + excerpt(source_lines[self.location.line - 1], self.location.line, self.location.col)
        if self.hint:
            text += f"\n{self.location}: note: {printable(self.hint)}"
        return text


_EXCERPT_WIDTH = 100


def printable(text: str) -> str:
    """User text is echoed to a terminal: escape control, bidi and separator characters."""
    return "".join(ch if ch.isprintable() or ch == " " else f"\\u{ord(ch):04x}" for ch in text)


def excerpt(line: str, number: int, col: int) -> str:
    """`  12 | text` and `     |    ^`, cut to a window around the column; tabs count as one column."""
    line = "".join(ch if ch.isprintable() else " " for ch in line.rstrip("\r\n"))
    start = max(0, col - 1 - _EXCERPT_WIDTH // 2) if len(line) > _EXCERPT_WIDTH else 0
    shown = line[start:start + _EXCERPT_WIDTH]
    prefix = "..." if start else ""
    suffix = "..." if start + _EXCERPT_WIDTH < len(line) else ""
    gutter = f"{number:5d} | "
    caret = " " * (len(prefix) + max(0, col - 1 - start)) + "^"
    return f"{gutter}{prefix}{shown}{suffix}\n{' ' * (len(gutter) - 2)}| {caret}"


class TreeringcError(Exception):
    """Base class of every error caused by the user's input (spec, options, output paths)."""

    def __init__(self, diagnostics: Sequence[Diagnostic]):
        self.diagnostics = tuple(diagnostics)
        self.sources: Dict[str, List[str]] = {}
        super().__init__(self.format())

    def attach_source(self, filename: str, text: str) -> None:
        """Remember a file's text so that `format` can show the offending lines."""
        # lines as YAML 1.2 counts them: U+2028 and U+0085 do not break lines (yamltree.source_lines)
        self.sources[filename] = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")

    def format(self) -> str:
        return "\n".join(d.format(self.sources.get(d.location.file)) for d in self.diagnostics)


class SpecError(TreeringcError):
    """One error at one location of a spec."""

    def __init__(self, location: Location, message: str, hint: Optional[str] = None):
        self.location = location
        self.message = message
        self.hint = hint
        super().__init__([Diagnostic(location, message, hint)])


class NoClosureError(SpecError):
    """TreeRing hit its moment or time budget: the system has no finite moment closure (or a large one)."""


class CentralUnavailable(SpecError):
    """Central coordinates cannot express this spec. Asked for (`central: true`, --central), an error; by
    default the pipeline compiles the spec in raw moments instead and says why in a note (`as_note`)."""

    def as_note(self) -> str:
        return (f"{self.location}: note: compiled in raw moments: {self.message} (`central: false` or --raw "
                "chooses raw moments and silences this note)")


class OutputError(TreeringcError):
    """An output could not be written; nothing was changed."""

    def __init__(self, path: str, message: str, hint: Optional[str] = None):
        super().__init__([Diagnostic(Location(path, 1, 1), message, hint)])


def collect(errors: Iterable[SpecError]) -> None:
    """Raise all collected errors together, so that one run reports every problem it found."""
    diagnostics = [d for e in errors for d in e.diagnostics]
    if diagnostics:
        raise TreeringcError(diagnostics)


def did_you_mean(word: str, choices: Iterable[str]) -> Optional[str]:
    match = difflib.get_close_matches(word, sorted(choices), n=1, cutoff=0.6)
    return f"did you mean '{match[0]}'?" if match else None
