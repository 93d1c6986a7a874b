"""Distributionally robust RRT on exact moments of the nonlinear Dubins car (paper, Section V, Algorithm 2).

Each tree node carries the full moment state of the car (the generated module's vector of E[...]) and an
upper bound on the probability that the car has hit an obstacle on the way there. Extending the tree:
sample a pose, steer a Dubins path from the nearest nodes, turn it into per-step heading inputs, propagate
the moments along them (all candidate edges in one batched call), bound the collision risk of every step
and keep the cheapest candidate whose accumulated bound stays below epsilon.

Two risk rules share the planner:
- `CantelliRule` (the paper's): per step and obstacle, Cantelli's bound on the least risky half-space of a
  polygon (or, for a `Disc`, on the polynomial constraint r^2 - |p - c|^2 > 0 that the spec declares and the
  generated module bounds), summed over the edge by Boole's inequality and added to the parent's bound;
  accept while it is < epsilon. `CantelliRule(epsilon, method="best")` takes the order-4 bound instead (a
  constraint of `order: 4`: car_faces4.yaml for polygons), never larger; for a `Disc` (car_tangent4.yaml) the
  least of the disc's Cantelli and the order-4 bound of its tangent half-plane facing the car's mean.
- `FixedAllocationRule` (the prior DR-RRT): epsilon split evenly over `horizon` steps and the obstacles
  beforehand; every step must meet the sufficient condition E[g] >= sqrt(a'Sa) sqrt((1 - e)/e).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from car_model import Car
from dubins import shortest_path


# --- the world ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Obstacle:
    """A convex polygon {p : a_j . p + b_j <= 0 for every j}; rows of `a` are unit outward normals."""

    vertices: np.ndarray    # (n, 2), counter-clockwise
    a: np.ndarray           # (n, 2)
    b: np.ndarray           # (n,)

    @classmethod
    def polygon(cls, vertices: Sequence[Tuple[float, float]]) -> "Obstacle":
        v = np.asarray(vertices, dtype=float)
        edges = np.roll(v, -1, axis=0) - v
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)   # outward for counter-clockwise vertices
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return cls(v, normals, -np.einsum("ij,ij->i", normals, v))

    @classmethod
    def box(cls, x_min: float, y_min: float, x_max: float, y_max: float) -> "Obstacle":
        return cls.polygon([(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max)])

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Which points (..., 2) lie inside (boundary included)."""
        return np.all(points @ self.a.T + self.b <= 0.0, axis=-1)

    def risk(self, car: Car, moments: np.ndarray, method: str = "cantelli") -> np.ndarray:
        """Cantelli bound on P(p inside) for moments (..., n): the least risky of the half-spaces; another
        `method` ('best') bounds each half-space through the order-4 constraint `face` of car_faces4.yaml."""
        if method == "cantelli":
            # inside is a_j . p + b_j <= 0 for every face j: the old convention, kept as violation="<="
            return car.moments.halfspace_risk(moments[..., None, :], self.a, self.b, violation="<=").min(axis=-1)
        if "face" not in getattr(car.moments, "CONSTRAINTS", ()):
            raise ValueError(f"the {method!r} bound of a polygon needs the 'face' constraint of car_faces4.yaml")
        return car.moments.risk(moments[..., None, :], "face", method, ax=self.a[:, 0], ay=self.a[:, 1],
                                b=self.b).min(axis=-1)


