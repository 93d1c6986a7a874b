"""The monotonic clock every C timing program of bench/ starts with: the POSIX feature macro (which must come
before any header), <time.h> and `now()`, seconds as a double. A driver is `clock_head() + its own text`, or
`clock_head(for_format=True) + ...` when the driver is then filled by str.format (its braces doubled)."""
from __future__ import annotations

CLOCK_HEAD = """#define _POSIX_C_SOURCE 199309L
#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

"""


def clock_head(for_format: bool = False) -> str:
    """The head; with `for_format`, as the start of a str.format template."""
    return CLOCK_HEAD.replace("{", "{{").replace("}", "}}") if for_format else CLOCK_HEAD
