"""How long the loader takes on the largest and most hostile inputs it accepts or refuses.

    PYTHONPATH=. python bench/hostile_load.py [--smoke]

Prints one line per input: its size, the outcome (loaded, or the first line of the error) and the time.
Every input is at most MAX_SPEC_BYTES (1 MiB); the loader is linear in the input size.
"""
from __future__ import annotations

import sys
import time

from treeringc import TreeringcError, load_spec_text
from treeringc.frontend.yamltree import MAX_SPEC_BYTES


def many_states(n: int) -> bytes:
    lines = ["treeringc: 1", "name: many", "states:"] + [f"  s{i}: s{i} + w" for i in range(n)]
    lines += ["disturbances:", "  w: {dist: normal, std: 1}", "moments: [s1]"]
    return ("\n".join(lines) + "\n").encode()


def long_expression(n: int) -> bytes:
    return (f"treeringc: 1\nname: longexpr\nstates:\n  x: x{' + x' * n} + w\n"
            "disturbances:\n  w: {dist: normal, std: 1}\nmoments: [x]\n").encode()


INPUTS = {
    "10k states": many_states(10_000),
    "~1 MiB of states": many_states(int(MAX_SPEC_BYTES / 21)),
    "expression at the length limit": long_expression(2490),
    "1 MiB of '['": b"a: " + b"[" * (MAX_SPEC_BYTES - 3),
    "1 MiB + 1 byte": b"#" * (MAX_SPEC_BYTES + 1),
    "alias bomb (refused at the first anchor)": b"a: &a [x, x]\nb: &b [*a, *a]\nc: [*b, *b]\n" * 1000,
    "10^5 duplicate keys": b"treeringc: 1\n" + b"name: x\n" * 100_000,
}

if __name__ == "__main__":
    # --smoke: only the small inputs, to check that the script runs (tests/test_bench_smoke.py)
    chosen = {k: v for k, v in INPUTS.items() if len(v) < 50_000} if "--smoke" in sys.argv[1:] else INPUTS
    for title, data in chosen.items():
        started = time.perf_counter()
        try:
            spec = load_spec_text(data, "bench.yaml")
            outcome = f"loaded ({len(spec.states)} states)"
        except TreeringcError as exc:
            outcome = exc.format().splitlines()[0][:90]
        elapsed = time.perf_counter() - started
        print(f"{title:42s} {len(data):>9d} bytes  {elapsed:7.3f} s  {outcome}")
