"""The DR-RRT planner's options for comparing rules on the same samples (examples/dr_rrt/planner.plan): the RRT*
near set (`near_radius`, `near_best`) and goal samples facing the goal from each parent
(`goal_heading_per_parent`). The planner's guarantees hold with them as without: every node's bound is below
epsilon and equals its path's bound recomputed from the root in one go, and each node's steps are its parent's
plus its edge's."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "dr_rrt"
sys.path.insert(0, str(EXAMPLE))

from car_model import load_car  # noqa: E402
from planner import CantelliRule, path_risk_cantelli, plan  # noqa: E402
from scene import SCENE  # noqa: E402

EPSILON = 0.1


@pytest.fixture(scope="module")
def car(tmp_path_factory):
    return load_car(generated_dir=tmp_path_factory.mktemp("dr_rrt_near_generated"))


def test_near_set_and_goal_heading_keep_the_guarantees(car):
    default = plan(car, SCENE, CantelliRule(EPSILON), iterations=80, seed=3)
    near = plan(car, SCENE, CantelliRule(EPSILON), iterations=80, seed=3, near_radius=3.2, near_best=4,
                goal_heading_per_parent=True)
    assert default.samples == near.samples == 80
    # the near set steers from more parents than the 4 nearest once the tree has grown
    assert near.edges_steered > default.edges_steered
    for tree in (default, near):
        for node in tree.nodes[1:]:
            assert node.steps == tree.nodes[node.parent].steps + len(node.inputs)
            assert node.bound < EPSILON
        for index in range(1, len(tree.nodes), max(1, len(tree.nodes) // 8)):
            assert path_risk_cantelli(car, SCENE, tree, index) == pytest.approx(tree.nodes[index].bound, rel=1e-9,
                                                                                abs=1e-15)


def test_near_best_takes_the_parents_with_the_shortest_paths(car):
    """With near_best = 0 the near set adds nobody: the tree is the default one, node for node."""
    default = plan(car, SCENE, CantelliRule(EPSILON), iterations=30, seed=5)
    none_added = plan(car, SCENE, CantelliRule(EPSILON), iterations=30, seed=5, near_radius=3.2, near_best=0)
    assert len(default.nodes) == len(none_added.nodes)
    for a, b in zip(default.nodes, none_added.nodes):
        assert a.parent == b.parent and np.array_equal(a.moments, b.moments)