@dataclass(frozen=True)
class Disc:
    """A round obstacle {p : |p - centre| < radius}, bounded through the spec's polynomial constraint `disc`
    (violated if r^2 - (x - ox)^2 - (y - oy)^2 > 0): Cantelli on E[g] and Var[g], which need the position's
    moments up to order 4 (the compiler adds them to the basis). Another `method` ('best') on a car with the
    order-4 `tangent` constraint of car_tangent4.yaml takes `tangent_risk`; on a car whose `disc` itself has
    `order: 4`, the least of Cantelli and the order-4 moment bounds of the disc (docs/risk-bounds.md)."""

    centre: Tuple[float, float]
    radius: float

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.sum((points - np.asarray(self.centre)) ** 2, axis=-1) <= self.radius ** 2

    def risk(self, car: Car, moments: np.ndarray, method: str = "cantelli") -> np.ndarray:
        if "disc" not in getattr(car.moments, "CONSTRAINTS", ()):
            raise ValueError("disc obstacles need the 'disc' constraint of car_discs.yaml in the car's spec")
        if method != "cantelli" and "tangent" in car.moments.CONSTRAINTS:
            return self.tangent_risk(car, moments, method)
        return car.moments.risk(moments, "disc", method, ox=self.centre[0], oy=self.centre[1], r=self.radius)

    def tangent_risk(self, car: Car, moments: np.ndarray, method: str = "best") -> np.ndarray:
        """min(Cantelli of the disc, `half_plane_risk`) per moment vector (..., n): both are bounds on P(in the
        disc), so is their minimum. The tangent gives up the disc's curvature; Cantelli of the disc can win
        where the spread is large against the distance (bench/bench_dr_rrt_risk.py counts how often)."""
        cantelli = car.moments.risk(moments, "disc", "cantelli", ox=self.centre[0], oy=self.centre[1], r=self.radius)
        return np.minimum(self.half_plane_risk(car, moments, method), cantelli)

    def half_plane_risk(self, car: Car, moments: np.ndarray, method: str = "best") -> np.ndarray:
        """The bound `method` of the constraint `tangent` (car_tangent4.yaml) on P(r - n.(p - o) > 0) at each
        moment vector (..., n), n the unit vector from the centre o towards the car's mean there.

        For any unit n the disc lies in {p : n.(p - o) < r}, so the probability bounds P(in the disc); n is a
        function of the moments, known before the step is drawn, so the bound stays one. A mean inside the
        disc (no tangent faces it) counts as a violation: bound 1."""
        centre = np.asarray(self.centre, dtype=float)
        offset = car.moments.mean(moments) - centre
        distance = np.linalg.norm(offset, axis=-1)
        outside = distance > self.radius
        # any unit vector where the mean is inside: that bound is replaced by 1 below
        n = np.where(outside[..., None], offset / np.where(outside, distance, 1.0)[..., None], [1.0, 0.0])
        tangent = car.moments.risk(moments, "tangent", method, nx=n[..., 0], ny=n[..., 1], ox=centre[0],
                                   oy=centre[1], r=self.radius)
        return np.where(outside, tangent, 1.0)


@dataclass(frozen=True)
class Scene:
    bounds: Tuple[float, float, float, float]   # x_min, x_max, y_min, y_max of the workspace
    start: Tuple[float, float, float]           # x, y, heading (the mean, when start_cov is given)
    goal: Tuple[float, float]
    goal_radius: float
    obstacles: Tuple[Obstacle, ...]
    # covariance of (x, y, heading) at the start, e.g. from a Kalman filter; None: the start is known exactly
    start_cov: Optional[Tuple[Tuple[float, float, float], ...]] = None

    def in_bounds(self, points: np.ndarray) -> np.ndarray:
        x_min, x_max, y_min, y_max = self.bounds
        x, y = points[..., 0], points[..., 1]
        return (x >= x_min) & (x <= x_max) & (y >= y_min) & (y <= y_max)


# --- risk ---------------------------------------------------------------------------------------------
def obstacle_risks(car: Car, moments: np.ndarray, obstacles: Sequence[Obstacle], method: str = "cantelli") -> np.ndarray:
    """The bound `method` (Cantelli by default) on P(p in obstacle i) for moments (..., n), per obstacle; (..., n_o)."""
    return np.stack([o.risk(car, moments, method) for o in obstacles], axis=-1)


@dataclass(frozen=True)
class CantelliRule:
    """The paper's rule: sum the per-step, per-obstacle Cantelli bounds (Boole) and compare with epsilon; with
    `method="best"` (a car whose obstacle constraint has `order: 4`) the per-step bound is the least of Cantelli
    and the order-4 moment bounds instead, never larger."""

    epsilon: float
    method: str = "cantelli"

    @property
    def name(self) -> str:
        return "Cantelli sum (new)" if self.method == "cantelli" else f"{self.method} sum (order 4)"

    def edge_bounds(self, car, moments, active, obstacles):
        """Risk bound of each edge: moments (K, B, n) after each step, active (K, B) marks real steps."""
        risks = obstacle_risks(car, moments, obstacles, self.method).sum(axis=-1)
        return np.where(active, risks, 0.0).sum(axis=0)

    def accepts(self, parent_bound, edge_bound, steps):
        return parent_bound + edge_bound < self.epsilon


