"""DR-RRT among the round obstacles at one epsilon: Cantelli against the order-4 tangent bound, same samples.

    PYTHONPATH=$PWD python bench/bench_dr_rrt_risk.py                      # seeds 0-4, 400 samples, epsilon 0.1
    PYTHONPATH=$PWD python bench/bench_dr_rrt_risk.py --seeds 0 --monte-carlo 1000000

Both planners run on examples/dr_rrt/car_tangent4.yaml (one module, so both read the same moments): the
Cantelli rule bounds each disc by Cantelli on r^2 - |p - o|^2 (the same E[g], Var[g] as car_discs.yaml), the
order-4 rule by the least of that and `best` (Cantelli, markov4, moment4) of the tangent half-plane
r - n.(p - o) > 0 facing the car's mean (planner.Disc.tangent_risk). Per seed it prints the nodes kept, the
samples rejected for risk, the path length and its bound for each rule, their ratios (order 4 / Cantelli), and
the collision frequency of each returned path by Monte Carlo of the un-lifted car (treeringc's simulator of the
spec, no moments; with its 4-sigma noise). Last, over every node of the order-4 trees and every disc whose
mean is outside: how often the tangent's `best` is not below the disc's Cantelli, and the median ratio.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples" / "dr_rrt"))

import plan as plan_script  # noqa: E402
from car_model import HERE, load_car  # noqa: E402
from planner import CantelliRule, Disc, path_risk_cantelli, plan  # noqa: E402
from scene import DISC_SCENE  # noqa: E402

SPEC = HERE / "car_tangent4.yaml"


def one_seed(car, seed, args):
    """Both rules' trees from `seed` and a row of figures per rule (None for a rule that missed the goal)."""
    rows = []
    trees = []
    for method in ("cantelli", "best"):
        rule = CantelliRule(args.epsilon, method=method)
        tree = plan(car, DISC_SCENE, rule, iterations=args.iterations, seed=seed, near_radius=args.near_radius,
                    near_best=args.near_best, goal_heading_per_parent=args.goal_heading_per_parent)
        row = {"rule": rule.name, "nodes": len(tree.nodes), "rejected": tree.rejected_for_risk,
               "seconds": tree.seconds, "length": None, "bound": None, "hit": None}
        if tree.goal_node is not None:
            row["length"] = tree.path_length(car)
            row["bound"] = path_risk_cantelli(car, DISC_SCENE, tree, method=method)
            row["hit"] = plan_script.collision_frequency(SPEC, DISC_SCENE, tree.path_inputs(), args.monte_carlo,
                                                         seed)
        rows.append(row)
        trees.append(tree)
    return rows, trees


