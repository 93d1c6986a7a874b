"""Time the compiler's stages on one spec (used by bench_compile.py; also runnable alone)."""
from __future__ import annotations

import sys
import time

from treeringc.algebra.dependence import infer_dependence
from treeringc.ir import build_ir
from treeringc.algebra.lift import lift
from treeringc.laws.moment_values import disturbance_moments
from treeringc.backends.render import render
from treeringc.frontend.spec import load_spec
from treeringc.algebra.treering import complete


def run_stages(path: str, languages=("python",), form=None):
    """Seconds per stage, the number of moments and the generated sizes (bytes) per language."""
    times = {}
    t0 = time.perf_counter()
    spec = load_spec(path)
    lifted = lift(spec)
    dependence = infer_dependence(lifted)
    values = disturbance_moments(lifted)
    t1 = time.perf_counter()
    completion = complete(lifted, dependence, values, form or spec.form)
    t2 = time.perf_counter()
    system = build_ir(lifted, completion, values)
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
    system, times, sizes = run_stages(sys.argv[1], tuple(sys.argv[2:]) or ("python",))
    print(len(system.moments), {k: round(v, 3) for k, v in times.items()}, sizes)