@dataclass(frozen=True)
class FixedAllocationRule:
    """The prior rule: e = epsilon / (horizon * n_obstacles) per step and obstacle, fixed beforehand.

    A step passes when for every obstacle some half-space meets E[g] >= sqrt(a'Sa) sqrt((1 - e) / e); a path of
    at most `horizon` steps that passes everywhere has collision probability at most steps * n_o * e."""

    epsilon: float
    horizon: int
    n_obstacles: int
    name: str = "fixed allocation (prior)"

    @property
    def per_step(self) -> float:
        return self.epsilon / (self.horizon * self.n_obstacles)

    def step_passes(self, car, moments, obstacles) -> np.ndarray:
        mu, sigma = car.moments.mean(moments), car.moments.covariance(moments)
        factor = math.sqrt((1.0 - self.per_step) / self.per_step)
        passes = []
        for o in obstacles:
            if not isinstance(o, Obstacle):
                raise ValueError("the fixed-allocation rule handles polygons only")
            g_mean = mu @ o.a.T + o.b
            g_std = np.sqrt(np.maximum(np.einsum("ji,...ik,jk->...j", o.a, sigma, o.a), 0.0))
            passes.append(np.any(g_mean >= g_std * factor, axis=-1))
        return np.all(passes, axis=0)

    def edge_bounds(self, car, moments, active, obstacles):
        """The allocated risk of each edge (steps * n_o * e), or infinity when a step fails the condition."""
        ok = np.all(self.step_passes(car, moments, obstacles) | ~active, axis=0)
        allocated = active.sum(axis=0) * self.n_obstacles * self.per_step
        return np.where(ok, allocated, np.inf)

    def accepts(self, parent_bound, edge_bound, steps):
        return np.isfinite(edge_bound) & (steps <= self.horizon)


# --- steering -----------------------------------------------------------------------------------------
def tracking_inputs(car: Car, start_pose, target_pose, max_steps: int) -> np.ndarray:
    """Heading changes u_theta that drive the deterministic car along the Dubins path at constant speed.

    Step k moves the car step_length along its heading, then turns it by u_k = psi(s_{k+1}) - psi(s_k), the
    path's tangent heading change over that stretch (at most max_turn). Paths longer than max_steps are cut."""
    path = shortest_path(tuple(start_pose), tuple(target_pose), car.turning_radius)
    steps = int(np.clip(round(path.length / car.step_length), 1, max_steps))
    heading = path.heading_at(car.step_length * np.arange(steps + 1))
    return np.diff(heading)


def nominal_poses(car: Car, start_pose, inputs: np.ndarray) -> np.ndarray:
    """Noise-free rollout of the spec's car (x += dt v cos(theta), then theta += u): poses (K + 1, 3)."""
    x, y, heading = (float(c) for c in start_pose)
    headings = heading + np.concatenate([[0.0], np.cumsum(inputs)])
    moves = car.step_length * np.stack([np.cos(headings[:-1]), np.sin(headings[:-1])], axis=-1)
    positions = np.array([x, y]) + np.concatenate([np.zeros((1, 2)), np.cumsum(moves, axis=0)])
    return np.column_stack([positions, headings])


@dataclass
class Edges:
    """A batch of candidate edges: inputs padded with zeros to the longest; `active` marks real steps."""

    inputs: np.ndarray      # (K, B)
    steps: np.ndarray       # (B,)
    moments: np.ndarray     # (K + 1, B, n): the moment state at every step
    poses: List[np.ndarray]  # nominal poses of each edge, (steps_b + 1, 3)

    @property
    def active(self) -> np.ndarray:
        return np.arange(1, self.inputs.shape[0] + 1)[:, None] <= self.steps[None, :]

    def end_moments(self) -> np.ndarray:
        return self.moments[self.steps, np.arange(len(self.steps))]


def steer(car: Car, start_moments: np.ndarray, start_poses: np.ndarray, target_poses, max_steps: int) -> Edges:
    """Steer from B start states (moments (B, n), poses (B, 3)) towards a target pose (3,) or one target per
    edge (B, 3), propagating all B edges' moments in one call of the generated `propagate`."""
    targets = np.broadcast_to(np.asarray(target_poses, dtype=float), (len(start_poses), 3))
    inputs = [tracking_inputs(car, pose, target, max_steps) for pose, target in zip(start_poses, targets)]
    steps = np.array([len(u) for u in inputs])
    padded = np.zeros((steps.max(), len(inputs)))
    for b, u in enumerate(inputs):
        padded[: len(u), b] = u
    moments = car.moments.propagate(start_moments, inputs=padded[..., None])
    poses = [nominal_poses(car, pose, u) for pose, u in zip(start_poses, inputs)]
    return Edges(padded, steps, moments, poses)


