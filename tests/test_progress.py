"""The completion progress line: drawn only on a terminal, throttled, cleared before anything else prints."""
from __future__ import annotations

import io

from click.testing import CliRunner

from treeringc.cli import main
from treeringc.progress import CLEAR_LINE, CompletionProgress, completion_progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_no_callback_without_a_terminal():
    with completion_progress(io.StringIO()) as progress:
        assert progress is None


def test_line_waits_for_the_delay_then_throttles_and_clears():
    stream, clock = Terminal(), Clock()
    progress = CompletionProgress(stream, clock, delay=0.5, refresh=0.1)
    progress(1, 10)
    assert stream.getvalue() == ""                     # quick runs show nothing
    clock.now += 0.6
    progress(4, 30)
    assert stream.getvalue() == (f"{CLEAR_LINE}treeringc: completing the basis: 30 moments found, "
                                 "4 expanded, 26 in the frontier")
    clock.now += 0.05
    progress(5, 31)                                    # within the refresh interval: not redrawn
    assert "31 moments" not in stream.getvalue()
    clock.now += 0.1
    progress(6, 33)
    assert stream.getvalue().endswith("33 moments found, 6 expanded, 27 in the frontier")
    progress.clear()
    assert stream.getvalue().endswith(CLEAR_LINE)


def test_clear_is_silent_when_nothing_was_drawn():
    stream = Terminal()
    CompletionProgress(stream, Clock()).clear()
    assert stream.getvalue() == ""


def test_context_clears_the_line_when_completion_fails():
    stream = Terminal()
    try:
        with completion_progress(stream) as progress:
            progress.next_draw = 0.0                       # draw at once
            progress(2, 7)
            raise RuntimeError("budget exhausted")
    except RuntimeError:
        pass
    assert stream.getvalue().endswith(CLEAR_LINE)


def test_cli_stderr_stays_empty_off_a_terminal(tmp_path):
    from pathlib import Path

    spec = Path(__file__).resolve().parent.parent / "specs" / "dubins.yaml"
    result = CliRunner().invoke(main, ["basis", str(spec)])
    assert result.exit_code == 0
    assert result.stderr == ""
    assert result.stdout.startswith("dubins: 22 moments (reduced form, central coordinates)")
