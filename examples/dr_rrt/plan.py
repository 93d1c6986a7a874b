"""Plan with the DR-RRT in the documented scene, compare with the fixed-allocation rule, draw the trees.

    python examples/dr_rrt/plan.py --epsilon 0.1 --seed 0 --plot tree.png
    python examples/dr_rrt/plan.py --risk best --epsilon 0.1 --seed 0
    python examples/dr_rrt/plan.py --risk best --scene discs --epsilon 0.1 --seed 0

Needs treeringc (the car's moment propagator is generated from car.yaml at start-up) and, for --plot,
matplotlib (the [plot] extra).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from car_model import load_car  # noqa: E402
from planner import CantelliRule, FixedAllocationRule, coverage, path_risk_cantelli, plan  # noqa: E402
from car_model import HERE  # noqa: E402
from scene import DISC_SCENE, SCENE  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epsilon", type=float, default=0.1, help="chance constraint on collision (default 0.1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=400, help="samples drawn (default 400)")
    parser.add_argument("--candidates", type=int, default=4, help="nearest nodes steered from per sample")
    parser.add_argument("--horizon", type=int, default=50, help="longest path in steps (default 50)")
    parser.add_argument("--near-radius", type=float, metavar="M",
                        help="also steer from the nodes within M metres of the sample (RRT*'s near set)")
    parser.add_argument("--near-best", type=int, metavar="K",
                        help="with --near-radius: only the K of them with the fewest steps from the root plus the "
                             "distance in steps")
    parser.add_argument("--goal-heading-per-parent", action="store_true",
                        help="a goal sample faces the goal from each candidate parent (default: from the nearest)")
    parser.add_argument("--no-compare", action="store_true", help="skip the fixed-allocation planner")
    parser.add_argument("--start-cov", type=float, nargs=9, metavar="C",
                        help="start from the scene's start pose as a mean with this covariance of (x, y, heading), "
                             "9 numbers row by row (e.g. from an estimator); default: a known start")
    parser.add_argument("--plot", metavar="PNG", help="draw the tree(s) into this file (needs matplotlib)")
    parser.add_argument("--scene", choices=("walls", "discs"), default="walls",
                        help="walls: the documented polygons (half-space bounds); discs: round obstacles bounded "
                             "through the polynomial constraint of car_discs.yaml (implies --no-compare)")
    parser.add_argument("--risk", choices=("cantelli", "best"), default="cantelli",
                        help="best: plan twice on the same samples, with Cantelli and with the least of Cantelli "
                             "and the order-4 moment bounds, and check each plan by Monte Carlo; the walls scene on "
                             "car_faces4.yaml (order-4 half-planes), the discs scene on car_tangent4.yaml (each "
                             "disc's Cantelli or the order-4 bound of its tangent half-plane, the lesser)")
    parser.add_argument("--monte-carlo", type=int, default=100_000, metavar="N",
                        help="simulated cars per plan checked with --risk best (default 100000)")
    parser.add_argument("--generated-dir", metavar="DIR", help="where the generated car.py goes "
                        "(default: generated/ next to this script)")
    args = parser.parse_args(argv)
    if not 0.0 < args.epsilon < 1.0:
        parser.error("--epsilon must lie strictly between 0 and 1")

    scene = DISC_SCENE if args.scene == "discs" else SCENE
    if args.start_cov is not None:
        cov = np.array(args.start_cov).reshape(3, 3)
        if not np.allclose(cov, cov.T) or np.linalg.eigvalsh(cov).min() < -1e-12:
            parser.error("--start-cov must be a symmetric positive semi-definite 3 x 3 matrix")
        scene = dataclasses.replace(scene, start_cov=tuple(map(tuple, cov)))
    if args.risk != "cantelli":
        compare_bounds(args, scene)
        return 0
    spec = HERE / ("car_discs.yaml" if args.scene == "discs" else "car.yaml")
    car = load_car(spec, generated_dir=args.generated_dir)
    rules = [CantelliRule(args.epsilon)]
    if not args.no_compare and args.scene == "walls":
        rules.append(FixedAllocationRule(args.epsilon, args.horizon, len(scene.obstacles)))
    trees = [plan(car, scene, rule, iterations=args.iterations, seed=args.seed, candidates=args.candidates,
                  horizon=args.horizon, near_radius=args.near_radius, near_best=args.near_best,
                  goal_heading_per_parent=args.goal_heading_per_parent) for rule in rules]

    first = trees[0]
    print(f"DR-RRT, epsilon {args.epsilon}, seed {args.seed}: {first.samples} samples, {len(first.nodes)} nodes "
          f"explored, {first.edges_steered} edges steered in {first.seconds:.2f} s")
    if first.goal_node is None:
        print("no path reached the goal region; try more --iterations")
    else:
        goal = first.nodes[first.goal_node]
        print(f"path: {goal.steps} steps, length {first.path_length(car):.2f} m, "
              f"risk bound {path_risk_cantelli(car, scene, first):.4f} (chance constraint {args.epsilon})")
    if len(trees) > 1:
        print(f"\nSection V-C: the same samples with each risk rule (fixed allocation: epsilon / "
              f"({args.horizon} steps x {len(scene.obstacles)} obstacles) = {rules[1].per_step:.2e} per step)")
        print(f"  {'rule':26s} {'nodes':>6s} {'rejected':>9s} {'coverage':>9s} {'goal':>5s} {'length':>8s} "
              f"{'bound':>7s}")
        for tree in trees:
            reached = tree.goal_node is not None
            length = f"{tree.path_length(car):.2f}" if reached else "-"
            bound = f"{tree.nodes[tree.goal_node].bound:.4f}" if reached else "-"
            print(f"  {tree.rule.name:26s} {len(tree.nodes):6d} {tree.rejected_for_risk:9d} "
                  f"{100 * coverage(tree, scene):8.1f}% "
                  f"{'yes' if reached else 'no':>5s} {length:>8s} {bound:>7s}")
        print("  (rejected: samples for which every steerable candidate edge failed the risk rule; coverage: share\n"
              "   of the free 0.5 m grid cells holding a node; bound: the rule's bound on the path's collision risk)")
    if args.plot:
        draw(car, scene, trees, args.plot, args.epsilon)
        print(f"wrote {args.plot}")
    return 0


def compare_bounds(args, scene) -> None:
    """Cantelli against `args.risk` on the same samples, both on one car (car_faces4.yaml for the walls,
    car_tangent4.yaml for the discs: the Cantelli rows read the same E[g] and Var[g] as car.yaml's and
    car_discs.yaml's); each plan's collision frequency by Monte Carlo of the un-lifted car (treeringc's simulator
    of the spec, which knows nothing of moments)."""
    spec = HERE / ("car_tangent4.yaml" if args.scene == "discs" else "car_faces4.yaml")
    car = load_car(spec, generated_dir=args.generated_dir, max_seconds=600)   # about 30 s on a loaded machine
    rules = [CantelliRule(args.epsilon), CantelliRule(args.epsilon, method=args.risk)]
    trees = [plan(car, scene, rule, iterations=args.iterations, seed=args.seed, candidates=args.candidates,
                  horizon=args.horizon, near_radius=args.near_radius, near_best=args.near_best,
                  goal_heading_per_parent=args.goal_heading_per_parent) for rule in rules]
    print(f"DR-RRT, epsilon {args.epsilon}, seed {args.seed}, {args.iterations} samples, "
          f"{spec.name} ({len(car.moments.MOMENTS)} moments); Monte Carlo {args.monte_carlo} cars per plan")
    print(f"  {'rule':26s} {'nodes':>6s} {'rejected':>9s} {'coverage':>9s} {'goal':>5s} {'length':>8s} "
          f"{'bound':>7s} {'MC P(hit)':>10s} {'seconds':>8s}")
    for rule, tree in zip(rules, trees):
        reached = tree.goal_node is not None
        length = f"{tree.path_length(car):.2f}" if reached else "-"
        bound = f"{path_risk_cantelli(car, scene, tree, method=rule.method):.4f}" if reached else "-"
        hit = f"{collision_frequency(spec, scene, tree.path_inputs(), args.monte_carlo, args.seed):.5f}" \
            if reached else "-"
        print(f"  {rule.name:26s} {len(tree.nodes):6d} {tree.rejected_for_risk:9d} "
              f"{100 * coverage(tree, scene):8.1f}% {'yes' if reached else 'no':>5s} {length:>8s} {bound:>7s} "
              f"{hit:>10s} {tree.seconds:8.1f}")
    if args.plot:
        draw(car, scene, trees, args.plot, args.epsilon)
        print(f"wrote {args.plot}")


def collision_frequency(spec_path, scene, inputs, samples: int, seed: int) -> float:
    """The share of `samples` simulated cars (the spec's own laws, no moments) driven open loop along `inputs`
    from the scene's start that are inside some obstacle at some step 1..len(inputs)."""
    from treeringc import load_spec
    from treeringc.tools.simulate import Scenario, sample_paths

    spec = load_spec(str(spec_path))
    point = tuple(zip(("x", "y", "theta"), map(float, scene.start)))
    hit = np.zeros(samples, dtype=bool)
    for t, state in sample_paths(spec, Scenario(len(inputs), np.asarray(inputs)[:, None], point), samples,
                                 np.random.default_rng(seed + 1)):
        if t:
            positions = np.stack([state["x"], state["y"]], axis=-1)
            hit |= np.any([o.contains(positions) for o in scene.obstacles], axis=0)
    return float(hit.mean())


def draw(car, scene, trees, filename: str, epsilon: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Ellipse, Polygon

    figure, axes = plt.subplots(1, len(trees), figsize=(6.2 * len(trees), 6.2), squeeze=False)
    for ax, p in zip(axes[0], trees):
        for obstacle in scene.obstacles:
            if hasattr(obstacle, "vertices"):
                ax.add_patch(Polygon(obstacle.vertices, closed=True, color="0.35"))
            else:
                ax.add_patch(Circle(obstacle.centre, obstacle.radius, color="0.35"))
        ax.add_patch(Circle(scene.goal, scene.goal_radius, color="tab:green", alpha=0.3))
        for node in p.nodes[1:]:
            ax.plot(node.edge_poses[:, 0], node.edge_poses[:, 1], color="tab:blue", lw=0.5, alpha=0.6)
        path = set(p.path_nodes()) if p.goal_node is not None else set()
        for i in sorted(path)[1:]:
            ax.plot(p.nodes[i].edge_poses[:, 0], p.nodes[i].edge_poses[:, 1], color="tab:red", lw=2)
        for node in p.nodes:
            mu = car.moments.mean(node.moments)
            values, vectors = np.linalg.eigh(car.moments.covariance(node.moments))
            angle = math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))
            width, height = 2 * np.sqrt(np.maximum(values[::-1], 0.0))
            ax.add_patch(Ellipse(mu, width, height, angle=angle, fill=False, color="black", lw=0.6))
        ax.plot(*scene.start[:2], marker="o", color="tab:red")
        x_min, x_max, y_min, y_max = scene.bounds
        ax.set(xlim=(x_min, x_max), ylim=(y_min, y_max), aspect="equal", xlabel="x [m]", ylabel="y [m]")
        ax.set_title(f"{p.rule.name}: {len(p.nodes)} nodes, epsilon {epsilon}")
    figure.tight_layout()
    figure.savefig(filename, dpi=110)
    plt.close(figure)


if __name__ == "__main__":
    sys.exit(main())