# --- the tree -----------------------------------------------------------------------------------------
@dataclass
class Node:
    pose: np.ndarray          # nominal x, y, heading
    moments: np.ndarray       # moment state of the car at the node
    parent: int               # index of the parent node, -1 for the root
    bound: float              # upper bound on P(collision on the way from the root)
    steps: int                # steps from the root
    inputs: np.ndarray        # heading inputs of the edge from the parent
    edge_poses: np.ndarray    # nominal poses along that edge (for drawing)


@dataclass
class Tree:
    """The planner's output: the nodes (root first) and the shortest node reached in the goal region."""

    nodes: List[Node]
    goal_node: Optional[int]
    rule: object
    samples: int = 0
    edges_steered: int = 0
    rejected_for_risk: int = 0
    seconds: float = 0.0

    def path_nodes(self, node: Optional[int] = None) -> List[int]:
        node = self.goal_node if node is None else node
        chain = []
        while node is not None and node >= 0:
            chain.append(node)
            node = self.nodes[node].parent
        return chain[::-1]

    def path_inputs(self, node: Optional[int] = None) -> np.ndarray:
        """The open-loop heading inputs from the root to `node` (default: the goal node)."""
        chain = self.path_nodes(node)
        return np.concatenate([self.nodes[i].inputs for i in chain[1:]]) if len(chain) > 1 else np.zeros(0)

    def path_length(self, car: Car, node: Optional[int] = None) -> float:
        return self.nodes[self.path_nodes(node)[-1]].steps * car.step_length


def start_moments(car: Car, scene: Scene) -> np.ndarray:
    """The root's moments: a point start, or a normal one from the start's mean and covariance (the speed
    from the spec's initial law)."""
    start = np.asarray(scene.start, dtype=float)
    if scene.start_cov is None:
        return car.moments.initial_moments(x=start[0], y=start[1], theta=start[2])
    return car.moments.initial_moments_gaussian(start, np.asarray(scene.start_cov, dtype=float),
                                                states=("x", "y", "theta"))


