"""The console script. Kept apart from cli.py so that a Ctrl-C (or SIGTERM) during the second of imports
(SymPy, NumPy) still ends with the promised message and exit code instead of a traceback."""
from __future__ import annotations

import sys


def main() -> None:
    from .errors import EXIT_INTERRUPTED, INTERRUPTED_MESSAGE, Terminated, handle_termination_signals

    try:
        handle_termination_signals()
        from .cli import run
    except Terminated as exc:
        sys.stderr.write(exc.message + "\n")
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        sys.stderr.write(INTERRUPTED_MESSAGE + "\n")
        sys.exit(EXIT_INTERRUPTED)
    sys.exit(run())


if __name__ == "__main__":  # pragma: no cover
    main()
