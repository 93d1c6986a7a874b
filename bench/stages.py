"""Time the compiler's stages on one spec (used by bench_compile.py; also runnable alone)."""
from __future__ import annotations

import sys
import time

from treeringc.algebra.central import central_shape
from treeringc.algebra.dependence import infer_dependence
from treeringc.ir import build_ir
from treeringc.algebra.lift import lift
from treeringc.laws.moment_values import centred_moments, disturbance_moments
from treeringc.backends.render import render
from treeringc.frontend.spec import load_spec
from treeringc.algebra.treering import complete
from treeringc.options import Budget


def run_stages(path: str, languages=("python",), form=None, central=False):
    """Seconds per stage, the number of moments and the generated sizes (bytes) per language; `central`: in
    central coordinates (the default of `treeringc compile`; the shift to them counted in the completion)."""
    times = {}
    t0 = time.perf_counter()
    spec = load_spec(path)
    lifted = lift(spec)
    dependence = infer_dependence(lifted)
    values = disturbance_moments(lifted)
    t1 = time.perf_counter()
    form = form or spec.form
    shape = None
    if central:
        values = centred_moments(values)
        shape = central_shape(lifted, dependence, values, form)
    # no time limit: the central order-9 car takes minutes
    completion = complete(lifted, dependence, values, form, Budget(max_seconds=1e6), shape=shape)
    t2 = time.perf_counter()
    system = build_ir(lifted, completion, values, dependence=dependence)
    t3 = time.perf_counter()
    times.update(load_lift=t1 - t0, completion=t2 - t1, ir=t3 - t2)
    sizes = {}
    for language in languages:
        start = time.perf_counter()
        files = render(system, language)
        times[f"render_{language}"] = time.perf_counter() - start
        sizes[language] = sum(len(f.content.encode()) for f in files)
    return system, times, sizes


if __name__ == "__main__":
    central = "--central" in sys.argv
    arguments = [a for a in sys.argv[1:] if a != "--central"]
    system, times, sizes = run_stages(arguments[0], tuple(arguments[1:]) or ("python",), central=central)
    print(len(system.moments), {k: round(v, 3) for k, v in times.items()}, sizes)
