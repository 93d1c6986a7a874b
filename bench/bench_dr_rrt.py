"""Edges steered per second by the DR-RRT example with the generated Python propagator.

    PYTHONPATH=$PWD python bench/bench_dr_rrt.py

An edge is one candidate extension of the tree: 8 steps (3.2 m) of Dubins tracking inputs from a tree node,
the car's moments propagated along them with the generated `propagate`, and the Cantelli bound of every
step and obstacle. "batched" steers B edges in one call (moment arrays with a leading batch axis);
"one by one" loops over the same edges. "moments + risk" times the generated code alone, on precomputed
inputs; "with steering" adds the Dubins path and input computation (plain Python, per edge).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples" / "dr_rrt"))

from car_model import load_car  # noqa: E402
from planner import CantelliRule, plan, steer  # noqa: E402
from scene import SCENE  # noqa: E402

STEPS = 8
EDGES = 256


def best_of(repeats, function):
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        function()
        times.append(time.perf_counter() - began)
    return min(times)


def main() -> None:
    # --smoke: tiny sizes, only to check that the script runs (tests/test_bench_smoke.py)
    smoke = "--smoke" in sys.argv[1:]
    samples, edges, batches, repeats = (20, 8, (1, 4), 1) if smoke else (200, EDGES, (1, 4, 16, 64, 256), 5)
    car = load_car()
    rule = CantelliRule(0.1)
    tree = plan(car, SCENE, rule, iterations=samples, seed=0)
    rng = np.random.default_rng(1)
    parents = rng.choice(len(tree.nodes), size=edges)
    moments = np.stack([tree.nodes[i].moments for i in parents])
    poses = np.stack([tree.nodes[i].pose for i in parents])
    targets = np.array([(*rng.uniform(0, 10, 2), rng.uniform(-math.pi, math.pi)) for _ in range(edges)])
    inputs = rng.uniform(-car.max_turn, car.max_turn, size=(STEPS, edges, 1))
    active = np.ones((STEPS, edges), dtype=bool)

    def moments_and_risk(sl):
        trajectory = car.moments.propagate(moments[sl], inputs=inputs[:, sl])
        return rule.edge_bounds(car, trajectory[1:], active[:, sl], SCENE.obstacles)

    print(f"DR-RRT edge throughput, generated Python propagator ({len(car.moments.MOMENTS)} moments), "
          f"{STEPS} steps per edge, {len(SCENE.obstacles)} obstacles")
    print(f"  {'batch':>6s} {'moments + risk':>16s} {'with steering':>15s}   (edges per second)")
    for batch in batches:
        groups = [slice(k, k + batch) for k in range(0, edges, batch)]
        core = best_of(repeats, lambda: [moments_and_risk(sl) for sl in groups])

        def steered():
            for sl in groups:
                edges = steer(car, moments[sl], poses[sl], targets[sl], STEPS)
                rule.edge_bounds(car, edges.moments[1:], edges.active, SCENE.obstacles)

        full = best_of(repeats, steered)
        print(f"  {batch:6d} {edges / core:16.0f} {edges / full:15.0f}")
    print(f"  planner ({samples} samples, 4 candidate parents per sample): "
          f"{tree.edges_steered / tree.seconds:.0f} edges per second including tree bookkeeping")


if __name__ == "__main__":
    main()
