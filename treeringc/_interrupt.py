"""The interrupt message and exit code, in a module that imports nothing (the console script needs them
before anything else is loaded)."""
INTERRUPTED_MESSAGE = "treeringc: interrupted; no output was changed"
EXIT_INTERRUPTED = 130
