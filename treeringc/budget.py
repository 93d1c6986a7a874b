"""The compile's time budget (--max-seconds) and the phase it is in.

Takes: a deadline, set once by the pipeline when a compile starts (`running`), and the spec's location once the
spec is read (`locate`). Gives: `check(what)`, a cheap test that every long loop of every phase calls (lifting,
the laws' moments, the constraint terms, TreeRing, the SDE exponential, the initial-moment tables, rendering),
which raises `BudgetExceeded` once the deadline has passed; and `phase(label)`, which tells a progress display
(cli.py's, through `running(..., display=...)`) what the compile is doing.

The deadline lives in a context variable rather than in every function's arguments: the loops that must watch
it sit deep inside pure functions (a law's moment, a trigonometric expansion) whose results do not depend on it.
Without a running compile (a library call of a phase on its own) `check` does nothing.
"""
from __future__ import annotations

import contextlib
import contextvars
import time
from dataclasses import dataclass
from typing import Iterable, Iterator, Optional, TypeVar

from .errors import Location, NoClosureError

T = TypeVar("T")
BUDGET_HINT = "raise the limit with --max-seconds"


class BudgetExceeded(NoClosureError):
    """The compile ran out of its --max-seconds: said as the budget's stop, never as "no closure"."""


@dataclass
class _Run:
    started: float
    seconds: float
    location: Optional[Location]
    display: object            # None, or an object with phase(label) and tick() (progress.CompletionProgress)

    @property
    def deadline(self) -> float:
        return self.started + self.seconds


_CURRENT: contextvars.ContextVar[Optional[_Run]] = contextvars.ContextVar("treeringc_budget", default=None)


@contextlib.contextmanager
def running(seconds: float, progress: object = None) -> Iterator[None]:
    """Start the clock of one compile. Nested (build_system inside compile_spec), the outer clock holds.
    `progress`: the compile's progress callback; one that can also show phases (phase(label), tick()) is
    told each phase and ticked at each check."""
    if _CURRENT.get() is not None:
        yield
        return
    display = progress if hasattr(progress, "phase") and hasattr(progress, "tick") else None
    token = _CURRENT.set(_Run(time.monotonic(), seconds, None, display))
    try:
        yield
    finally:
        _CURRENT.reset(token)


def started() -> Optional[float]:
    """time.monotonic() at the running compile's start, or None without one."""
    run = _CURRENT.get()
    return None if run is None else run.started


def locate(location: Location) -> None:
    """Where a budget stop that names no location of its own points (the spec's file, then its top)."""
    run = _CURRENT.get()
    if run is not None:
        run.location = location


def phase(label: str) -> None:
    """The compile enters a phase: checked against the clock, and shown by a progress display."""
    run = _CURRENT.get()
    if run is None:
        return
    if run.display is not None:
        run.display.phase(label)
    check(label)


def check(what: str, location: Optional[Location] = None) -> None:
    """Raise BudgetExceeded once the running compile's deadline has passed; `what` says what it was doing
    ("expanding cos(64*theta)"), `location` where in the spec (default: the spec's top)."""
    run = _CURRENT.get()
    if run is None:
        return
    if run.display is not None:
        run.display.tick()
    if time.monotonic() > run.deadline:
        raise BudgetExceeded(location or run.location or Location("<spec>"),
                             f"the compile did not finish within the time budget ({run.seconds:g} s, "
                             f"--max-seconds): stopped while {what}", BUDGET_HINT)


def watched(items: Iterable[T], what: str) -> Iterator[T]:
    """`items`, with a check of the budget before each (a table of a large spec takes seconds)."""
    for item in items:
        check(what)
        yield item
