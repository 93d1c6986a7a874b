"""A one-line progress display for long compiles, on stderr, only when stderr is a terminal.

Every phase is shown: the pipeline names each one as it starts (`phase(label)`: reading, lifting, the laws'
moments, TreeRing, the exponential, the IR's tables, rendering; cli.py adds writing), through the time budget
(treeringc/budget.py), whose checks in every long loop `tick()` the line. Within TreeRing `complete` reports
(position, basis_size) after each moment it expands: `position` moments are done and `basis_size - position`
wait in the frontier. Redirected or piped stderr never sees this line, so logs and error output stay exactly
as they are without a terminal.
"""
from __future__ import annotations

import contextlib
import sys
import time
from typing import Callable, Iterator, Optional, TextIO, Tuple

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
        self.label = "compiling"
        self.phase_started = clock()
        self.counts: Optional[Tuple[int, int]] = None   # TreeRing's (position, basis_size), in its phase

    def __call__(self, position: int, basis_size: int) -> None:
        self.counts = (position, basis_size)
        self.tick()

    def phase(self, label: str) -> None:
        """A new phase begins: the line names it (and how long it has run) from the next draw on."""
        self.label, self.phase_started, self.counts = label, self.clock(), None
        self.tick()

    def tick(self) -> None:
        """Redraw the line if it is due (called often: each check of the time budget)."""
        now = self.clock()
        if now < self.next_draw:
            return
        self.next_draw = now + self.refresh
        if self.counts is not None:
            position, basis_size = self.counts
            text = (f"completing the basis: {basis_size} moments found, {position} expanded, "
                    f"{basis_size - position} in the frontier")
        else:
            text = f"{self.label} ({now - self.phase_started:.0f} s)"
        self.stream.write(f"{CLEAR_LINE}treeringc: {text}")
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