def plan(car: Car, scene: Scene, rule, iterations: int = 400, seed: int = 0, candidates: int = 4,
         max_edge_steps: int = 8, horizon: int = 50, goal_bias: float = 0.1, stop_at_goal: bool = False,
         near_radius: Optional[float] = None, near_best: Optional[int] = None,
         goal_heading_per_parent: bool = False) -> Tree:
    """Grow a DR-RRT for `iterations` samples (Algorithm 2 of the paper, risk rule pluggable).

    Each sample is steered to from its `candidates` nearest nodes at once, and with `near_radius` (metres) also
    from every other node whose position lies within that distance of the sample (RRT*'s near set; with
    `near_best`, only that many of them: those with the fewest steps from the root plus the distance in steps, a
    lower bound on the steps of a path through them, as RRT*'s choose-parent ranks by cost); of the
    edges that stay in the workspace, within `horizon` steps from the root and pass the risk rule, the one giving
    the shortest path is kept (RRT* choose-parent; no rewiring: moving a node to a new parent would change its
    moments and those of its whole subtree). The goal node is the shortest node whose mean lies in the goal
    region. The near set matters when two rules are compared on the same samples: with the k nearest alone, a
    node that only the laxer rule kept can push out of the k the very parent that gave the stricter rule's tree
    its shorter path; every node within the radius stays a candidate whatever else was kept. A goal sample's
    heading faces the goal from the nearest node; with `goal_heading_per_parent`, from each candidate parent
    instead, so that the edge a sample proposes from a node depends on that node and the sample only (with the
    nearest node's heading, a node that only one rule kept changes the edges from every other candidate)."""
    began = time.perf_counter()
    rng = np.random.default_rng(seed)
    start = np.asarray(scene.start, dtype=float)
    m0 = start_moments(car, scene)
    nodes = [Node(start, m0, -1, 0.0, 0, np.zeros(0), start[None, :])]
    tree = Tree(nodes, None, rule)
    x_min, x_max, y_min, y_max = scene.bounds
    goal = np.asarray(scene.goal, dtype=float)
    for _ in range(iterations):
        tree.samples += 1
        aim_at_goal = rng.random() < goal_bias
        point = goal if aim_at_goal else rng.uniform([x_min, y_min], [x_max, y_max])
        positions = np.array([n.pose[:2] for n in nodes])
        distances = np.linalg.norm(positions - point, axis=1)
        nearest = np.argsort(distances, kind="stable")
        if near_radius is not None:
            near = nearest[candidates:][distances[nearest[candidates:]] <= near_radius]
            if near_best is not None:
                lower = np.array([nodes[i].steps for i in near]) + distances[near] / car.step_length
                near = near[np.argsort(lower, kind="stable")[:near_best]]
            nearest = np.concatenate([nearest[:candidates], near]).astype(int)
        else:
            nearest = nearest[:candidates]
        heading = rng.uniform(-math.pi, math.pi)
        if aim_at_goal:
            dx, dy = goal - positions[nearest[0]]
            heading = math.atan2(dy, dx)
        # Parents this close to the horizon cannot take another edge.
        nearest = np.array([i for i in nearest if nodes[i].steps < horizon])
        if len(nearest) == 0:
            continue
        target = (point[0], point[1], heading)
        if aim_at_goal and goal_heading_per_parent:
            facing = goal - positions[nearest]
            target = np.column_stack([np.broadcast_to(point, (len(nearest), 2)),
                                      np.arctan2(facing[:, 1], facing[:, 0])])
        edges = steer(car, np.stack([nodes[i].moments for i in nearest]), np.stack([nodes[i].pose for i in nearest]),
                      target, max_edge_steps)
        tree.edges_steered += len(nearest)
        bounds = rule.edge_bounds(car, edges.moments[1:], edges.active, scene.obstacles)
        parent_bounds = np.array([nodes[i].bound for i in nearest])
        total_steps = np.array([nodes[i].steps for i in nearest]) + edges.steps
        inside = np.array([scene.in_bounds(p[:, :2]).all() for p in edges.poses])
        feasible = inside & (total_steps <= horizon)
        ok = feasible & rule.accepts(parent_bounds, bounds, total_steps)
        if not ok.any():
            tree.rejected_for_risk += int(feasible.any())
            continue
        best = min(np.flatnonzero(ok), key=lambda b: (total_steps[b], parent_bounds[b] + bounds[b]))
        end = edges.end_moments()[best]
        nodes.append(Node(edges.poses[best][-1], end, int(nearest[best]), float(parent_bounds[best] + bounds[best]),
                          int(total_steps[best]), edges.inputs[: edges.steps[best], best].copy(), edges.poses[best]))
        if np.linalg.norm(car.moments.mean(end) - goal) <= scene.goal_radius:
            if tree.goal_node is None or nodes[-1].steps < nodes[tree.goal_node].steps:
                tree.goal_node = len(nodes) - 1
            if stop_at_goal:
                break
    tree.seconds = time.perf_counter() - began
    return tree


def path_risk_cantelli(car: Car, scene: Scene, tree: Tree, node: Optional[int] = None,
                       method: str = "cantelli") -> float:
    """The Cantelli-sum bound (or that of `method`) of the whole open-loop path to `node`, recomputed from the
    root in one go."""
    inputs = tree.path_inputs(node)
    moments = car.moments.propagate(start_moments(car, scene), inputs=inputs[:, None])
    return float(obstacle_risks(car, moments[1:], scene.obstacles, method).sum())


def coverage(tree: Tree, scene: Scene, cell: float = 0.5) -> float:
    """Fraction of the free workspace's grid cells that contain a tree node (how much space was reached)."""
    x_min, x_max, y_min, y_max = scene.bounds
    xs, ys = np.arange(x_min + cell / 2, x_max, cell), np.arange(y_min + cell / 2, y_max, cell)
    centres = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    free = ~np.any([o.contains(centres) for o in scene.obstacles], axis=0)
    reached = set()
    for n in tree.nodes:
        reached.add((int((n.pose[0] - x_min) // cell), int((n.pose[1] - y_min) // cell)))
    cells = {(int((c[0] - x_min) // cell), int((c[1] - y_min) // cell)) for c in centres[free]}
    return len(reached & cells) / len(cells)
