"""The console script. Kept apart from cli.py so that a Ctrl-C (or SIGTERM, SIGHUP) in the second of
imports (SymPy, NumPy) still ends with the promised message and exit code instead of a traceback.

Importing this module (which only the console script does) installs handlers that end the process at
once: until `main` runs nothing has been read or written, not even by pip's wrapper, which imports this
module and then does some work of its own before calling `main`. `main` then hands over to the handling
the rest of treeringc uses (KeyboardInterrupt, errors.Terminated), whose clean-up removes temporary files.
"""
import signal
import sys

from ._interrupt import EXIT_INTERRUPTED, INTERRUPTED_MESSAGE

_EARLY = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


def _end_early(signum, frame):
    if signum == signal.SIGINT:
        sys.stderr.write(INTERRUPTED_MESSAGE + "\n")
        sys.exit(EXIT_INTERRUPTED)
    sys.stderr.write(f"treeringc: terminated by {signal.Signals(signum).name}; no output was changed\n")
    sys.exit(128 + signum)


def _install_early_handlers() -> None:
    for number in _EARLY:
        if signal.getsignal(number) is not signal.SIG_IGN:   # keep what a parent chose to ignore
            signal.signal(number, _end_early)


_install_early_handlers()


def main() -> None:
    try:
        for number in _EARLY:
            if signal.getsignal(number) is _end_early:
                signal.signal(number, signal.default_int_handler if number == signal.SIGINT else signal.SIG_DFL)
        from .errors import handle_termination_signals

        handle_termination_signals()
        from .cli import run
    except KeyboardInterrupt as exc:   # Ctrl-C, or errors.Terminated (SIGTERM, SIGHUP)
        sys.stderr.write(getattr(exc, "message", INTERRUPTED_MESSAGE) + "\n")
        sys.exit(getattr(exc, "exit_code", EXIT_INTERRUPTED))
    sys.exit(run())


if __name__ == "__main__":  # pragma: no cover
    main()