def per_disc_comparison(car, trees):
    """(the number of (node, disc) pairs with the mean outside the disc where the tangent's best is >= the disc's
    Cantelli, so that the rule's minimum takes Cantelli; the median of tangent best / Cantelli; the number of
    pairs)."""
    moments = np.stack([n.moments for tree in trees for n in tree.nodes[1:]])
    tangent, cantelli = [], []
    for disc in DISC_SCENE.obstacles:
        assert isinstance(disc, Disc)
        outside = np.linalg.norm(car.moments.mean(moments) - np.asarray(disc.centre), axis=-1) > disc.radius
        tangent.append(disc.half_plane_risk(car, moments[outside]))
        cantelli.append(disc.risk(car, moments[outside]))
    tangent, cantelli = np.concatenate(tangent), np.concatenate(cantelli)
    # pairs where both bounds are 0 in double precision say nothing about the ratio
    informative = cantelli > 0
    ratio = tangent[informative] / cantelli[informative]
    return int(np.sum(tangent >= cantelli)), float(np.median(ratio)), len(tangent)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--iterations", type=int, default=400, help="samples per tree (default 400)")
    parser.add_argument("--epsilon", type=float, default=0.1)
    parser.add_argument("--monte-carlo", type=int, default=100_000, metavar="N", help="cars per plan")
    parser.add_argument("--near-radius", type=float, metavar="M",
                        help="also steer from every node within M metres of the sample (planner.plan's RRT* near "
                             "set; default: the 4 nearest only)")
    parser.add_argument("--near-best", type=int, metavar="K",
                        help="with --near-radius: only the K nodes within it with the fewest steps from the root "
                             "plus the distance in steps (default: all)")
    parser.add_argument("--goal-heading-per-parent", action="store_true",
                        help="a goal sample's heading faces the goal from each candidate parent (planner.plan)")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: only checks that the script runs")
    parser.add_argument("--generated-dir", metavar="DIR", help="where the generated car goes")
    args = parser.parse_args(argv)
    if args.smoke:
        args.seeds, args.iterations, args.monte_carlo = [0], 12, 200
    began = time.perf_counter()
    car = load_car(SPEC, generated_dir=args.generated_dir, max_seconds=600)
    print(f"DR-RRT, disc scene, epsilon {args.epsilon}, {args.iterations} samples per seed, {SPEC.name} "
          f"({len(car.moments.MOMENTS)} moments, compiled in {time.perf_counter() - began:.0f} s); "
          f"Monte Carlo {args.monte_carlo} cars per plan; parents: the 4 nearest"
          + (f" and {'every node' if args.near_best is None else f'the {args.near_best} shortest-path nodes'} "
             f"within {args.near_radius:g} m" if args.near_radius is not None else "")
          + ("; goal samples face the goal from each parent" if args.goal_heading_per_parent else ""))
    print(f"  {'seed':>4s} {'rule':26s} {'nodes':>6s} {'rejected':>9s} {'length':>7s} {'bound':>8s} "
          f"{'MC P(hit)':>10s} {'4 sigma':>8s} {'seconds':>8s}")
    node_ratios, length_ratios, all_trees = [], [], []
    for seed in args.seeds:
        rows, trees = one_seed(car, seed, args)
        all_trees += trees
        for row in rows:
            reached = row["length"] is not None
            noise = 4 * np.sqrt(max(row["hit"], 1 / args.monte_carlo) / args.monte_carlo) if reached else None
            print(f"  {seed:4d} {row['rule']:26s} {row['nodes']:6d} {row['rejected']:9d} "
                  + (f"{row['length']:7.2f} {row['bound']:8.2e} {row['hit']:10.2e} {noise:8.1e}" if reached
                     else f"{'-':>7s} {'-':>8s} {'-':>10s} {'-':>8s}")
                  + f" {row['seconds']:8.1f}")
        cantelli, best = rows
        node_ratios.append(best["nodes"] / cantelli["nodes"])
        ratio = f"nodes {node_ratios[-1]:.3f}"
        if cantelli["length"] is not None and best["length"] is not None:
            length_ratios.append(best["length"] / cantelli["length"])
            ratio += f", length {length_ratios[-1]:.3f}, bound {best['bound'] / cantelli['bound']:.2e}"
        print(f"  {'':4s} {'ratio order 4 / Cantelli':26s} {ratio}")
    print(f"  seeds where order 4 keeps more nodes: {sum(r > 1 for r in node_ratios)}/{len(node_ratios)} "
          f"(median ratio {np.median(node_ratios):.3f}); path no longer: "
          f"{sum(r <= 1 for r in length_ratios)}/{len(length_ratios)} of the seeds where both reach the goal"
          + (f" (median length ratio {np.median(length_ratios):.3f})" if length_ratios else ""))
    cantelli_wins, median, pairs = per_disc_comparison(car, all_trees[1::2])
    print(f"  over the {pairs} (node, disc) pairs of the order-4 trees with the mean outside the disc: the tangent's "
          f"best is >= the disc's Cantelli in {cantelli_wins} (there the rule takes Cantelli); median best / "
          f"Cantelli {median:.2e}")


if __name__ == "__main__":
    main()
