"""A one-line progress display for long TreeRing completions, on stderr, only when stderr is a terminal.

`complete` reports (position, basis_size) after each moment it expands: `position` moments are done and
`basis_size - position` wait in the frontier. Redirected or piped stderr never sees this line, so logs and
error output stay exactly as they are without a terminal.
"""
from __future__ import annotations

import contextlib
import sys
import time
from typing import Callable, Iterator, Optional, TextIO

# Quick runs show nothing; after that the line is redrawn at most this often.
DELAY_SECONDS = 0.5
REFRESH_SECONDS = 0.1
CLEAR_LINE = "\r\x1b[K"


class CompletionProgress:
    """Callable given to `complete(..., progress=...)`; `clear()` removes the line once it was drawn."""

    def __init__(self, stream: TextIO, clock: Callable[[], float] = time.monotonic,
                 delay: float = DELAY_SECONDS, refresh: float = REFRESH_SECONDS):
        self.stream = stream
        self.clock = clock
        self.refresh = refresh
        self.next_draw = clock() + delay
        self.drawn = False

    def __call__(self, position: int, basis_size: int) -> None:
        now = self.clock()
        if now < self.next_draw:
            return
        self.next_draw = now + self.refresh
        self.stream.write(f"{CLEAR_LINE}treeringc: completing the basis: {basis_size} moments found, "
                          f"{position} expanded, {basis_size - position} in the frontier")
        self.stream.flush()
        self.drawn = True

    def clear(self) -> None:
        if self.drawn:
            self.stream.write(CLEAR_LINE)
            self.stream.flush()
            self.drawn = False


@contextlib.contextmanager
def completion_progress(stream: Optional[TextIO] = None) -> Iterator[Optional[CompletionProgress]]:
    """Yield a progress callback when `stream` (default stderr) is a terminal, else None; the line is
    cleared on the way out, also on errors, so messages printed afterwards start on a clean line."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if not (isatty and isatty()):
        yield None
        return
    progress = CompletionProgress(stream)
    try:
        yield progress
    finally:
        progress.clear()
