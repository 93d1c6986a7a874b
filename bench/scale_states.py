"""How compile time grows with the number of states, and with wide laws and high angle multiples.

    PYTHONPATH=. python bench/scale_states.py [--quick | --smoke]

Part 1 builds the moment system (lift, dependence, TreeRing, IR) for N independent and N chained linear
states (x_i: 0.5*x_i [+ 0.1*x_{i-1}] + w) and prints seconds per N and the ratio t(N) / t(N/2): about 2 is
linear, 4 quadratic. The baseline is the smallest N of the same run. Part 2 times the cases that used to escape
every budget (cos(16*theta) took 13 s and cos(64*theta) never finished; uniform on [0, 1e5] took 29 s).
Part 3 loads chains of N constants c_i: c_{i-1}/2 + 1/3 (30000 took over 300 s).
"""
from __future__ import annotations

import sys
import time

from treeringc import NoClosureError, build_system, load_spec_text
from treeringc.options import Options

RAW = Options(central=False)     # the README's figures of this script are of raw moments


def many_states(n: int, chained: bool) -> bytes:
    lines = [f"  x{i}: 0.5*x{i}{f' + 0.1*x{i - 1}' if chained and i else ''} + w" for i in range(n)]
    return ("treeringc: 1\nname: many\nstates:\n" + "\n".join(lines) + "\ndisturbances:\n"
            "  w: {dist: normal, std: 1}\nmoments: [" + ", ".join(f"x{i}" for i in range(n)) + "]\n").encode()


def timed(data: bytes) -> float:
    started = time.perf_counter()
    try:
        build_system(load_spec_text(data, "bench.yaml"), RAW)
    except NoClosureError as exc:
        print("   ", str(exc).splitlines()[0][:110])
    return time.perf_counter() - started


def angle_multiple(k: int) -> bytes:
    return (f"treeringc: 1\nname: multiple\nstates:\n  theta: theta + w\n  x: x + cos({k}*theta)\n"
            "disturbances:\n  w: {dist: normal, std: 0.1}\ninitial:\n  theta: 0\n  x: 0\nmoments: [x]\n").encode()


def wide_uniform(high: str) -> bytes:
    return (f"treeringc: 1\nname: wide\nstates:\n  x: cos(w)\ndisturbances:\n"
            f"  w: {{dist: uniform, low: 0, high: {high}}}\nmoments: [x]\n").encode()


def chained_constants(n: int) -> bytes:
    lines = "".join(f"  c{i}: c{i - 1}/2 + 1/3\n" for i in range(1, n))
    return ("treeringc: 1\nname: chain\nconstants:\n  c0: 1\n" + lines + "states:\n  x: c1*x + w\n"
            "disturbances:\n  w: {dist: normal, std: 1}\nmoments: [x]\n").encode()


if __name__ == "__main__":
    # --smoke: tiny sizes, only to check that the script runs (tests/test_bench_smoke.py)
    smoke = "--smoke" in sys.argv
    sizes = (8, 16) if smoke else (125, 250, 500) if "--quick" in sys.argv else (125, 250, 500, 1000, 2000)
    for chained in (False, True):
        print(f"{'chained' if chained else 'independent'} states: N, seconds, ratio to N/2")
        previous = None
        for n in sizes:
            seconds = timed(many_states(n, chained))
            ratio = f"{seconds / previous:.2f}" if previous else "-"
            print(f"  {n:5d}  {seconds:7.2f}  {ratio}")
            previous = seconds
    print("angle multiples (x: x + cos(k*theta), moments [x]): k, seconds")
    for k in (4,) if smoke else (16, 32, 64):
        print(f"  {k:5d}  {timed(angle_multiple(k)):7.2f}")
    print("wide uniform laws (x: cos(w), w uniform on [0, high]): high, seconds")
    for high in ("150",) if smoke else ("150", "1e5", "1e300"):
        print(f"  {high:>5}  {timed(wide_uniform(high)):7.2f}")
    print("chained constants (loading only): N, seconds, ratio to N/2")
    previous = None
    for n in (100, 200) if smoke else (7500, 15000, 30000):
        started = time.perf_counter()
        load_spec_text(chained_constants(n), "bench.yaml")
        seconds = time.perf_counter() - started
        print(f"  {n:5d}  {seconds:7.2f}  {f'{seconds / previous:.2f}' if previous else '-'}")
        previous = seconds
